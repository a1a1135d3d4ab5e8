"""Hybrid A* (Dolgov et al. 2008; Kurzer 2016, the paper's reference 13) on an occupancy grid.

Nodes hold a continuous (x, y) and a heading on a lattice of ``heading_bins`` directions anchored
at the start heading; the closed set is keyed by (x cell, y cell, heading bin). Successors are
six arcs (left, straight, right, forward and reverse) whose heading change is a whole number of
bins, so their samples and footprint disks are precomputed per bin once per search. The cost to
go is the larger of the obstacle-free Reeds-Shepp length (OMPL ``ReedsSheppStateSpace``, or
Dubins when reversing is not allowed) and an obstacle-aware 2-D Dijkstra distance from the goal
on a coarse grid of the cells the base could stand in. Every few expansions, when the 2-D
distance does not prove that obstacles are in the way, an analytic Reeds-Shepp shot to the goal
is tried; the first collision-free one ends the search.
"""

from __future__ import annotations

import heapq
import itertools
import math
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from base.errors import InputError, PlanningError
from base.geometry import Pose2D
from skills.curves import Curves
from skills.occupancy import OccupancyGrid

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class PlannedPath:
    """A planner's path: map-frame poses (N, 3), and per pose whether it is reached in reverse."""

    poses: FloatArray
    reverse: NDArray[np.bool_]
    length_m: float
    expansions: int
    elapsed_s: float
    planner: str = "hybrid_astar"

    @property
    def cusps(self) -> int:
        """Number of changes of driving direction."""
        return int(np.count_nonzero(self.reverse[1:] != self.reverse[:-1]))


@dataclass(frozen=True)
class _Primitives:
    """Per heading bin: end offsets, sample offsets and footprint disk offsets of each primitive."""

    end_dx: list[list[float]]  # [bin][prim]
    end_dy: list[list[float]]
    dbin: list[int]  # [prim] heading change in bins
    reverse: list[bool]  # [prim]
    cost: list[float]  # [prim] base cost (length, reverse penalty, steering)
    samples: FloatArray  # (bins, P, S, 3): x, y offsets and absolute heading
    disks: FloatArray  # (bins, P, S*K, 2)
    length_m: float


def hybrid_astar(
    start: Pose2D,
    goal: Pose2D,
    grid: OccupancyGrid,
    *,
    turning_radius_m: float,
    reverse_allowed: bool = True,
    heading_bins: int = 72,
    step_m: float | None = None,
    reverse_penalty: float = 1.3,
    switch_penalty_m: float = 3.0,
    steer_penalty: float = 1.05,
    xy_cell_m: float | None = None,
    heuristic_cell_m: float = 0.5,
    analytic_every: int = 8,
    max_expansions: int = 60_000,
    time_budget_s: float = 3.0,
) -> PlannedPath:
    """Plan a collision-free path for the grid's footprint from ``start`` to ``goal``.

    Raises ``PlanningError`` saying why when there is none: start or goal in collision or off the
    grid, no corridor wide enough (the 2-D search), search exhausted, expansion limit or time
    budget reached.
    """
    t0 = time.perf_counter()
    _check_arguments(grid, turning_radius_m, heading_bins)
    _check_endpoints(start, goal, grid)
    with Curves(turning_radius_m, reverse_allowed) as curves:
        search = _Search(
            start,
            goal,
            grid,
            curves,
            turning_radius_m=turning_radius_m,
            reverse_allowed=reverse_allowed,
            heading_bins=heading_bins,
            step_m=step_m,
            reverse_penalty=reverse_penalty,
            switch_penalty_m=switch_penalty_m,
            steer_penalty=steer_penalty,
            xy_cell_m=xy_cell_m,
            heuristic_cell_m=heuristic_cell_m,
            analytic_every=analytic_every,
        )
        poses, reverse, expansions = search.run(max_expansions, t0 + time_budget_s, time_budget_s)
    length = float(np.hypot(*np.diff(poses[:, :2], axis=0).T).sum()) if len(poses) > 1 else 0.0
    return PlannedPath(poses, reverse, length, expansions, time.perf_counter() - t0)


def _check_arguments(grid: OccupancyGrid, turning_radius_m: float, heading_bins: int) -> None:
    if grid.footprint is None:
        raise InputError(
            "the occupancy grid has no footprint: build it with footprint=",
            field="grid.footprint",
            valid="(length_m, width_m) of the tracks",
        )
    if not turning_radius_m > 0.0:
        raise InputError(
            f"turning radius {turning_radius_m} m", field="turning_radius_m", valid="> 0"
        )
    if heading_bins < 8:
        raise InputError(f"{heading_bins} heading bins", field="heading_bins", valid=">= 8")


def _fmt(p: Pose2D) -> str:
    return f"({p.x:.2f}, {p.y:.2f}, {math.degrees(p.heading_rad):.0f} deg)"


def _check_endpoints(start: Pose2D, goal: Pose2D, grid: OccupancyGrid) -> None:
    for name, p in (("start", start), ("goal", goal)):
        if not all(math.isfinite(v) for v in (p.x, p.y, p.heading_rad)):
            raise PlanningError(f"{name} pose {p} is not finite")
        if not grid.pose_free(p.x, p.y, p.heading_rad):
            fp = grid.footprint
            assert fp is not None
            x0, y0, x1, y1 = grid.bounds
            where = (
                "outside the grid"
                if not (x0 <= p.x < x1 and y0 <= p.y < y1)
                else "too close to the grid border or to an obstacle"
            )
            raise PlanningError(
                f"{name} pose {_fmt(p)} is occupied: the {fp.length_m:g} x {fp.width_m:g} m "
                f"footprint is {where} (grid x {x0:g}..{x1:g}, y {y0:g}..{y1:g} m)"
            )


class _Search:
    """One Hybrid A* search; ``run`` returns (poses, reverse flags, expansions)."""

    def __init__(
        self,
        start: Pose2D,
        goal: Pose2D,
        grid: OccupancyGrid,
        curves: Curves,
        *,
        turning_radius_m: float,
        reverse_allowed: bool,
        heading_bins: int,
        step_m: float | None,
        reverse_penalty: float,
        switch_penalty_m: float,
        steer_penalty: float,
        xy_cell_m: float | None,
        heuristic_cell_m: float,
        analytic_every: int,
    ) -> None:
        self.start, self.goal, self.grid, self.curves = start, goal, grid, curves
        self.bins = heading_bins
        self.dtheta = 2.0 * math.pi / heading_bins
        self.switch_penalty_m = switch_penalty_m
        self.analytic_every = max(1, analytic_every)
        self.near_m = 3.0 * turning_radius_m  # close to the goal, shoot at every expansion
        self.check_step_m = grid.resolution_m / 2.0
        self.prims = _primitives(
            turning_radius_m,
            heading_bins,
            start.heading_rad,
            step_m,
            reverse_allowed,
            reverse_penalty,
            steer_penalty,
            grid,
        )
        self.xy_cell_m = xy_cell_m or max(grid.resolution_m, self.prims.length_m / 2.0)
        self.h2d = _Heuristic2D(grid, goal, heuristic_cell_m)
        self.lookup = _PaddedLookup(grid, self.prims)
        self.headings = [start.heading_rad + k * self.dtheta for k in range(heading_bins)]
        curves.set_goal(goal.x, goal.y, goal.heading_rad)

    # -- node bookkeeping ------------------------------------------------------------------

    def _key(self, x: float, y: float, k: int) -> int:
        ix = int((x - self.grid.origin_xy[0]) / self.xy_cell_m)
        iy = int((y - self.grid.origin_xy[1]) / self.xy_cell_m)
        return (ix * 100_003 + iy) * self.bins + k

    def _h(self, x: float, y: float, k: int) -> tuple[float, float, float]:
        rs = self.curves.distance_to_goal(x, y, self.headings[k])
        flat = self.h2d.at(x, y)
        return max(rs, flat), rs, flat

    def run(
        self, max_expansions: int, deadline: float, budget_s: float
    ) -> tuple[FloatArray, NDArray[np.bool_], int]:
        s = self.start
        if self.h2d.at(s.x, s.y) == math.inf:
            raise PlanningError(
                f"no path: no corridor wide enough for the footprint joins start {_fmt(s)} to "
                f"goal {_fmt(self.goal)} (the 2-D obstacle search reaches no free cell between "
                "them)"
            )
        shot = self._analytic(s.x, s.y, s.heading_rad)
        if shot is not None:
            return self._finish([], shot, 0)
        xs, ys, ks, gs = [s.x], [s.y], [0], [0.0]
        parents, prims_used, revs = [-1], [-1], [False]
        h0, rs0, _ = self._h(s.x, s.y, 0)
        rs_list = [rs0]
        heap: list[tuple[float, int]] = [(h0, 0)]
        closed: set[int] = set()
        best_g: dict[int, float] = {self._key(s.x, s.y, 0): 0.0}
        P = self.prims
        expansions = 0
        while heap:
            _, nid = heapq.heappop(heap)
            x, y, k, g = xs[nid], ys[nid], ks[nid], gs[nid]
            key = self._key(x, y, k)
            if key in closed:
                continue
            closed.add(key)
            expansions += 1
            if expansions % self.analytic_every == 0 or rs_list[nid] < self.near_m:
                shot = self._try_analytic(x, y, k)
                if shot is not None:
                    chain = _chain(nid, parents)
                    return self._finish(
                        [(xs[i], ys[i], ks[i], prims_used[i]) for i in chain], shot, expansions
                    )
            if expansions >= max_expansions:
                raise PlanningError(
                    f"no path found within the expansion limit ({max_expansions} expansions, "
                    f"{len(closed)} poses closed); raise max_expansions or check the target"
                )
            if expansions % 256 == 0 and time.perf_counter() > deadline:
                raise PlanningError(
                    f"no path found within the time budget of {budget_s:g} s "
                    f"({expansions} expansions); raise time_budget_s or check the target"
                )
            free = self.lookup.free(x, y, k)
            dx, dy = P.end_dx[k], P.end_dy[k]
            rev_here = revs[nid]
            for p in range(len(P.dbin)):
                if not free[p]:
                    continue
                nx, ny = x + dx[p], y + dy[p]
                nk = (k + P.dbin[p]) % self.bins
                key2 = self._key(nx, ny, nk)
                if key2 in closed:
                    continue
                g2 = g + P.cost[p]
                if P.reverse[p] != rev_here and nid != 0:
                    g2 += self.switch_penalty_m
                if g2 >= best_g.get(key2, math.inf):
                    continue
                h, rs, _ = self._h(nx, ny, nk)
                if h == math.inf:
                    continue
                best_g[key2] = g2
                xs.append(nx)
                ys.append(ny)
                ks.append(nk)
                gs.append(g2)
                parents.append(nid)
                prims_used.append(p)
                revs.append(P.reverse[p])
                rs_list.append(rs)
                heapq.heappush(heap, (g2 + h, len(xs) - 1))
        raise PlanningError(
            f"no path: search exhausted after {expansions} expansions (every pose reachable "
            f"from start {_fmt(s)} with turning radius {self.curves.turning_radius_m:g} m was "
            f"tried; goal {_fmt(self.goal)} cannot be reached)"
        )

    # -- analytic expansion ----------------------------------------------------------------

    def _try_analytic(self, x: float, y: float, k: int) -> FloatArray | None:
        _, rs, flat = self._h(x, y, k)
        # a shot of length rs cannot be free when the obstacle-aware distance already exceeds
        # it (octile distances overestimate by up to 8 %, the coarse cells by one diagonal)
        if flat > 1.09 * rs + 2.0 * self.h2d.cell_m:
            return None
        return self._analytic(x, y, self.headings[k])

    def _analytic(self, x: float, y: float, h: float) -> FloatArray | None:
        a = (x, y, h)
        b = (self.goal.x, self.goal.y, self.goal.heading_rad)
        coarse = self.curves.sample(a, b, 1.0)
        if not self.grid.footprint_free(coarse).all():
            return None
        fine = self.curves.sample(a, b, self.check_step_m)
        if not self.grid.footprint_free(fine).all():
            return None
        return fine

    # -- result ----------------------------------------------------------------------------

    def _finish(
        self, chain: list[tuple[float, float, int, int]], shot: FloatArray, expansions: int
    ) -> tuple[FloatArray, NDArray[np.bool_], int]:
        parts: list[FloatArray] = [np.array([[self.start.x, self.start.y, self.start.heading_rad]])]
        flags: list[NDArray[np.bool_]] = [np.zeros(1, dtype=bool)]
        for (px, py, pk, _), (_, _, _, prim) in itertools.pairwise(chain):
            smp = self.prims.samples[pk, prim].copy()
            smp[:, 0] += px
            smp[:, 1] += py
            parts.append(smp)
            flags.append(np.full(len(smp), self.prims.reverse[prim]))
        tail_start = parts[-1][-1]
        poses, rev = self.curves.sample_with_cusps(
            tuple(tail_start), tuple(shot[-1]), self.check_step_m
        )
        parts.append(poses[1:])
        flags.append(rev[1:])
        out = np.concatenate(parts)
        out[:, 2] = np.angle(np.exp(1j * out[:, 2]))
        reverse = np.concatenate(flags)
        if len(out) > 1:
            reverse[0] = reverse[1]
        return out, reverse, expansions


def _chain(nid: int, parents: list[int]) -> list[int]:
    out = []
    while nid >= 0:
        out.append(nid)
        nid = parents[nid]
    return out[::-1]


# -- primitives -----------------------------------------------------------------------------


def _primitives(
    radius_m: float,
    bins: int,
    heading0: float,
    step_m: float | None,
    reverse_allowed: bool,
    reverse_penalty: float,
    steer_penalty: float,
    grid: OccupancyGrid,
) -> _Primitives:
    dtheta = 2.0 * math.pi / bins
    step = step_m if step_m is not None else max(1.0, 4.0 * grid.resolution_m)
    m = max(1, round(step / (radius_m * dtheta)))
    length = m * radius_m * dtheta
    n_samples = max(2, math.ceil(length / (grid.resolution_m / 2.0)))
    directions = (1.0, -1.0) if reverse_allowed else (1.0,)
    specs = [(d, turn) for d in directions for turn in (1, 0, -1)]
    fracs = np.arange(1, n_samples + 1) / n_samples
    headings = heading0 + dtheta * np.arange(bins)
    samples = np.empty((bins, len(specs), n_samples, 3))
    for p, (d, turn) in enumerate(specs):
        s = d * length * fracs
        if turn == 0:
            lx, ly, lh = s, np.zeros_like(s), np.zeros_like(s)
        else:
            lh = turn * s / radius_m
            lx, ly = radius_m * np.sin(lh) * turn, radius_m * (1.0 - np.cos(lh)) * turn
        c, sn = np.cos(headings)[:, None], np.sin(headings)[:, None]
        samples[:, p, :, 0] = c * lx - sn * ly
        samples[:, p, :, 1] = sn * lx + c * ly
        samples[:, p, :, 2] = headings[:, None] + lh
    fp = grid.footprint
    assert fp is not None
    off = fp.disk_offsets_m
    ch, sh = np.cos(samples[..., 2:3]), np.sin(samples[..., 2:3])
    disks = np.stack([samples[..., 0:1] + ch * off, samples[..., 1:2] + sh * off], axis=-1)
    disks = disks.reshape(bins, len(specs), n_samples * len(off), 2)
    end = samples[:, :, -1, :2]
    return _Primitives(
        end_dx=end[..., 0].tolist(),
        end_dy=end[..., 1].tolist(),
        dbin=[(turn * m * int(d)) % bins for d, turn in specs],
        reverse=[d < 0 for d, _ in specs],
        cost=[
            length * (reverse_penalty if d < 0 else 1.0) * (steer_penalty if turn else 1.0)
            for d, turn in specs
        ],
        samples=samples,
        disks=disks,
        length_m=length,
    )


class _PaddedLookup:
    """Footprint checks of all primitives from a node: one fancy-index into a padded grid."""

    def __init__(self, grid: OccupancyGrid, prims: _Primitives) -> None:
        reach = float(np.abs(prims.disks).max()) + grid.resolution_m
        self.pad = math.ceil(reach / grid.resolution_m) + 1
        self.flat = np.pad(grid.inflated, self.pad, constant_values=True).ravel()
        self.width = grid.shape[1] + 2 * self.pad
        self.inv = 1.0 / grid.resolution_m
        self.ox = grid.origin_xy[0] - self.pad * grid.resolution_m
        self.oy = grid.origin_xy[1] - self.pad * grid.resolution_m
        self.disks = prims.disks

    def free(self, x: float, y: float, k: int) -> list[bool]:
        d = self.disks[k]
        ix = ((d[..., 0] + (x - self.ox)) * self.inv).astype(np.intp)
        iy = ((d[..., 1] + (y - self.oy)) * self.inv).astype(np.intp)
        hit = self.flat[iy * self.width + ix]
        return (~hit.any(axis=1)).tolist()


# -- the obstacle-aware 2-D heuristic -----------------------------------------------------------


class _Heuristic2D:
    """Dijkstra distances from the goal over coarse cells where the base could stand.

    A coarse cell is passable when any of its fine cells might hold a free base pose, and the
    looked-up distance is reduced by a cell diagonal, so the estimate stays optimistic.
    """

    def __init__(self, grid: OccupancyGrid, goal: Pose2D, cell_m: float) -> None:
        f = max(1, round(cell_m / grid.resolution_m))
        self.cell_m = f * grid.resolution_m
        clear = grid.centre_clear()
        ny, nx = clear.shape
        cy, cx = math.ceil(ny / f), math.ceil(nx / f)
        padded = np.zeros((cy * f, cx * f), dtype=bool)
        padded[:ny, :nx] = clear
        free = np.asarray(padded.reshape(cy, f, cx, f).any(axis=(1, 3)), dtype=bool)
        self.origin = grid.origin_xy
        self.shape = (cy, cx)
        dist = _grid_dijkstra(free, self._cell(goal.x, goal.y), self.cell_m)
        slack = self.cell_m * math.sqrt(2.0)
        self.table = np.maximum(dist - slack, 0.0).tolist()

    def _cell(self, x: float, y: float) -> tuple[int, int]:
        return (int((y - self.origin[1]) // self.cell_m), int((x - self.origin[0]) // self.cell_m))

    def at(self, x: float, y: float) -> float:
        iy = int((y - self.origin[1]) // self.cell_m)
        ix = int((x - self.origin[0]) // self.cell_m)
        if 0 <= iy < self.shape[0] and 0 <= ix < self.shape[1]:
            return self.table[iy][ix]
        return math.inf


def _grid_dijkstra(free: NDArray[np.bool_], source: tuple[int, int], cell_m: float) -> FloatArray:
    """8-connected shortest distances (m) from ``source`` (row, col) over ``free`` cells."""
    ny, nx = free.shape
    ids = np.full(free.shape, -1, dtype=np.intp)
    ids[free] = np.arange(int(free.sum()))
    out = np.full(free.shape, np.inf)
    r, c = source
    if not (0 <= r < ny and 0 <= c < nx) or not free[r, c]:
        return out
    rows, cols, weights = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        c_lo, c_hi = max(0, -dc), nx - max(0, dc)
        a = ids[0 : ny - dr, c_lo:c_hi]
        b = ids[dr:ny, c_lo + dc : c_hi + dc]
        both = (a >= 0) & (b >= 0)
        rows.append(a[both])
        cols.append(b[both])
        weights.append(np.full(int(both.sum()), cell_m * math.hypot(dr, dc)))
    n = int(free.sum())
    graph = csr_matrix(
        (np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
    )
    dist = dijkstra(graph, directed=False, indices=int(ids[r, c]))
    out[free] = dist
    return out
