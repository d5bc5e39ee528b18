"""The field sets its own scale from the data it sees (issue 22; docs/design.md §3.1).

Two pieces, both pure NumPy:

* :class:`RunningMoments` — per-dimension mean and variance of the states the agent has
  visited, by Chan et al.'s parallel update of Welford's algorithm (exact for any batching,
  stable in one pass), as deep-RL agents normalise their observations (SB3's ``VecNormalize``,
  SimBa's running normaliser). The particles stay in raw units; only the kernel's lengthscales
  move, so a rescale is one rebuild of the precision matrix.
* :func:`block_lengthscales` — the state block's lengthscales by the √d rule on the block's
  overall visited spread (the default 'data' rule), and :func:`data_lengthscales` — each
  dimension's own by Scott's bandwidth rule on its visited spread ('data_per_dim').
"""

from __future__ import annotations

import numpy as np

from grl_bench.field.kernel import Array

MIN_STD = 1e-3
"""Floor of a visited spread, in the units of φ(s): a dimension that has not moved yet (a constant
target, a velocity at rest) gets this spread instead of 0."""


class RunningMoments:
    """Per-dimension count, mean and M2 (sum of squared deviations) of a stream of vectors."""

    def __init__(self, dim: int) -> None:
        if dim < 0:
            raise ValueError(f"dim must be >= 0, got {dim}")
        self.dim = int(dim)
        self.count = 0
        self.mean = np.zeros(dim)
        self.m2 = np.zeros(dim)

    def add(self, x: Array) -> None:
        """Add one vector (d,) or a batch (n, d): Chan et al.'s merge of two sets of moments."""
        x = np.atleast_2d(np.asarray(x, dtype=np.float64))
        if x.shape[1] != self.dim:
            raise ValueError(f"vectors must have dim {self.dim}, got shape {x.shape}")
        n = x.shape[0]
        if n == 0:
            return
        mean_b = x.mean(0)
        m2_b = ((x - mean_b) ** 2).sum(0)
        total = self.count + n
        delta = mean_b - self.mean
        self.mean = self.mean + delta * (n / total)
        self.m2 = self.m2 + m2_b + delta**2 * (self.count * n / total)
        self.count = total

    @property
    def var(self) -> Array:
        """Population variance per dimension (0 before two vectors were seen)."""
        return self.m2 / self.count if self.count > 1 else np.zeros(self.dim)

    @property
    def std(self) -> Array:
        """√var per dimension."""
        return np.sqrt(self.var)

    def state_dict(self) -> dict[str, object]:
        """Count, mean and M2."""
        return {"count": self.count, "mean": self.mean.copy(), "m2": self.m2.copy()}

    def load_state_dict(self, state: dict[str, object]) -> None:
        """Inverse of :meth:`state_dict`."""
        self.count = int(state["count"])  # type: ignore[call-overload]
        self.mean = np.asarray(state["mean"], dtype=np.float64).copy()
        self.m2 = np.asarray(state["m2"], dtype=np.float64).copy()


def data_lengthscales(std: Array, base: float, n_points: int, dim: int, min_std: float = MIN_STD) -> Array:
    """ℓ_d = base · max(std_d, min_std) · n^(−1/(D+4)): Scott's rule for the bandwidth of a
    D-dimensional Gaussian kernel smoother over n points (Scott, *Multivariate Density
    Estimation*, 1992, eq. 6.42), with std_d the visited spread of each dim.

    The field is a kernel smoother over its n particles in the D = d_s + d_a dims of z, so the rule
    resolves finer where the memory covers the visited set densely (small D) and widens as D grows,
    where n particles cannot cover it (n^(−1/(D+4)) is 0.50 at n = 1000, D = 6 and 0.78 at D = 24).
    """
    std = np.asarray(std, dtype=np.float64).reshape(-1)
    if base <= 0:
        raise ValueError(f"base lengthscale must be > 0, got {base}")
    if n_points < 1 or dim < 1:
        raise ValueError(f"need n_points >= 1 and dim >= 1, got {n_points}, {dim}")
    return base * np.maximum(std, min_std) * float(n_points) ** (-1.0 / (dim + 4))


def block_lengthscales(std: Array, base: float, min_std: float = MIN_STD) -> Array:
    """ℓ_d = base · √d · s̄ on every one of the d state dims, s̄ = √(mean_d std_d²) the RMS visited
    spread of the block: the √d rule of high-dimensional GP regression (Hvarfner et al. 2024),
    on the state block divided by its one overall visited spread.

    One scale for the whole block keeps the dims' relative scales as φ(s) gives them, so a dim that
    barely moves (a velocity near rest) is not stretched to the size of one that spans the arena,
    which per-dim standardisation (:func:`data_lengthscales`) does.
    """
    std = np.asarray(std, dtype=np.float64).reshape(-1)
    if base <= 0:
        raise ValueError(f"base lengthscale must be > 0, got {base}")
    rms = max(float(np.sqrt(np.mean(std**2))) if std.size else 1.0, min_std)
    return np.full(std.shape[0], base * np.sqrt(max(std.shape[0], 1)) * rms)


EARLY_RESCALES: tuple[int, ...] = (100, 250, 500)
"""States seen at the first rescales, before the regular period takes over."""


class StateScale:
    """The visited-state moments of one field and its rescale schedule.

    :meth:`observe` adds a state and says whether a rescale is due: after 100, 250 and 500 states,
    then every ``every`` states. :meth:`lengthscales` is the 'data' rule's state block.
    """

    def __init__(self, state_dim: int, every: int) -> None:
        if every < 1:
            raise ValueError(f"rescale period must be >= 1, got {every}")
        self.moments = RunningMoments(state_dim)
        self.every = int(every)
        self.observed = 0
        self.rescales = 0

    def observe(self, phi_s: Array) -> bool:
        """Add φ(s); True when a rescale is due now."""
        self.moments.add(phi_s)
        self.observed += 1
        return self.observed in EARLY_RESCALES or self.observed % self.every == 0

    def units(self, min_std: float = MIN_STD) -> Array:
        """The visited spread per state dim, floored (1 before two states were seen)."""
        if self.moments.count < 2:
            return np.ones(self.moments.dim)
        return np.maximum(self.moments.std, min_std)

    def lengthscales(self, base: float, per_dim: bool = False, n_points: int = 1, dim: int = 1) -> Array:
        """The state lengthscales from the visited spread: the block rule (:func:`block_lengthscales`),
        or with ``per_dim`` Scott's rule on every dim's own spread for a smoother over
        ``n_points`` particles in ``dim`` dims (:func:`data_lengthscales`)."""
        if per_dim:
            return data_lengthscales(self.units(), base, n_points, dim)
        return block_lengthscales(self.units(), base)

    def state_dict(self) -> dict[str, object]:
        """Moments and counters."""
        return {"moments": self.moments.state_dict(), "observed": self.observed, "rescales": self.rescales}

    def load_state_dict(self, state: dict[str, object]) -> None:
        """Inverse of :meth:`state_dict`."""
        self.moments.load_state_dict(state["moments"])  # type: ignore[arg-type]
        self.observed = int(state["observed"])  # type: ignore[call-overload]
        self.rescales = int(state["rescales"])  # type: ignore[call-overload]
