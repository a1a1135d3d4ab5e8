"""Fleet-size sweeps: production and production per truck against the number of trucks.

Each fleet size is one schedule-fidelity run of the same site and seed (every truck and loader
has its own random stream, so sizes share their draws: common random numbers). The *knee* is
found with the Kneedle rule (Satopaa et al., 2011): normalise trucks and production to [0, 1]
over the sweep and take the size where normalised production minus normalised trucks is
largest, i.e. the point of a rising, flattening curve furthest above its chord. Past the knee a
truck adds little production (the loaders are the bottleneck).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from base.errors import InputError
from fleet.parallel import run_tasks
from fleet.simulate import simulate
from fleet.site_model import Site


@dataclass(frozen=True)
class SweepPoint:
    trucks: int
    production_t_per_h: float
    production_m3_per_h: float
    per_truck_t_per_h: float
    match_factor: float | None
    truck_queue_s_mean: float | None
    excavator_hang_s: float
    invariants: str
    material_out_s: float | None = None  # when the last loader's material ran out


def sweep_point(site: Site, n: int, mode: str) -> SweepPoint:
    """One fleet size of a sweep (a top-level function, so Dask workers can run it)."""
    r = simulate(site.with_fleet_size(n), mode=mode)
    k = r.kpis
    out = k["excavator_finished_at_s"]
    loaders = k["excavator_utilisation"]
    return SweepPoint(
        n,
        k["production_t_per_h"],
        k["production_m3_per_h"],
        k["production_t_per_h"] / n,
        k["match_factor"],
        k["truck_queue_s_mean"],
        sum(k["excavator_hang_s"].values()),
        k["invariants"],
        max(out.values()) if loaders and len(out) == len(loaders) else None,
    )


@dataclass(frozen=True)
class SweepResult:
    points: tuple[SweepPoint, ...]
    knee_trucks: int | None

    def to_json(self) -> dict[str, Any]:
        return {
            "knee_trucks": self.knee_trucks,
            "material_note": self.material_note(),
            "points": [p.__dict__ for p in self.points],
        }

    def material_note(self) -> str | None:
        """Says so when the material ran out: production there is the pile, not the fleet."""
        out = [p for p in self.points if p.material_out_s is not None]
        if not out:
            return None
        first = out[0]
        assert first.material_out_s is not None
        return (
            f"the material ran out within the shift from {first.trucks} trucks on "
            f"({len(out)} of {len(self.points)} sizes; at {first.material_out_s / 60.0:.0f} min "
            f"with {first.trucks}): production there is bounded by the material, "
            "not by the loaders or the fleet"
        )


def parse_range(text: str) -> list[int]:
    """``2..16`` (inclusive), ``2..16..2`` (with a step) or ``4,6,8``."""
    try:
        if ".." in text:
            parts = [int(p) for p in text.split("..")]
            if len(parts) not in (2, 3):
                raise ValueError
            lo, hi = parts[0], parts[1]
            step = parts[2] if len(parts) == 3 else 1
            sizes = list(range(lo, hi + 1, step))
        else:
            sizes = [int(p) for p in text.split(",")]
    except ValueError:
        raise InputError(
            f"cannot read the fleet sizes '{text}'",
            field="--trucks",
            valid="LO..HI, LO..HI..STEP or a comma list, e.g. 2..16",
        ) from None
    if not sizes or min(sizes) < 1 or max(sizes) > 500:
        raise InputError(f"fleet sizes '{text}' must be between 1 and 500", field="--trucks")
    return sorted(set(sizes))


def find_knee(x: Sequence[float], y: Sequence[float]) -> int | None:
    """Index of the Kneedle knee of a rising curve (``None`` with fewer than 3 points or a flat
    curve). The running maximum of ``y`` is used, so a noisy dip does not move the knee."""
    if len(x) < 3:
        return None
    xs = np.asarray(x, dtype=float)
    ys = np.maximum.accumulate(np.asarray(y, dtype=float))
    if ys[-1] - ys[0] <= 1e-12 or xs[-1] == xs[0]:
        return None
    xn = (xs - xs[0]) / (xs[-1] - xs[0])
    yn = (ys - ys[0]) / (ys[-1] - ys[0])
    diff = yn - xn
    k = int(np.argmax(diff))
    return k if diff[k] > 1e-9 else None


def sweep(
    site: Site,
    sizes: Sequence[int],
    *,
    mode: str = "schedule",
    workers: int = 0,
    scheduler: str | None = None,
) -> SweepResult:
    """One run per fleet size: in this process (``workers`` 0), on a local Dask cluster of
    ``workers`` processes or on the Dask ``scheduler``; the same points either way."""
    points: list[SweepPoint] = run_tasks(
        sweep_point, [(site, n, mode) for n in sizes], workers=workers, scheduler=scheduler
    )
    knee = find_knee([p.trucks for p in points], [p.production_t_per_h for p in points])
    return SweepResult(tuple(points), points[knee].trucks if knee is not None else None)


def write_sweep(result: SweepResult, site: Site, out: Path) -> dict[str, Path]:
    out.mkdir(parents=True, exist_ok=True)
    files = {"csv": out / "sweep.csv", "json": out / "sweep.json", "plot": out / "sweep.png"}
    cols = list(SweepPoint.__dataclass_fields__)
    lines = [",".join(cols)]
    for p in result.points:
        lines.append(
            ",".join(
                ""
                if getattr(p, c) is None
                else (
                    f"{getattr(p, c):.3f}"
                    if isinstance(getattr(p, c), float)
                    else str(getattr(p, c))
                )
                for c in cols
            )
        )
    files["csv"].write_text("\n".join(lines) + "\n", encoding="utf-8")
    files["json"].write_text(json.dumps(result.to_json(), indent=2) + "\n", encoding="utf-8")
    plot_sweep(
        result,
        files["plot"],
        title=f"{site.name}: fleet size sweep ({site.dispatch.policy}, seed {site.seed})",
    )
    return files


def plot_sweep(result: SweepResult, path: Path, *, title: str = "") -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = [p.trucks for p in result.points]
    prod = [p.production_t_per_h for p in result.points]
    per = [p.per_truck_t_per_h for p in result.points]
    fig, ax = plt.subplots(figsize=(9, 5))
    ax.plot(n, prod, "o-", color="#3182bd", label="production [t/h]")
    ax.set_xlabel("trucks")
    ax.set_ylabel("production [t/h]", color="#3182bd")
    ax2 = ax.twinx()
    ax2.plot(n, per, "s--", color="#e6550d", label="production per truck [t/h]")
    ax2.set_ylabel("production per truck [t/h]", color="#e6550d")
    if result.knee_trucks is not None:
        k = n.index(result.knee_trucks)
        ax.axvline(result.knee_trucks, color="#636363", linestyle=":")
        ax.plot(
            [n[k]],
            [prod[k]],
            "*",
            color="#de2d26",
            markersize=16,
            label=f"knee: {result.knee_trucks} trucks (Kneedle)",
        )
    lines = ax.get_legend_handles_labels()
    lines2 = ax2.get_legend_handles_labels()
    ran_out = [p for p in result.points if p.material_out_s is not None]
    if ran_out:
        ax.plot(
            [p.trucks for p in ran_out],
            [p.production_t_per_h for p in ran_out],
            "x",
            color="#de2d26",
            markersize=12,
            label="material ran out within the shift",
        )
        lines = ax.get_legend_handles_labels()
    ax.legend(lines[0] + lines2[0], lines[1] + lines2[1], loc="center right")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
