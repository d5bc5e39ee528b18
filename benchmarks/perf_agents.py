"""Agent speed: milliseconds per decision for every agent, with the particle memories full.

For each agent on PointMass-d2, PointMass-d8 and Reacher-2link (one BLAS thread):

1. ``--warmup`` decisions of the agent's own training loop (SARSA order, as the runner; default 600,
   past the early state rescales, which a run makes while its memory is small);
2. every particle memory the agent owns (its critic's field, a value field, a GP model's
   structure) is topped up to its capacity with the agent's own insert, at jittered copies of
   its particles (state coordinates jittered, actions kept, targets = the current prediction);
3. ``--decisions`` timed decisions (default 1000, one rescale period, so the periodic rescale's
   refactor of an exact field is amortised as in a run), split into act (both ``act`` calls of a
   decision are the same call: one per decision), update and env (the action repeat's control steps);
   by default every agent of a task is built and filled first and the agents are then timed in
   ``--rounds`` interleaved rounds (a random order per round), so load that comes and goes on shared
   cores falls on every agent alike (``--rounds 1``: one agent after another).
4. a second table: each agent's ×cho against the cheapest field agent's at the same memory size.
5. with ``--methods PATH ...`` (e.g. ``critic.update max_value``), a third table: the ms per timed decision
   spent in each of those methods of the agents that have them (where an agent's decision goes).

Each time is printed in ms and as a ratio to ``scipy.linalg.cho_solve`` of one right-hand side
at N = 1000, d = 24, measured in the same run (issue 10's targets: a field agent ≤ 2× at d_a = 2
and ≤ 4× at d_a = 8, per decision).

    OPENBLAS_NUM_THREADS=1 python benchmarks/perf_agents.py [--agents ...] [--tasks ...] [-o [AGENT:]key=value ...]
"""

from __future__ import annotations

import argparse
import os
import time

import grl_bench  # before numpy: it sets the one-BLAS-thread, SIMD and MUJOCO_GL defaults (docs/design.md §8)

# isort: split
import numpy as np
import scipy.linalg

from grl_bench.agent import Agent, agent_names, make_agent
from grl_bench.envs import task_spec
from grl_bench.field import ReinforcementField
from grl_bench.field.kernel import ARDRBFKernel

TASKS = ["grl_bench/PointMass-d2-v0", "grl_bench/PointMass-d8-v0", "grl_bench/Reacher-2link-v0"]
SKIP = {"random", "oracle"}  # no learning: nothing to time
METHOD = "method:"
"""Prefix of a timed method's key in a timing dict (``--methods``), beside act, update and env."""


def cho_solve_reference(repeats: int = 200) -> float:
    """Seconds for one cho_solve at N = 1000, d = 24 (the unit of every ratio)."""
    rng = np.random.default_rng(0)
    Z = rng.uniform(-1, 1, (1000, 24))
    K = ARDRBFKernel.from_lengthscales(np.full(24, 1.5), 4.0)(Z)
    K[np.diag_indices(1000)] += 0.5
    c = scipy.linalg.cho_factor(K, lower=True, check_finite=False)
    y = rng.normal(size=1000)
    runs = []
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(repeats // 5):
            scipy.linalg.cho_solve(c, y, check_finite=False)
        runs.append((time.perf_counter() - t0) / (repeats // 5))
    return float(np.median(runs))


def memories(agent: Agent) -> list[object]:
    """The particle memories the agent owns: fields, and GP models built on a field (``structure``)."""
    found: list[object] = []
    seen: set[int] = set()

    def walk(obj: object, depth: int) -> None:
        if id(obj) in seen or depth > 4:
            return
        seen.add(id(obj))
        if isinstance(obj, ReinforcementField):
            found.append(obj)
            return
        if isinstance(getattr(obj, "structure", None), ReinforcementField) and hasattr(obj, "insert"):
            found.append(obj)  # a vector GP: fill it through its own insert, never its structure alone
            return
        for v in getattr(obj, "__dict__", {}).values():
            if not isinstance(v, np.ndarray | int | float | str | bool):
                walk(v, depth + 1)

    walk(agent, 0)
    return found


def top_up(mem: object, rng: np.random.Generator) -> None:
    """Fill a memory to capacity with jittered copies of its particles (its own insert)."""
    field = mem if isinstance(mem, ReinforcementField) else mem.structure  # type: ignore[attr-defined]
    if field.size == 0:
        return
    ds = field.state_dim
    jitter = 0.3 * field.kernel.lengthscales[:ds]
    while field.size < field.memory.capacity:
        z = field.memory.Z[rng.integers(field.size)].copy()
        z[:ds] += jitter * rng.standard_normal(ds)
        if isinstance(mem, ReinforcementField):
            mem.insert(z, float(mem.value(z)[0]))
        else:
            mem.insert(z, mem.predict(z)[0])  # type: ignore[attr-defined]


def wrap_methods(agent: Agent, paths: list[str]) -> dict[str, float]:
    """Wrap each dotted method path of ``agent`` that it has (e.g. ``critic.update``, ``max_value``)
    with a timer; returns the dict of seconds spent in each, which the wrappers fill (a path the
    agent lacks is left out). Nested calls count in both: a method's time includes its callees'."""
    spent: dict[str, float] = {}
    for path in paths:
        *owner_path, attr = path.split(".")
        owner: object = agent
        for part in owner_path:
            owner = getattr(owner, part, None)
        method = getattr(owner, attr, None)
        if not callable(method):
            continue
        spent[path] = 0.0

        def timed(*args: object, _method=method, _path=path, **kwargs: object) -> object:  # noqa: ANN001
            t0 = time.perf_counter()
            try:
                return _method(*args, **kwargs)
            finally:
                spent[_path] += time.perf_counter() - t0

        setattr(owner, attr, timed)
    return spent


def agent_options(name: str, options: list[str] | None) -> list[str]:
    """The options of ``options`` that apply to agent ``name``: every ``key=value`` and every
    ``name:key=value`` (its prefix dropped), so one run can change one agent and time the others as they are."""
    out = []
    for option in options or []:
        scope, sep, rest = option.partition(":")
        if not sep or "=" in scope:
            out.append(option)
        elif scope == name:
            out.append(rest)
    return out


class TimedAgent:
    """One agent on its own env, run through ``warmup`` decisions of its training loop and with every
    memory topped up to capacity; :meth:`run` then times further decisions (act, update, env)."""

    def __init__(self, name: str, task: str, warmup: int, seed: int = 0, options: list[str] | None = None,
                 methods: list[str] | None = None) -> None:
        self.name = name
        self.env = grl_bench.make_env(task)
        self.repeat = task_spec(task).default_action_repeat
        self.agent = make_agent(name, self.env, seed=seed, overrides=agent_options(name, options))
        # a run of `warmup` decisions, as the runner tells it: the deep agents' warm-up is then 10 % of
        # it and their first gradient step comes after one batch (≤ 256 decisions), inside the warm-up
        self.agent.set_budget(warmup)
        self.obs, _ = self.env.reset(seed=seed)
        self.action = self.agent.act(self.obs)
        self.run(warmup)
        rng = np.random.default_rng(seed)
        for mem in memories(self.agent):
            top_up(mem, rng)
        self.method_s = wrap_methods(self.agent, methods or [])  # timed decisions only

    def run(self, decisions: int) -> dict[str, float]:
        """Seconds spent in act, update and env over ``decisions`` decisions."""
        agent, env = self.agent, self.env
        totals = {"act": 0.0, "update": 0.0, "env": 0.0}
        for _ in range(decisions):
            t0 = time.perf_counter()
            rewards = []
            terminated = truncated = False
            for _ in range(self.repeat):
                next_obs, r, terminated, truncated, _ = env.step(self.action)
                rewards.append(r)
                if terminated or truncated:
                    break
            t1 = time.perf_counter()
            next_action = agent.act(next_obs)
            t2 = time.perf_counter()
            end = terminated or truncated
            agent.update(self.obs, self.action, float(np.mean(rewards)), next_obs, next_action, terminated, end)
            t3 = time.perf_counter()
            totals["env"] += t1 - t0
            totals["act"] += t2 - t1
            totals["update"] += t3 - t2
            if end:
                agent.end_episode()
                self.obs, _ = env.reset()
                self.action = agent.act(self.obs)
            else:
                self.obs, self.action = next_obs, next_action
        return totals


def time_agent(name: str, task: str, warmup: int, decisions: int, seed: int = 0,
               options: list[str] | None = None, methods: list[str] | None = None) -> dict[str, float]:
    """Mean seconds per decision of act, update and env, after filling the memories (``options``:
    ``key=value`` overrides of the agent's config, as ``grl-bench run -o``)."""
    timed = TimedAgent(name, task, warmup, seed, options, methods)
    out = {k: v / decisions for k, v in timed.run(decisions).items()}
    out |= {METHOD + k: v / decisions for k, v in timed.method_s.items()}
    out["particles"] = float(timed.agent.particle_count)
    return out


def time_interleaved(names: list[str], task: str, warmup: int, decisions: int, rounds: int,
                     options: list[str] | None = None, seed: int = 0,
                     methods: list[str] | None = None) -> tuple[dict[str, dict[str, float]], float]:
    """Every agent of ``names`` built and filled first, then timed in ``rounds`` rounds of
    decisions / rounds decisions each, the agents in a new random order every round, with a
    ``cho_solve`` reference in every round: load that comes and goes on shared cores falls on every
    agent alike. Returns (per agent: mean seconds per decision of act, update, env, and its
    particles; the mean cho_solve seconds)."""
    timed = {n: TimedAgent(n, task, warmup, seed, options, methods) for n in names}
    totals = {n: {"act": 0.0, "update": 0.0, "env": 0.0} for n in names}
    chunk = max(decisions // rounds, 1)
    order_rng = np.random.default_rng(seed)
    cho = []
    for _ in range(rounds):
        cho.append(cho_solve_reference())
        for n in order_rng.permutation(names):
            for k, v in timed[n].run(chunk).items():
                totals[n][k] += v
    out = {}
    for n in names:
        out[n] = {k: v / (chunk * rounds) for k, v in totals[n].items()}
        out[n] |= {METHOD + k: v / (chunk * rounds) for k, v in timed[n].method_s.items()}
        out[n]["particles"] = float(timed[n].agent.particle_count)
    return out, float(np.mean(cho))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--agents", nargs="+", default=None, help="agent names (default: every learning agent)")
    ap.add_argument("--tasks", nargs="+", default=TASKS, help="task ids")
    ap.add_argument("--warmup", type=int, default=600,
                    help="decisions before the memories are topped up (≥ 256: past the deep agents' first batch; "
                    "≥ 500: past the early rescales at 100, 250 and 500 states, which a real run makes with a "
                    "small memory, not a full one)")
    ap.add_argument("--decisions", type=int, default=1000,
                    help="timed decisions (1000: one period of the state-lengthscale rescale, so an exact field's "
                    "O(N³) refactor at each rescale is amortised as in a run)")
    ap.add_argument("--rounds", type=int, default=10,
                    help="interleave the agents of a task in this many rounds (each agent's decisions split "
                    "evenly, a random agent order per round), so a load on shared cores falls on all alike; "
                    "1: each agent's decisions in one go, one after the other")
    ap.add_argument("--option", "-o", dest="options", action="append", default=[], metavar="KEY=VALUE",
                    help="an agent option for every timed agent (repeatable), e.g. -o critic.capacity=3000, or "
                    "for one: -o successor_field:critic.solver_steps=1")
    ap.add_argument("--methods", nargs="+", default=[], metavar="PATH",
                    help="also time these methods of each agent that has them (dotted paths from the agent, e.g. "
                    "critic.update max_value critic.psi.settle): ms per timed decision, in a third table")
    args = ap.parse_args(argv)
    if args.rounds < 1 or args.decisions < args.rounds:
        ap.error(f"need 1 <= --rounds <= --decisions, got --rounds {args.rounds} --decisions {args.decisions}")
    agents = args.agents or [a for a in agent_names() if a not in SKIP]
    scopes = {o.partition(":")[0] for o in args.options if ":" in o and "=" not in o.partition(":")[0]}
    if scopes - set(agents):
        ap.error(f"-o scoped to {sorted(scopes - set(agents))}, which are not timed here; timed: {', '.join(agents)}")
    how = (f"interleaved in {args.rounds} rounds, one cho_solve per round (their mean)" if args.rounds > 1 else
           "one agent after another, cho_solve measured just before and after each row (their mean)")
    print(f"BLAS threads {os.environ['OPENBLAS_NUM_THREADS']}; {args.decisions} timed decisions after "
          f"{args.warmup} warm-up and a full memory, {how}; ×cho = ratio to one cho_solve (N = 1000, d = 24, "
          "one right-hand side)\n")
    print("| task | agent | particles | act ms (×cho) | update ms (×cho) | env ms (×cho) | "
          "agent ms (×cho) | cho_solve ms |")
    print("|---|---|---|---|---|---|---|---|")
    per_task: dict[str, dict[str, tuple[float, float]]] = {}
    method_rows: list[str] = []
    for task in args.tasks:
        if args.rounds > 1:
            results, cho = time_interleaved(agents, task, args.warmup, args.decisions, args.rounds, args.options,
                                            methods=args.methods)
            rows = [(name, results[name], cho) for name in agents]
        else:
            rows = []
            for name in agents:
                before = cho_solve_reference()
                r = time_agent(name, task, args.warmup, args.decisions, options=args.options, methods=args.methods)
                rows.append((name, r, 0.5 * (before + cho_solve_reference())))
        for name, r, cho in rows:
            agent_s = r["act"] + r["update"]
            cells = [f"{r[k] * 1e3:.2f} ({r[k] / cho:.1f}×)" for k in ("act", "update", "env")]
            print(f"| {task.split('/')[-1]} | {name} | {r['particles']:.0f} | {' | '.join(cells)} | "
                  f"{agent_s * 1e3:.2f} ({agent_s / cho:.1f}×) | {cho * 1e3:.2f} |", flush=True)
            per_task.setdefault(task, {})[name] = (agent_s / cho, r["particles"])
            method_rows += [f"| {task.split('/')[-1]} | {name} | `{k.removeprefix(METHOD)}` | {v * 1e3:.2f} | "
                            f"{v / agent_s:.2f} |" for k, v in r.items() if k.startswith(METHOD)]
    print_against_cheapest(per_task)
    if method_rows:
        print("\n| task | agent | method | ms per decision | share of agent ms |")
        print("|---|---|---|---|---|")
        print("\n".join(method_rows))


def print_against_cheapest(per_task: dict[str, dict[str, tuple[float, float]]]) -> None:
    """Each agent's cost per decision as a ratio to the cheapest field agent's (an agent with particles)
    at the same memory size, on the same task (issue 39's target: ≤ 2×), from the ×cho costs (each
    row's own reference, so load that drifts between rows cancels)."""
    print("\n| task | agent | particles | agent ×cho | × cheapest field agent (same particles) |")
    print("|---|---|---|---|---|")
    for task, rows in per_task.items():
        for name, (ratio, particles) in rows.items():
            peers = [r for n, (r, p) in rows.items() if p == particles and p > 0]
            cell = f"{ratio / min(peers):.2f}" if particles > 0 else "—"
            print(f"| {task.split('/')[-1]} | {name} | {particles:.0f} | {ratio:.1f} | {cell} |")


if __name__ == "__main__":
    main()
