"""A picture of a real recording in the rerun web viewer: ``docs/img/recording.png``.

    MUJOCO_GL=egl .venv/bin/python benchmarks/recording_picture.py                        # the demo's recording
    .venv/bin/python benchmarks/recording_picture.py --rrd results/demo/demo.rrd           # an existing recording
    MUJOCO_GL=egl .venv/bin/python benchmarks/recording_picture.py --task grl_bench/Reacher-3link-v0 \\
        --agent continuous_rf_sarsa --steps 4000 --out docs/img/recording_reacher.png     # any run

What it does:

1. The recording: ``--rrd FILE.rrd`` as it is; otherwise it makes one in a temporary folder with
   the code of this tree — ``grl-bench demo`` (the demo's run, recorded, about 2 minutes on an
   idle core) or, with ``--task``, ``grl-bench run --task … --agent … --steps … --record``.
2. It serves the file with ``rerun --web-viewer --renderer webgl FILE.rrd`` (the rerun CLI of the
   project's rerun-sdk, on two free local ports).
3. It opens the viewer in Debian's Chromium driven by Playwright, rendering with SwiftShader
   (``--use-angle=swiftshader --enable-unsafe-swiftshader``: no GPU needed), waits ``--wait``
   seconds, hides the blueprint, selection and time panels (Ctrl+Shift+B, Ctrl+Shift+S,
   Ctrl+Shift+T) so the views get the page, and then waits until the page stops changing —
   the viewer streams the file in and its time cursor follows the data to the end of the run,
   which takes minutes with a software renderer on a busy machine — at most ``--timeout``
   seconds in all.
4. It saves the screenshot (``--width`` × ``--height``), as a palette PNG when the full-colour
   one is larger than ``--max-kb``.

Needs: the ``picture`` extra, i.e. Playwright's Python package only
(``.venv/bin/python -m pip install -e '.[picture]'`` or ``pip install 'playwright>=1.40'``; no
``playwright install``: the browser is the system's), Chromium (``apt-get install -y chromium``,
``--chromium`` names another binary), and ``MUJOCO_GL=egl`` for the camera frames when a run is
made. Nothing is written but the picture (and the temporary folder, removed at the end unless
``--keep``).
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import argparse  # noqa: E402
import hashlib  # noqa: E402
import io  # noqa: E402
import shutil  # noqa: E402
import signal  # noqa: E402
import socket  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from urllib.parse import quote  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM_ARGS = ["--use-angle=swiftshader", "--enable-unsafe-swiftshader"]
PANEL_TOGGLES = ("Control+Shift+B", "Control+Shift+S", "Control+Shift+T")
"""The viewer's shortcuts that toggle the blueprint, selection and time panels (all open at first)."""


def make_recording(args: argparse.Namespace, folder: Path) -> Path:
    """Run the demo (or the ``--task`` run) with a recording into ``folder``; returns the .rrd."""
    from grl_bench import cli

    if args.task is None:
        argv = ["demo", "--out", str(folder), "--no-progress"]
        if args.steps is not None:
            argv += ["--steps", str(args.steps)]
        rrd = folder / "demo.rrd"
    else:
        rrd = folder / "run.rrd"
        argv = ["run", "--task", args.task, "--agent", args.agent, "--steps", str(args.steps or 4000),
                "--seed", str(args.seed), "--out", str(folder), "--record", str(rrd), "--no-progress"]
    print("recording: grl-bench " + " ".join(argv), flush=True)
    code = cli.main(argv)
    if code not in (0, None) or not rrd.is_file():
        raise SystemExit(f"error: the run did not write {rrd} (exit code {code})")
    return rrd


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_for_port(port: int, timeout: float, server: subprocess.Popen[bytes]) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if server.poll() is not None:
            raise SystemExit(f"error: the rerun server exited (code {server.returncode})")
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.5)
    raise SystemExit(f"error: the rerun web viewer did not listen on port {port} within {timeout:.0f} s")


def rerun_binary() -> str:
    here = Path(sys.executable).with_name("rerun")
    found = str(here) if here.exists() else shutil.which("rerun")
    if found is None:
        raise SystemExit("error: no rerun CLI (it comes with rerun-sdk: .venv/bin/rerun)")
    return found


def shoot(url: str, out: Path, args: argparse.Namespace) -> None:
    """Open ``url`` in Chromium, wait for the viewer, hide the side panels and save the picture."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        raise SystemExit("error: no playwright; install the picture extra: pip install 'playwright>=1.40'") from None
    from PIL import Image

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=args.chromium, args=CHROMIUM_ARGS)
        page = browser.new_page(viewport={"width": args.width, "height": args.height})
        t0 = time.monotonic()
        page.goto(url)
        page.wait_for_selector("canvas", timeout=60_000)
        time.sleep(max(0.0, args.wait - (time.monotonic() - t0)))
        for key in PANEL_TOGGLES:  # held a while: a busy software-rendered viewer draws a frame a second or so
            page.keyboard.press(key, delay=500)
            time.sleep(3.0)
        last, steady = b"", 0
        while True:  # until two screenshots --poll seconds apart are the same, or the timeout
            time.sleep(args.poll)
            shot = page.screenshot()
            digest = hashlib.sha256(shot).digest()
            steady = steady + 1 if digest == last else 0
            last = digest
            elapsed = time.monotonic() - t0
            print(f"  {elapsed:5.0f} s: {'unchanged' if steady else 'still changing'}", flush=True)
            if steady >= 1 or elapsed > args.timeout:
                break
        browser.close()
    if not steady:
        print(f"warning: the viewer was still changing after {args.timeout:.0f} s; the picture may be "
              "of a partly loaded recording (raise --timeout)", file=sys.stderr)
    out.parent.mkdir(parents=True, exist_ok=True)
    if len(shot) > 1024 * args.max_kb:
        buf = io.BytesIO()
        Image.open(io.BytesIO(shot)).convert("RGB").quantize(256).save(buf, format="PNG", optimize=True)
        shot = buf.getvalue()
    out.write_bytes(shot)
    print(f"picture: {out} ({len(shot) / 1024:.0f} kB, {args.width}x{args.height})")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rrd", type=Path, default=None, help="an existing recording (default: make one)")
    ap.add_argument("--task", default=None, help="make the recording with this task (default: the demo's run)")
    ap.add_argument("--agent", default="continuous_rf_sarsa", help="the agent of a --task run")
    ap.add_argument("--steps", type=int, default=None, help="env steps of the run (default: the demo's; 4000 "
                                                            "for a --task run)")
    ap.add_argument("--seed", type=int, default=0, help="seed of a --task run")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "img" / "recording.png", help="the picture")
    ap.add_argument("--width", type=int, default=1400)
    ap.add_argument("--height", type=int, default=900)
    ap.add_argument("--wait", type=float, default=60.0, help="seconds before the panels are hidden")
    ap.add_argument("--poll", type=float, default=10.0, help="seconds between the checks that the page is steady")
    ap.add_argument("--timeout", type=float, default=420.0, help="seconds at most from opening the page")
    ap.add_argument("--max-kb", type=int, default=400, help="larger pictures are saved with a 256-colour palette")
    ap.add_argument("--chromium", default="/usr/bin/chromium", help="the Chromium binary")
    ap.add_argument("--keep", action="store_true", help="keep the temporary folder of a made recording")
    args = ap.parse_args(argv)
    if not Path(args.chromium).exists():
        raise SystemExit(f"error: no Chromium at {args.chromium} (apt-get install -y chromium)")

    folder = Path(tempfile.mkdtemp(prefix="grl_picture_"))
    server, log = None, None
    try:
        rrd = args.rrd if args.rrd is not None else make_recording(args, folder)
        if not rrd.is_file():
            raise SystemExit(f"error: no recording at {rrd}")
        web, grpc = free_port(), free_port()
        log = open(folder / "rerun.log", "wb")  # noqa: SIM115 — closed in the finally clause
        server = subprocess.Popen([rerun_binary(), "--web-viewer", "--renderer", "webgl", "--web-viewer-port",
                                   str(web), "--port", str(grpc), str(rrd)], stdout=log, stderr=subprocess.STDOUT,
                                  start_new_session=True)
        wait_for_port(web, 60.0, server)
        wait_for_port(grpc, 60.0, server)
        url = (f"http://127.0.0.1:{web}/?url={quote(f'rerun+http://127.0.0.1:{grpc}/proxy', safe='')}"
               "&renderer=webgl")
        print(f"viewer: {url} ({rrd})", flush=True)
        shoot(url, args.out, args)
    finally:
        if server is not None and server.poll() is None:
            os.killpg(server.pid, signal.SIGTERM)  # the CLI wrapper and the viewer binary it started
            try:
                server.wait(10)
            except subprocess.TimeoutExpired:
                os.killpg(server.pid, signal.SIGKILL)
        if log is not None:
            log.close()
        if args.keep:
            print(f"kept: {folder}")
        else:
            shutil.rmtree(folder, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
