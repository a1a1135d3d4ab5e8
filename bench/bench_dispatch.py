"""Dispatch policies compared: every registered policy x 20 seeds on a site, paired by seed.

``dispatch_mixed`` runs ``examples/site_mixed_fleet.yaml`` (two loader sizes, two truck types,
two dumps, a road barred to one type) and ``dispatch_four_loaders`` runs
``examples/site_four_loaders.yaml`` (8 h each, schedule fidelity). The seed changes every random
stream, and each policy sees the same seeds (common random numbers), so a policy's difference
to another is taken seed by seed: mean and 95 % interval (Student t) of the paired production
differences, in t/h and in per cent of the reference's mean. The reference is the best
*baseline*: the policies digsite had before (fixed, shortest_queue, least_truck_wait,
least_hang, lp_guided) and openmines' rules (random, nearest, shortest_trip, sptf).
``policy_table`` writes the Markdown table docs/fleet.md quotes (``digsite bench
dispatch_mixed --json`` prints the figures). The runs go to a local Dask cluster of 2 workers.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

from bench import Ctx, benchmark
from fleet.dispatch import policy_names
from fleet.parallel import run_tasks
from fleet.simulate import simulate
from fleet.study import mean_ci, site_from_file

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
NEW = ("lp_queue", "lookahead")


def _prod(site_file: str, policy: str, seed: int, hours: float) -> float:
    site = site_from_file(site_file).with_changes(policy=policy, seed=seed, shift_s=hours * 3600.0)
    return float(simulate(site).kpis["production_t_per_h"])


def compare(site_file: Path, seeds: int, hours: float, workers: int = 2) -> dict[str, Any]:
    """Production of every policy on every seed, and the paired differences to the best
    baseline."""
    names = policy_names()
    args = [(str(site_file), p, s, hours) for p in names for s in range(seeds)]
    values = run_tasks(_prod, args, workers=workers)
    prod = {p: values[i * seeds : (i + 1) * seeds] for i, p in enumerate(names)}
    means = {p: sum(v) / len(v) for p, v in prod.items()}
    base = max((p for p in names if p not in NEW), key=lambda p: means[p])
    rows = []
    for p in sorted(names, key=lambda p: -means[p]):
        m, h, _ = mean_ci(prod[p])
        d, dh, _ = mean_ci([a - b for a, b in zip(prod[p], prod[base], strict=True)])
        rows.append(
            {
                "policy": p,
                "new": p in NEW,
                "production_t_per_h": m,
                "ci95": h,
                "diff_t_per_h": d,
                "diff_ci95": dh,
                "diff_pct": 100.0 * d / means[base],
                "diff_pct_ci95": 100.0 * dh / means[base] if not math.isnan(dh) else math.nan,
            }
        )
    return {
        "site": site_file.name,
        "seeds": seeds,
        "hours": hours,
        "best_baseline": base,
        "rows": rows,
    }


def policy_table(result: dict[str, Any]) -> str:
    lines = [
        f"{result['site']}, {result['hours']:g} h, {result['seeds']} seeds; differences paired "
        f"by seed against the best baseline, `{result['best_baseline']}`",
        "",
        "| policy | production [t/h] | difference [t/h] | difference [%] |",
        "| --- | --- | --- | --- |",
    ]
    for r in result["rows"]:
        name = f"**{r['policy']}**" if r["new"] else r["policy"]
        diff = (
            "reference"
            if r["policy"] == result["best_baseline"]
            else f"{r['diff_t_per_h']:+.1f} ± {r['diff_ci95']:.1f}"
        )
        pct = (
            "-"
            if r["policy"] == result["best_baseline"]
            else f"{r['diff_pct']:+.2f} ± {r['diff_pct_ci95']:.2f}"
        )
        lines.append(
            f"| {name} | {r['production_t_per_h']:.1f} ± {r['ci95']:.1f} | {diff} | {pct} |"
        )
    return "\n".join(lines) + "\n"


def _bench(ctx: Ctx, name: str) -> dict[str, Any]:
    t0 = time.perf_counter()
    seeds = 3 if ctx.quick else 20
    result = compare(EXAMPLES / name, seeds, 1.0 if ctx.quick else 8.0)
    wall = time.perf_counter() - t0
    out = Path("out/bench")
    out.mkdir(parents=True, exist_ok=True)
    (out / f"policies_{Path(name).stem}.md").write_text(policy_table(result), encoding="utf-8")
    return {"median_s": wall, "wall_s": wall, **result}


@benchmark("dispatch_mixed")
def dispatch_mixed(ctx: Ctx) -> dict[str, Any]:
    return _bench(ctx, "site_mixed_fleet.yaml")


@benchmark("dispatch_four_loaders")
def dispatch_four_loaders(ctx: Ctx) -> dict[str, Any]:
    return _bench(ctx, "site_four_loaders.yaml")
