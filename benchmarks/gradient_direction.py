"""Where does the field's action gradient point? Oracle, density, prior mean (issue: ∇_θQ⁺ pulls the wrong way).

One harness run of a Langevin agent on a product-kernel field; at every evaluation after the
first, at 50 particle states of its memory (their raw observation obs = φ(s)·obs_scale, so the
task's scripted oracle can be queried) and 8 uniform actions θ each, it prints for the field as
it is (prior mean m₀) and for the same particles with the mean recomputed at m₀' = mean(q)
(α' = α − (m₀' − m₀) P 1), and with a state-dependent prior mean m₀(s) = V̂(s), the kernel
regression of q on the state alone (α'' = P (q − V̂(S)); V̂ has no θ-gradient, so ∇_θQ⁺ is then
the gradient of the advantage part):

* cos(∇_θQ⁺, θ_oracle − θ): does the gradient point toward the oracle's action?
* cos(∇_θQ⁺, θ_nn − θ), θ_nn the action of the particle nearest in kernel distance to (s, θ),
  and cos(∇_θQ⁺, ∇_θρ), ρ(z) = Σ_i k(z, z_i) the kernel density: is it density-seeking?
* corr over the 8 actions of Q⁺ with ρ and with −‖θ − θ_oracle‖.

The header of each table also gives cos(θ_nn − θ, θ_oracle − θ): how far density-seeking is oracle-seeking
anyway (when the memory's actions are already near the oracle's).

    python benchmarks/gradient_direction.py --task grl_bench/PointMass-d2-v0 --agent continuous_rf_sarsa \\
        --steps 30000 --seed 0
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import grl_bench  # noqa: F401  (before numpy: its numeric defaults apply only then, docs/design.md §8)

# isort: split
import numpy as np

from grl_bench.field.kernel import ARDRBFKernel, sq_dist_rows
from grl_bench.harness.runner import NullRecorder, run

sys.path.insert(0, str(Path(__file__).resolve().parent))
from probe import add_run_arguments, run_config  # noqa: E402  (a sibling module, not a package)

COLUMNS = ("cos_oracle", "cos_nn", "cos_density", "corr_density", "corr_oracle")


def _cos(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cosine; NaN where either row is (numerically) zero."""
    na, nb = np.linalg.norm(a, axis=1), np.linalg.norm(b, axis=1)
    ok = (na > 1e-12) & (nb > 1e-12)
    return np.where(ok, (a * b).sum(1) / np.where(ok, na * nb, 1.0), np.nan)


def _corr(x: np.ndarray, y: np.ndarray) -> float:
    """Pearson correlation, NaN when either is constant."""
    return float(np.corrcoef(x, y)[0, 1]) if x.std() > 1e-12 and y.std() > 1e-12 else float("nan")


class GradientDirectionProbe(NullRecorder):
    """A runner recorder that compares ∇_θQ⁺ with the oracle's and the memory's actions at each evaluation."""

    def __init__(self, states: int = 50, actions: int = 8, seed: int = 0) -> None:
        self.states, self.actions = states, actions
        self.rng = np.random.default_rng(seed)
        self.rows: list[dict[str, Any]] = []

    def on_evaluation(self, env_steps: int, env: Any, agent: Any, mean_score: float, normalised: float) -> None:
        critic = getattr(agent, "critic", None)
        if env_steps == 0 or critic is None or critic.field.size == 0:
            return
        f, d_s, oracle = critic.field, critic.state_dim, agent.info.oracle
        if type(f.kernel) is not ARDRBFKernel or oracle is None:
            raise SystemExit("needs a product-kernel field (action_kernel=product) and a task with an oracle")
        Z, q, a = f.memory.Z, f.memory.q, f.action_dims
        m0, m1 = f.prior_mean, float(q.mean())
        inv_ls = 1.0 / f.kernel.lengthscales[:d_s]
        K_s = np.exp(-0.5 * sq_dist_rows(Z[:, :d_s] * inv_ls, Z[:, :d_s] * inv_ls))
        v = K_s @ q / K_s.sum(1)  # V̂(s_i): kernel regression of q on the state alone
        alphas = {"field": f.alpha.copy(), "centred": f.alpha - (m1 - m0) * f.precision_matvec(np.ones(f.size)),
                  "state": f.precision_matvec(q - v)}
        means = {"field": np.full(f.size, m0), "centred": np.full(f.size, m1), "state": v}
        acc: dict[str, dict[str, list[float]]] = {k: {c: [] for c in COLUMNS} for k in alphas}
        ref: list[float] = []
        idx = self.rng.choice(f.size, size=min(self.states, f.size), replace=False)
        for i in idx:
            phi = Z[i, :d_s]
            theta = self.rng.uniform(-1.0, 1.0, (self.actions, f.kernel.dim - d_s))
            X = np.hstack([np.tile(phi, (self.actions, 1)), theta])
            K = f.cross_kernel(X)
            to_oracle = oracle(phi * agent.info.obs_scale) - theta
            to_nn = Z[K.argmax(1), a] - theta
            density = K.sum(1)
            grad_density = f.kernel.weighted_input_gradient(X, Z, np.ones(f.size), a)
            ref.extend(_cos(to_nn, to_oracle))
            for k, alpha in alphas.items():
                value = means[k][i] + K @ alpha
                grad = f.kernel.weighted_input_gradient(X, Z, alpha, a)
                acc[k]["cos_oracle"].extend(_cos(grad, to_oracle))
                acc[k]["cos_nn"].extend(_cos(grad, to_nn))
                acc[k]["cos_density"].extend(_cos(grad, grad_density))
                acc[k]["corr_density"].append(_corr(value, density))
                acc[k]["corr_oracle"].append(_corr(value, -np.linalg.norm(to_oracle, axis=1)))
        # sanity: at m₀ the recomputed gradient is the field's own
        check = f.action_gradient(X) - f.kernel.weighted_input_gradient(X, Z, alphas["field"], a)
        assert np.abs(check).max() < 1e-6 * (1.0 + np.abs(f.action_gradient(X)).max()), check
        self.rows.append({"env_steps": env_steps, "score": normalised, "particles": f.size, "m0": m0,
                          "mean_q": m1, "std_q": float(q.std()), "ref": float(np.nanmean(ref)),
                          **{k: {c: float(np.nanmean(v)) for c, v in d.items()} for k, d in acc.items()}})


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_run_arguments(ap, steps=30000)
    args = ap.parse_args(argv)
    probe = GradientDirectionProbe(seed=args.seed)
    run(run_config(ap, args), recorder=probe)
    if not probe.rows:
        raise SystemExit(f"agent {args.agent!r} has no particle critic to probe")
    for r in probe.rows:
        print(f"\n**{args.task} {args.agent} seed {args.seed} — {r['env_steps']} env steps**: score {r['score']:.2f}, "
              f"N = {r['particles']}, mean(q) = {r['mean_q']:.3f}, std(q) = {r['std_q']:.3f}, m₀ = {r['m0']:.3f}; "
              f"reference cos(θ_nn − θ, θ_oracle − θ) = {r['ref']:+.3f}\n")
        print("| mean | cos(∇Q⁺, θ_oracle − θ) | cos(∇Q⁺, θ_nn − θ) | cos(∇Q⁺, ∇ρ) | corr(Q⁺, ρ) "
              "| corr(Q⁺, −‖θ − θ_oracle‖) |")
        print("|---|---|---|---|---|---|")
        for k, label in (("field", f"m₀ = {r['m0']:.3f}"), ("centred", f"m₀' = mean(q) = {r['mean_q']:.3f}"),
                         ("state", "m₀(s) = V̂(s)")):
            print(f"| {label} | " + " | ".join(f"{r[k][c]:+.3f}" for c in COLUMNS) + " |")


if __name__ == "__main__":
    main()
