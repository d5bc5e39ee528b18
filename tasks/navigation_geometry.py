"""Geometry of the navigation arena: its layout, the planner, the geodesic distance field and the
action operators.

Split out of :mod:`tasks.navigation`, whose module docstring is the task's specification (the
arena table, the operators, the planner, the geodesic reward). This module is the geometry that
specification uses, plain numpy and scipy without MuJoCo, and :mod:`tasks.navigation` re-exports
every public name of it:

- the arena: :data:`ARENA`, an :class:`grl_bench.envs.ArenaLayout` (the engine's typed layout,
  handed to agents and the recorder as ``TaskInfo.arena``), and :func:`obstacle_map`;
- the planner: :func:`grown_octagon`, :class:`VisibilityGraphPlanner`, the cached :func:`planner`,
  :func:`shortest_path` and :func:`shortest_path_to_flag`;
- the geodesic distance field: :func:`clearance_to_rectangles`, :class:`GeodesicField` and the
  cached :func:`geodesic_field`;
- the action operators θ → polyline of the agent's centre: :class:`PolarOperator`,
  :class:`WaypointsOperator` and :func:`make_operator`, with f_A⁺ and the structured primitives.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from grl_bench.envs import ArenaLayout, Rect
from grl_bench.field.kernel import Array

BODY_RADIUS = 0.04  # the agent's radius (m): the planner and the field keep it off every obstacle
GEODESIC_CELL = 0.01  # grid spacing (m) of the geodesic distance field
R_MAX = 0.25  # the operators' reach (m): the longest straight move of one decision
WAYPOINT_COUNTS = (2, 4, 8)  # the K of the WaypointsK operators
CLOCK_DIRECTIONS = np.deg2rad(np.arange(0.0, 360.0, 30.0))  # f_A⁺'s 12 headings (from +x, ccw)


# --------------------------------------------------------------------------- arena


def _walls(half: float, thickness: float) -> tuple[Rect, ...]:
    out = half + thickness
    return (
        Rect("wall_south", -out, out, -out, -half),
        Rect("wall_north", -out, out, half, out),
        Rect("wall_west", -out, -half, -half, half),
        Rect("wall_east", half, out, -half, half),
    )


ARENA = ArenaLayout(
    bounds=Rect("floor", -1.0, 1.0, -1.0, 1.0),
    walls=_walls(1.0, 0.05),
    obstacles=(
        Rect("trap_top", -0.35, 0.35, 0.25, 0.35),
        Rect("trap_side", 0.35, 0.45, -0.45, 0.35),
        Rect("shelf", 0.45, 1.0, -0.10, 0.0),
        Rect("baffle", -1.0, -0.65, 0.25, 0.35),
    ),
    flag=(0.7, 0.7),
    flag_radius=0.08,
    start_centre=(-0.7, -0.7),
    start_half_size=0.1,
    body_radius=BODY_RADIUS,
)


def obstacle_map() -> ArenaLayout:
    """The arena's geometry (walls and obstacles as rectangles, flag, start, bounds)."""
    return ARENA


# --------------------------------------------------------------------------- planner


def grown_octagon(rect: Rect, clearance: float, circumscribed: bool = False) -> Array:
    """An octagon approximating ``rect`` grown by a disk of radius ``clearance`` (8 × 2, ccw).

    Inscribed (default): the corners cut by the chords between the arc ends, so the octagon
    lies inside the grown rectangle. Circumscribed: the corners cut by the 45° tangents of
    the arcs, so the octagon contains it.
    """
    c = clearance
    t = c * (math.sqrt(2.0) - 1.0) if circumscribed else 0.0
    x0, x1, y0, y1 = rect.x_min, rect.x_max, rect.y_min, rect.y_max
    return np.array([
        [x1 + c, y0 - t], [x1 + c, y1 + t], [x1 + t, y1 + c], [x0 - t, y1 + c],
        [x0 - c, y1 + t], [x0 - c, y0 - t], [x0 - t, y0 - c], [x1 + t, y0 - c],
    ])


class VisibilityGraphPlanner:
    """Shortest paths of a disk of radius ``clearance`` among the layout's rectangles.

    Exact for the octagon obstacles (:func:`grown_octagon`). Each rectangle grown by the radius c
    is a rounded rectangle. With inscribed octagons (the default: the rectangle grown by c along
    the axes, corners cut by the chords between the arc ends) every collision-free path of the
    disk's centre avoids the octagons, so the length is a lower bound on any path the body can
    take, and a tight one (the chords lie within 0.3 c of the arcs); with circumscribed ones
    every path it returns is collision-free. Vertices: the octagons' corners inside the arena;
    edges: segments that enter no octagon's interior; all-pairs shortest paths between vertices
    are computed once (Floyd–Warshall), so a query costs one visibility test from the start and
    one to the goal.
    """

    _EPS = 1e-9

    def __init__(self, layout: ArenaLayout = ARENA, clearance: float = BODY_RADIUS,
                 circumscribed: bool = False) -> None:
        if not clearance > 0:
            raise ValueError(f"clearance={clearance} must be > 0")
        self.layout = layout
        self.clearance = float(clearance)
        self.circumscribed = circumscribed
        polys = np.stack([grown_octagon(r, clearance, circumscribed) for r in layout.rectangles()])
        edges = np.roll(polys, -1, axis=1) - polys
        normals = np.stack([edges[..., 1], -edges[..., 0]], axis=-1)
        normals /= np.linalg.norm(normals, axis=-1, keepdims=True)
        self._normals = normals  # (P, 8, 2), outward
        self._offsets = np.einsum("pkd,pkd->pk", normals, polys) - self._EPS  # inside: n·x < offset
        b = layout.bounds
        verts = polys.reshape(-1, 2)
        in_arena = ((verts[:, 0] >= b.x_min + clearance - 1e-12) & (verts[:, 0] <= b.x_max - clearance + 1e-12)
                    & (verts[:, 1] >= b.y_min + clearance - 1e-12) & (verts[:, 1] <= b.y_max - clearance + 1e-12))
        verts = verts[in_arena]
        verts = verts[~self._inside_any(verts)]
        self.vertices = np.unique(np.round(verts, 12), axis=0)
        n = len(self.vertices)
        ii, jj = np.triu_indices(n, 1)
        clear = self.segments_clear(self.vertices[ii], self.vertices[jj])
        dist = np.full((n, n), np.inf)
        np.fill_diagonal(dist, 0.0)
        lengths = np.linalg.norm(self.vertices[ii] - self.vertices[jj], axis=1)
        dist[ii[clear], jj[clear]] = lengths[clear]
        dist[jj[clear], ii[clear]] = lengths[clear]
        nxt = np.where(np.isfinite(dist), np.arange(n)[None, :], -1)
        for k in range(n):  # Floyd–Warshall, vectorised over (i, j)
            via = dist[:, k:k + 1] + dist[k:k + 1, :]
            better = via < dist
            dist = np.where(better, via, dist)
            nxt = np.where(better, nxt[:, k:k + 1], nxt)
        self._dist = dist
        self._next = nxt

    def _inside_any(self, points: Array) -> Array:
        """Whether each point (n, 2) lies in the interior of some octagon."""
        proj = np.einsum("pkd,nd->npk", self._normals, points)
        return np.any(np.all(proj < self._offsets[None], axis=2), axis=1)

    def is_free(self, point: Array) -> bool:
        """Whether ``point`` is outside every inflated obstacle and inside the arena."""
        p = np.asarray(point, dtype=np.float64).reshape(1, 2)
        b, c = self.layout.bounds, self.clearance
        inside_bounds = b.x_min + c <= p[0, 0] <= b.x_max - c and b.y_min + c <= p[0, 1] <= b.y_max - c
        return bool(inside_bounds and not self._inside_any(p)[0])

    def segments_clear(self, p: Array, q: Array) -> Array:
        """Whether each segment p_i → q_i (arrays (n, 2)) avoids every octagon's interior.

        Cyrus–Beck clipping against each octagon's half-planes; touching a vertex or running
        along an edge is allowed.
        """
        p = np.atleast_2d(p)
        q = np.atleast_2d(q)
        d = q - p
        num = self._offsets[None] - np.einsum("pkd,nd->npk", self._normals, p)  # (n, P, 8)
        den = np.einsum("pkd,nd->npk", self._normals, d)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = num / den
        upper = np.where(den > 0, ratio, np.inf)
        lower = np.where(den < 0, ratio, -np.inf)
        parallel_out = (den == 0) & (num <= 0)
        t_hi = np.minimum(upper.min(axis=2), 1.0)
        t_lo = np.maximum(lower.max(axis=2), 0.0)
        blocked = (t_hi - t_lo > 1e-9) & ~parallel_out.any(axis=2)
        return ~blocked.any(axis=1)

    def _exit_point(self, point: Array) -> Array:
        """``point`` itself when free; else the nearest free point on the boundary of the
        octagons that contain it (the agent may sit just inside an inflated obstacle)."""
        p = np.asarray(point, dtype=np.float64)
        if self.is_free(p):
            return p
        b, c = self.layout.bounds, self.clearance
        q = np.clip(p, [b.x_min + c, b.y_min + c], [b.x_max - c, b.y_max - c])
        candidates = [q]
        for _ in range(3):
            new = []
            for x in candidates:
                proj = np.einsum("pkd,d->pk", self._normals, x)
                inside = np.all(proj < self._offsets, axis=1)
                for pi in np.flatnonzero(inside):
                    for k in range(8):
                        depth = self._offsets[pi, k] - proj[pi, k] + 2 * self._EPS
                        new.append(x + depth * self._normals[pi, k])
            free = [x for x in candidates + new if self.is_free(x)]
            if free:
                return min(free, key=lambda x: float(np.linalg.norm(x - p)))
            candidates = new
        raise ValueError(f"no free point near {p.tolist()}")

    def shortest_path(self, start: Sequence[float] | Array, goal: Sequence[float] | Array) -> tuple[Array, float]:
        """(waypoints (n, 2) from start to goal, length); (start only, inf) when unreachable."""
        s_raw = np.asarray(start, dtype=np.float64)
        s = self._exit_point(s_raw)
        g = self._exit_point(np.asarray(goal, dtype=np.float64))
        head = [s_raw] if not np.allclose(s, s_raw) else []
        lead = float(np.linalg.norm(s - s_raw))
        if self.segments_clear(s, g)[0]:
            best, path = float(np.linalg.norm(g - s)), [s, g]
        else:
            best, path = math.inf, [s]
        n = len(self.vertices)
        if n:
            s_clear = self.segments_clear(np.repeat(s[None], n, 0), self.vertices)
            g_clear = self.segments_clear(self.vertices, np.repeat(g[None], n, 0))
            ds = np.where(s_clear, np.linalg.norm(self.vertices - s, axis=1), np.inf)
            dg = np.where(g_clear, np.linalg.norm(self.vertices - g, axis=1), np.inf)
            total = ds[:, None] + self._dist + dg[None, :]
            i, j = np.unravel_index(int(np.argmin(total)), total.shape)
            if total[i, j] < best:
                best = float(total[i, j])
                path = [s]
                k = int(i)
                path.append(self.vertices[k])
                while k != j:
                    k = int(self._next[k, j])
                    path.append(self.vertices[k])
                path.append(g)
        if not math.isfinite(best):
            return np.array([s_raw]), math.inf
        return np.array(head + path), best + lead


_PLANNERS: dict[tuple[float, bool], VisibilityGraphPlanner] = {}


def planner(clearance: float = BODY_RADIUS, circumscribed: bool = False) -> VisibilityGraphPlanner:
    """The (cached) planner of the arena for a disk of radius ``clearance``."""
    key = (float(clearance), bool(circumscribed))
    if key not in _PLANNERS:
        _PLANNERS[key] = VisibilityGraphPlanner(ARENA, clearance, circumscribed)
    return _PLANNERS[key]


def shortest_path(start: Sequence[float] | Array, goal: Sequence[float] | Array,
                  clearance: float = BODY_RADIUS, circumscribed: bool = False) -> tuple[Array, float]:
    """(waypoints, length) of the shortest path of the agent's centre from start to goal
    (the lower-bound planner by default; :class:`VisibilityGraphPlanner`)."""
    return planner(clearance, circumscribed).shortest_path(start, goal)


def shortest_path_to_flag(start: Sequence[float] | Array) -> float:
    """Length of the shortest path from ``start`` into the flag disk (to its centre − radius)."""
    _, length = shortest_path(start, ARENA.flag)
    return max(0.0, length - ARENA.flag_radius)


# --------------------------------------------------------------------------- geodesic distance field


def clearance_to_rectangles(points: Array, layout: ArenaLayout = ARENA) -> Array:
    """Distance from each point (n, 2) to the nearest wall or obstacle rectangle (0 inside one)."""
    r = layout.rectangle_array()
    p = np.atleast_2d(points)[:, None, :]
    dx = np.maximum(np.maximum(r[None, :, 0] - p[..., 0], p[..., 0] - r[None, :, 1]), 0.0)
    dy = np.maximum(np.maximum(r[None, :, 2] - p[..., 1], p[..., 1] - r[None, :, 3]), 0.0)
    return np.hypot(dx, dy).min(axis=1)


class GeodesicField:
    """Obstacle-aware (geodesic) distance from the agent's centre to the flag disk, on a grid.

    Nodes: a ``cell``-spaced grid over the arena's floor (bounds included). Free nodes keep the
    agent's radius off every wall and obstacle (the rectangles inflated by a disk, exactly).
    Dijkstra (``scipy.sparse.csgraph``) over the free nodes, 16-connected (king and knight
    moves, edge weight = Euclidean length), from a source joined to every free node in sight
    of the flag (planner visibility) by an edge of its exact distance to the disk; so the field
    is exact where the flag is in sight and a 16-connected grid path elsewhere (at most
    1/cos(atan(1/2)/2) − 1 ≈ 2.7 % too long; ``tests/test_navigation.py`` checks it against the
    planner, and docs/field_notes.md has the measured error). A node that is not free (the body
    can sit a millimetre into its inflated obstacle under contact) takes its nearest free node's
    value plus the distance to it.
    :meth:`distance` interpolates bilinearly: a handful of float operations per decision.
    """

    def __init__(self, layout: ArenaLayout = ARENA, cell: float = GEODESIC_CELL) -> None:
        import scipy.ndimage
        import scipy.sparse
        import scipy.sparse.csgraph

        b = layout.bounds
        self.cell = float(cell)
        xs = b.x_min + self.cell * np.arange(int(round((b.x_max - b.x_min) / self.cell)) + 1)
        ys = b.y_min + self.cell * np.arange(int(round((b.y_max - b.y_min) / self.cell)) + 1)
        nx, ny = len(xs), len(ys)
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        nodes = np.stack([gx.ravel(), gy.ravel()], axis=1)
        free = (clearance_to_rectangles(nodes, layout) >= layout.body_radius).reshape(nx, ny)
        ii, jj = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
        rows, cols, weights = [], [], []
        for di, dj in [(1, 0), (0, 1), (1, 1), (1, -1), (1, 2), (2, 1), (1, -2), (2, -1)]:
            i2, j2 = ii + di, jj + dj
            ok = (i2 >= 0) & (i2 < nx) & (j2 >= 0) & (j2 < ny)
            a, c = (ii[ok], jj[ok]), (i2[ok], j2[ok])
            both = free[a] & free[c]
            rows.append((a[0] * ny + a[1])[both])
            cols.append((c[0] * ny + c[1])[both])
            weights.append(np.full(int(both.sum()), self.cell * math.hypot(di, dj)))
        # the source: node nx·ny, joined to each free node in sight of the flag by 1 + its
        # distance to the disk (the offset 1 keeps zero-length edges explicit; subtracted below)
        flag = np.asarray(layout.flag)
        free_idx = np.flatnonzero(free.ravel())
        seen = np.concatenate([
            planner().segments_clear(nodes[chunk], np.repeat(flag[None], len(chunk), 0))
            for chunk in np.array_split(free_idx, max(1, len(free_idx) // 4096))
        ])
        seen_idx = free_idx[seen]
        to_disk = np.maximum(np.linalg.norm(nodes[seen_idx] - flag, axis=1) - layout.flag_radius, 0.0)
        source = nx * ny
        rows.append(np.full(len(seen_idx), source))
        cols.append(seen_idx)
        weights.append(1.0 + to_disk)
        graph = scipy.sparse.coo_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
                                        shape=(source + 1, source + 1)).tocsr()
        dist = scipy.sparse.csgraph.dijkstra(graph, directed=False, indices=source)[:source] - 1.0
        dist = dist.reshape(nx, ny)
        reached = free & np.isfinite(dist)
        if not reached.any():
            raise ValueError("no free grid node is in sight of the flag")
        gap, (ni, nj) = scipy.ndimage.distance_transform_edt(~reached, sampling=self.cell, return_indices=True)
        self.values = np.where(reached, dist, dist[ni, nj] + gap)  # (nx, ny), metres
        self.free = free
        self.xs, self.ys = xs, ys
        self._x0, self._y0 = float(xs[0]), float(ys[0])
        self._inv = 1.0 / self.cell
        self._imax, self._jmax = nx - 2, ny - 2
        self._rows = self.values.tolist()  # nested lists: scalar indexing without numpy overhead
        self._flag = (float(flag[0]), float(flag[1]))
        self._r2 = float(layout.flag_radius) ** 2

    def distance(self, x: float, y: float) -> float:
        """Geodesic distance (m) from the centre (x, y) to the flag disk: 0 inside it, else the
        bilinear interpolation of the grid values (positions off the grid are clamped to it)."""
        fx, fy = self._flag
        if (x - fx) ** 2 + (y - fy) ** 2 <= self._r2:
            return 0.0
        u = (x - self._x0) * self._inv
        v = (y - self._y0) * self._inv
        i = min(max(int(math.floor(u)), 0), self._imax)
        j = min(max(int(math.floor(v)), 0), self._jmax)
        a = min(max(u - i, 0.0), 1.0)
        c = min(max(v - j, 0.0), 1.0)
        r0, r1 = self._rows[i], self._rows[i + 1]
        return ((1.0 - a) * ((1.0 - c) * r0[j] + c * r0[j + 1])
                + a * ((1.0 - c) * r1[j] + c * r1[j + 1]))

    def distances(self, points: Array) -> Array:
        """:meth:`distance` of each point (n, 2)."""
        return np.array([self.distance(float(x), float(y)) for x, y in np.atleast_2d(points)])


_FIELD: GeodesicField | None = None


def geodesic_field() -> GeodesicField:
    """The arena's geodesic distance field (built once per process; the arena and flag are fixed)."""
    global _FIELD
    if _FIELD is None:
        _FIELD = GeodesicField(ARENA, GEODESIC_CELL)
    return _FIELD


# --------------------------------------------------------------------------- action operators


class PolarOperator:
    """θ = (θ_r, θ_φ) → one straight move of Δr = r_max (θ_r + 1)/2 at heading φ = π θ_φ."""

    action_dim = 2
    name = "polar"

    def path(self, start: Array, action: Array) -> Array:
        """The commanded polyline (2 × 2) from ``start``."""
        dr = R_MAX * 0.5 * (action[0] + 1.0)
        phi = math.pi * action[1]
        return np.array([start, start + dr * np.array([math.cos(phi), math.sin(phi)])])

    @staticmethod
    def _clock(angles: Array, step: float) -> Array:
        heading = (np.mod(angles + np.pi, 2 * np.pi) - np.pi) / np.pi
        return np.stack([np.full_like(angles, 2 * step - 1.0), heading], axis=1)

    def zero_move(self) -> Array:
        """The action that commands no motion (Δr = 0)."""
        return np.array([-1.0, 0.0])

    def discrete_actions(self) -> Array:
        """f_A⁺: the 12 clock directions at full step."""
        return self._clock(CLOCK_DIRECTIONS, 1.0)

    def structured_primitives(self) -> Array:
        """The 12 clock moves at full and at half step."""
        return np.concatenate([self._clock(CLOCK_DIRECTIONS, 1.0), self._clock(CLOCK_DIRECTIONS, 0.5)])

    def action_along(self, plan: Array) -> tuple[Array, Array, int]:
        """(action, commanded end point, plan vertices consumed) advancing along ``plan``
        (rows: current position, then the remaining waypoints)."""
        if len(plan) < 2:
            return np.array([-1.0, 0.0]), plan[0], 0
        delta = plan[1] - plan[0]
        dist = float(np.linalg.norm(delta))
        if dist <= R_MAX:
            dr, used = dist, 1
        else:
            dr, used = R_MAX, 0
        phi = math.atan2(delta[1], delta[0])
        action = np.array([2.0 * dr / R_MAX - 1.0, phi / math.pi])
        return np.clip(action, -1.0, 1.0), self.path(plan[0], action)[-1], used


class WaypointsOperator:
    """θ ∈ [−1, 1]^{2K} → K relative waypoints, offset k = (r_max/K)·(θ_kx, θ_ky), k = 1..K."""

    name = "waypoints"

    def __init__(self, k: int) -> None:
        if k not in WAYPOINT_COUNTS:
            raise ValueError(f"k={k} is not one of {WAYPOINT_COUNTS}")
        self.k = k
        self.action_dim = 2 * k
        self.step = R_MAX / k

    def path(self, start: Array, action: Array) -> Array:
        """The commanded polyline ((K + 1) × 2) from ``start``."""
        offsets = self.step * action.reshape(self.k, 2)
        return np.concatenate([start[None], start + np.cumsum(offsets, axis=0)])

    def zero_move(self) -> Array:
        """The action that commands no motion (K zero offsets)."""
        return np.zeros(self.action_dim)

    def _clock(self, step: float) -> Array:
        dirs = np.stack([np.cos(CLOCK_DIRECTIONS), np.sin(CLOCK_DIRECTIONS)], axis=1)
        return step * np.tile(dirs, (1, self.k))

    def discrete_actions(self) -> Array:
        """f_A⁺: the 12 clock directions, all K waypoints along the same heading (r_max in all)."""
        return self._clock(1.0)

    def structured_primitives(self) -> Array:
        """The 12 clock moves at full and at half step."""
        return np.concatenate([self._clock(1.0), self._clock(0.5)])

    def action_along(self, plan: Array) -> tuple[Array, Array, int]:
        """(action, commanded end point, plan vertices consumed) advancing along ``plan``:
        each offset as long as the box allows, never past the next plan vertex."""
        p = plan[0].copy()
        idx = 1
        offsets = np.zeros((self.k, 2))
        for i in range(self.k):
            if idx >= len(plan):
                break
            delta = plan[idx] - p
            dist = float(np.linalg.norm(delta))
            if dist < 1e-12:
                idx += 1
                continue
            u = delta / dist
            reach = self.step / max(abs(u[0]), abs(u[1]))
            if dist <= reach:
                offsets[i] = delta
                p = plan[idx].copy()
                idx += 1
            else:
                offsets[i] = reach * u
                p = p + offsets[i]
        action = np.clip(offsets.reshape(-1) / self.step, -1.0, 1.0)
        return action, p, idx - 1


Operator = PolarOperator | WaypointsOperator


def make_operator(operator: str, k: int | None = None) -> Operator:
    """The action operator ``"polar"`` or ``"waypoints"`` (with K = ``k``)."""
    if operator == "polar":
        if k not in (None, 1):
            raise ValueError(f"the polar operator takes no k (got k={k})")
        return PolarOperator()
    if operator == "waypoints":
        if k is None:
            raise ValueError(f"the waypoints operator needs k, one of {WAYPOINT_COUNTS}")
        return WaypointsOperator(k)
    raise ValueError(f"operator={operator!r} is not one of ('polar', 'waypoints')")
