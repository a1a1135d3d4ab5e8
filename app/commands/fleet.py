"""``digsite fleet simulate|sweep SITE.yaml`` and ``digsite fleet study STUDY.yaml``: truck
loading schedules for a site, and studies of many runs on Dask."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from app.commands.common import print_json
from app.observers.fleet import fleet_observers, simulate_observed
from app.observers.options import add_observer_options
from base.errors import InputError, SimulationError
from executive.outputs import check_output_dir
from fleet.dispatch import get_policy
from fleet.full import DEFAULT_RESOLUTION_M, FullOptions
from fleet.full_report import simulate_full
from fleet.simulate import simulate
from fleet.site_file import MAX_SHIFT_H, load_site
from fleet.site_model import HaulModel
from fleet.study import load_study, run_study
from fleet.study_report import write_study_report
from fleet.sweep import parse_range, sweep, write_sweep

if TYPE_CHECKING:
    from fleet.simulate import RunResult
    from fleet.site_model import Site

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
DEFAULT_SITE = EXAMPLES / "site_default.yaml"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "fleet",
        help="simulate a site's excavators and haul trucks",
        description="Fleet layer: dispatch, loading queues and SUMO haul roads.",
    )
    fsub = p.add_subparsers(dest="fleet_command", metavar="ACTION")
    fsub.required = True
    s = fsub.add_parser("simulate", help="simulate one shift; write schedule, KPIs and Gantt")
    _common(s)
    s.add_argument("--trucks", type=int, metavar="N", help="fleet size (overrides the file)")
    s.add_argument(
        "--resolution",
        type=float,
        default=None,
        metavar="M",
        help="terrain grid of the simulated site in --mode full [m] (default 0.1)",
    )

    add_observer_options(s, origin=False)  # --record, --mavlink (docs/recording.md, mavlink.md)
    s.add_argument(
        "--real-time-factor",
        type=float,
        metavar="X",
        help="pace the shift to X simulated seconds per wall second (a ground "
        "station watching it live); default as fast as it runs",
    )
    s.set_defaults(func=run_simulate)
    w = fsub.add_parser("sweep", help="production against fleet size, with the knee marked")
    _common(w)
    w.add_argument(
        "--trucks",
        required=True,
        metavar="LO..HI",
        help="fleet sizes: LO..HI, LO..HI..STEP or a comma list",
    )
    _dask(w)
    w.set_defaults(func=run_sweep)
    st = fsub.add_parser(
        "study",
        help="many runs over fleet size, policy, pass cycles, road speeds, faults and seeds "
        "on Dask; Parquet rows, means with 95 % intervals, production against fleet size",
    )
    st.add_argument("study", metavar="STUDY.yaml")
    st.add_argument("--out", metavar="DIR", help="report directory (default out/fleet-study)")
    st.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    _dask(st)
    st.set_defaults(func=run_study_command)


def _dask(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--workers",
        type=int,
        default=2,
        metavar="N",
        help="worker processes of the local Dask cluster (default 2; 0 runs in this process)",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on this Dask scheduler (e.g. tcp://10.0.0.5:8786) instead of a local cluster",
    )


def _workers(args: argparse.Namespace) -> int:
    if not 0 <= args.workers <= 256:
        raise InputError(
            f"--workers {args.workers} is not a worker count", field="--workers", valid="0 to 256"
        )
    return int(args.workers)


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("site", metavar="SITE.yaml")
    p.add_argument(
        "--mode",
        choices=("full", "schedule"),
        default="schedule",
        help="full: every excavator's tree on the simulator, trucks in SUMO at the 0.1 s "
        "tick; schedule: pass cycles from distributions (default)",
    )
    p.add_argument("--hours", type=float, metavar="H", help="shift length (overrides the file)")
    p.add_argument(
        "--policy",
        metavar="P",
        help="dispatch policy (overrides the file): fixed, shortest_queue, least_truck_wait, "
        "least_hang, lp_guided, random, nearest, shortest_trip, sptf, lp_queue, lookahead "
        "(docs/fleet.md), or one a plugin registers",
    )
    p.add_argument("--seed", type=int, metavar="N", help="random seed (overrides the file)")
    p.add_argument(
        "--travel",
        choices=("sumo", "distribution"),
        help="haul travel model (overrides the file's haul_travel.model)",
    )
    p.add_argument("--out", metavar="DIR", help="output directory (default out/fleet[-sweep])")
    p.add_argument("--json", action="store_true", help="print only the KPIs JSON on stdout")
    p.add_argument(
        "--machines",
        metavar="DIR",
        action="append",
        default=[],
        help="extra directory of machine model YAML files",
    )


def load(args: argparse.Namespace) -> Site:
    check_output_dir(args.out or "out/fleet", "--out")
    site = load_site(args.site, machine_dirs=tuple(args.machines))
    if args.hours is not None and not 0 < args.hours <= MAX_SHIFT_H:
        raise InputError(
            f"--hours {args.hours:g} is not a shift length",
            field="--hours",
            valid=f"0 < H <= {MAX_SHIFT_H:g}",
        )
    if args.seed is not None and not 0 <= args.seed < 2**32:
        raise InputError(
            f"--seed {args.seed} is out of range", field="--seed", valid="0 to 4294967295"
        )
    if args.policy is not None:
        get_policy(args.policy)
    return site.with_changes(
        shift_s=None if args.hours is None else args.hours * 3600.0,
        policy=args.policy,
        seed=args.seed,
        haul=HaulModel(args.travel) if args.travel else None,
    )


def run_simulate(args: argparse.Namespace) -> int:
    site = load(args)
    if args.trucks is not None:
        if not 1 <= args.trucks <= 500:
            raise InputError(
                f"--trucks {args.trucks} is not a fleet size", field="--trucks", valid="1 to 500"
            )
        site = site.with_fleet_size(args.trucks)
    out = Path(args.out or "out/fleet")

    observers = fleet_observers(args, site)
    if observers or args.real_time_factor is not None:  # schedule fidelity only, for now
        result = simulate_observed(
            site,
            observers,
            mode=args.mode,
            out_dir=out,
            tick_s=0.2 if args.mavlink else 1.0,
            real_time_factor=_positive(args.real_time_factor),
        )
    elif args.mode == "full":
        result = simulate_full_mode(site, out, resolution_m=args.resolution)
    else:
        result = simulate(site, mode=args.mode, out_dir=out)
    if args.json:
        print_json(result.kpis)
    else:
        _print_summary(result)
    if result.violations:
        raise SimulationError(
            "the schedule breaks its invariants (see run.json): " + "; ".join(result.violations[:3])
        )
    return 0


def simulate_full_mode(
    site: Site, out: Path, *, resolution_m: float | None = None, quiet: bool = False
) -> RunResult:
    """``--mode full``: the trees on the simulator, with a progress bar on a terminal."""

    res = DEFAULT_RESOLUTION_M if resolution_m is None else resolution_m
    if not 0.05 <= res <= 1.0:
        raise InputError(
            f"--resolution {res:g} is not a terrain grid", field="--resolution", valid="0.05 to 1 m"
        )
    bar = None if quiet or not sys.stderr.isatty() else _SimClock(site.shift_s)
    try:
        return simulate_full(
            site,
            out_dir=out,
            options=FullOptions(resolution_m=res),
            on_tick=bar.update if bar else None,
        )
    finally:
        if bar is not None:
            bar.close()


class _SimClock:
    """A rich progress bar over simulated time (updated every simulated 10 s)."""

    def __init__(self, total_s: float) -> None:
        self.progress = Progress(
            TextColumn("full fidelity"),
            BarColumn(),
            TextColumn("{task.completed:.0f} / {task.total:.0f} s simulated"),
            TimeElapsedColumn(),
            transient=True,
        )
        self.task = self.progress.add_task("shift", total=total_s)
        self.progress.start()

    def update(self, t_s: float) -> None:
        if round(t_s * 10) % 100 == 0:
            self.progress.update(self.task, completed=t_s)

    def close(self) -> None:
        self.progress.stop()


def _positive(x: float | None) -> float | None:
    if x is not None and not (x > 0 and x < float("inf")):
        raise InputError(
            f"--real-time-factor {x:g} is not a pace",
            field="--real-time-factor",
            valid="a number > 0, e.g. 60 (a minute per second)",
        )
    return x


def run_sweep(args: argparse.Namespace) -> int:
    if args.mode == "full":
        raise InputError(
            "fleet sweep runs the schedule fidelity: --mode full simulates every excavator's "
            "tree (about a minute per site hour) and is for `digsite fleet simulate`",
            field="--mode",
            valid="schedule",
        )
    site = load(args)
    sizes = parse_range(args.trucks)
    result = sweep(site, sizes, mode=args.mode, workers=_workers(args), scheduler=args.scheduler)
    files = write_sweep(result, site, Path(args.out or "out/fleet-sweep"))
    if args.json:
        print_json(result.to_json())
        return 0

    table = Table(title=f"{site.name}: fleet sweep ({site.dispatch.policy})")
    for col in (
        "trucks",
        "t/h",
        "bank m3/h",
        "t/h per truck",
        "match factor",
        "queue [s]",
        "hang [s]",
        "material out",
    ):
        table.add_column(col, justify="right")
    for p in result.points:
        mark = " *" if p.trucks == result.knee_trucks else ""
        table.add_row(
            f"{p.trucks}{mark}",
            f"{p.production_t_per_h:.0f}",
            f"{p.production_m3_per_h:.0f}",
            f"{p.per_truck_t_per_h:.1f}",
            _f(p.match_factor),
            _f(p.truck_queue_s_mean),
            f"{p.excavator_hang_s:.0f}",
            "-" if p.material_out_s is None else f"{p.material_out_s / 60.0:.0f} min",
        )
    console = Console()
    console.print(table)
    note = result.material_note()
    if note:
        console.print(f"[bold yellow]{note}[/bold yellow]")
    console.print(f"knee (Kneedle): {result.knee_trucks} trucks; wrote {files['plot']}")
    return 0


def run_study_command(args: argparse.Namespace) -> int:
    study = load_study(args.study)
    result = run_study(study, workers=_workers(args), scheduler=args.scheduler)
    files, summary = write_study_report(study, result, Path(args.out or "out/fleet-study"))
    if args.json:
        print_json(summary)
        return 0
    console = Console()
    console.print(
        f"[bold]{study.name}[/bold]: {result.ran} runs now, {result.skipped} already in "
        f"{study.out}; {result.wall_s:.1f} s wall"
    )
    console.print(files["md"].read_text(encoding="utf-8"))
    for name, path in files.items():
        console.print(f"wrote {name}: {path}")
    return 0


def run_default_site(out: str | Path = "out/demo/fleet", *, quiet: bool = False) -> RunResult:
    """The bundled default site's hour with its report (what ``make demo`` shows of the
    fleet): two excavators, six trucks on SUMO roads."""

    result = simulate(load_site(DEFAULT_SITE), out_dir=Path(out))
    if not quiet:
        _print_summary(result)
    return result


def _f(v: float | None) -> str:
    return "-" if v is None else f"{v:.2f}"


def _print_summary(result: RunResult) -> None:
    k = result.kpis
    console = Console()
    console.print(
        f"[bold]{k['site']}[/bold]: {k['mode']} fidelity, policy {k['policy']}, "
        f"seed {k['seed']}, {k['shift_h']:g} h, {k['trucks']} trucks; "
        f"{result.wall_s:.2f} s wall ({result.rtf:.0f}x real time)"
    )
    table = Table(show_header=True)
    table.add_column("figure")
    table.add_column("value", justify="right")
    for key in (
        "production_t_per_h",
        "production_m3_per_h",
        "truck_cycles",
        "mean_passes",
        "truck_queue_s_mean",
        "truck_queue_s_p95",
        "match_factor",
        "invariants",
    ):
        v = k.get(key)
        table.add_row(key, f"{v:.2f}" if isinstance(v, float) else str(v))
    for exc, u in k["excavator_utilisation"].items():
        table.add_row(f"excavator_utilisation[{exc}]", f"{u:.3f}")
        table.add_row(f"excavator_hang_s[{exc}]", f"{k['excavator_hang_s'][exc]:.0f}")
    for exc, e in k.get("excavators", {}).items():  # the full fidelity's trees
        table.add_row(
            f"tree {exc}",
            f"{e['status']}, {e['coverage']:.1%} of {e['volume_target_m3']:.0f} m3, "
            f"{e['cycles']} cycles",
        )
    console.print(table)
    for exc, e in k.get("excavators", {}).items():
        if e["reason"]:
            console.print(f"  {exc} stopped at {e['finished_at_s']:.0f} s: {e['reason']}")
    for f in k["faults"]:
        console.print(f"  {f['t_s']:8.0f} s  {f['kind']:<20} {f['subject']} {f['detail']}")
    for name, path in result.files.items():
        console.print(f"wrote {name}: {path}")
    sys.stdout.flush()
