"""``digsite replay FILE.mcap [--report DIR]``: what a recording holds, and its report redrawn.

The report is drawn from the recording alone: terrain before and after (first and last
``/site/terrain`` snapshot, and their difference), the base trajectories of every excavator and
truck, each excavator's tree-status timeline, its bucket fill per cycle (the load as each dump
started, drawn like the run's ``fill.png``), and the last KPIs.
"""

from __future__ import annotations

import argparse
import json
import re
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from app.recording import RecordingSummary, read_messages, read_summary
from app.ros import conversions as cv
from executive.report import plot_fill
from skills.catalogue import get_machine
from trees.context import CycleRecord, RunRecords


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "replay",
        help="summarise an MCAP recording and redraw its report",
        description="Print the topics, message counts and duration of a recording "
        "made with --record, and optionally redraw its report.",
    )
    p.add_argument("recording", metavar="FILE.mcap")
    p.add_argument(
        "--report",
        metavar="DIR",
        help="write terrain, trajectory and tree-status PNGs and JSON here",
    )
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    summary = read_summary(args.recording)
    if args.json:
        print(json.dumps(summary_dict(summary), indent=2))
    else:
        print_summary(summary)
    if args.report:
        for path in draw_report(args.recording, args.report, summary):
            print(f"wrote {path}")
    return 0


def summary_dict(s: RecordingSummary) -> dict[str, Any]:
    return {
        "file": str(s.path),
        "profile": s.profile,
        "bytes": s.size_bytes,
        "start_s": s.start_s,
        "end_s": s.end_s,
        "duration_s": s.duration_s,
        "messages": s.messages,
        "metadata": s.metadata,
        "topics": [{"topic": t.topic, "type": t.type_name, "count": t.count} for t in s.topics],
    }


def print_summary(s: RecordingSummary) -> None:
    console = Console()
    console.print(
        f"[bold]{s.path}[/bold]: profile {s.profile or '-'}, "
        f"{s.size_bytes / 1e6:.2f} MB, {s.messages} messages over "
        f"{s.duration_s:.2f} s ({s.start_s:.2f} -> {s.end_s:.2f} s)"
    )
    table = Table()
    for col in ("topic", "type", "count", "rate [Hz]"):
        table.add_column(col, justify="right" if col in ("count", "rate [Hz]") else "left")
    for t in s.topics:
        rate = f"{t.count / s.duration_s:.2f}" if s.duration_s > 0 else "-"
        table.add_row(t.topic, t.type_name, str(t.count), rate)
    console.print(table)


# --- the report --------------------------------------------------------------------------------

_LOAD = re.compile(r"^/(?P<id>[^/]+)/bucket_load$")
_META = re.compile(r"^/(?P<id>[^/]+)/joint_trajectory/meta$")
_POSE = re.compile(r"^/(?P<id>[^/]+)/pose$")
_TRUCK = re.compile(r"^/site/trucks/(?P<id>[^/]+)/pose$")
_STATUS = re.compile(r"^/(?P<id>[^/]+)/tree/status$")


def draw_report(
    recording: str | Path, out_dir: str | Path, summary: RecordingSummary | None = None
) -> list[Path]:
    """Redraw a run's report from its recording; returns the files written."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary = summary or read_summary(recording)
    wanted = [
        t.topic
        for t in summary.topics
        if t.topic == "/site/terrain"
        or t.topic == "/site/kpis"
        or _POSE.match(t.topic)
        or _TRUCK.match(t.topic)
        or _STATUS.match(t.topic)
        or _LOAD.match(t.topic)
        or _META.match(t.topic)
    ]
    data = _collect(recording, wanted)
    written = [out / "summary.json"]
    (out / "summary.json").write_text(json.dumps(summary_dict(summary), indent=2) + "\n")
    if data["terrain"]:
        written.append(_plot_terrain(data["terrain"], out / "terrain.png"))
    if data["tracks"]:
        written.append(_plot_tracks(data["tracks"], out / "trajectories.png"))
    if data["status"]:
        written.append(_plot_status(data["status"], out / "tree_status.png"))
    machine = summary.metadata.get("digsite", {}).get("machine")
    for exc, loads in sorted(cycle_loads(data["loads"], data["dumps"]).items()):
        if loads and machine:
            written.append(_plot_fill(loads, machine, out / f"fill_{exc}.png"))
    if data["kpis"] is not None:
        (out / "kpis.json").write_text(json.dumps(data["kpis"], indent=2) + "\n")
        written.append(out / "kpis.json")
    return written


def recorded_cycles(recording: str | Path) -> dict[str, list[tuple[float, float]]]:
    """Per excavator, (time, bucket load m3) of every cycle in a recording (as each dump
    started)."""
    summary = read_summary(recording)
    topics = [t.topic for t in summary.topics if _LOAD.match(t.topic) or _META.match(t.topic)]
    data = _collect(recording, topics)
    return cycle_loads(data["loads"], data["dumps"])


def _collect(recording: str | Path, topics: list[str]) -> dict[str, Any]:
    terrain: list[tuple[float, Any]] = []
    tracks: dict[str, list[tuple[float, float]]] = defaultdict(list)
    status: dict[str, list[tuple[float, dict[str, Any]]]] = defaultdict(list)
    kpis = None
    loads: dict[str, list[tuple[float, float]]] = defaultdict(list)
    dumps: dict[str, list[float]] = defaultdict(list)
    for topic, t, msg in read_messages(recording, topics) if topics else ():
        if m := _LOAD.match(topic):
            loads[m.group("id")].append((t, float(msg.data)))
        elif m := _META.match(topic):
            if json.loads(msg.data).get("label") == "dump":
                dumps[m.group("id")].append(t)
        elif topic == "/site/terrain":
            # keep the first and the latest only: snapshots can be large
            terrain = [terrain[0], (t, msg)] if terrain else [(t, msg)]
        elif topic == "/site/kpis":
            kpis = cv.json_from_msg(msg)
        elif m := _POSE.match(topic) or _TRUCK.match(topic):
            pos = msg.pose.position
            key = m.group("id") if _POSE.match(topic) else f"truck {m.group('id')}"
            tracks[key].append((float(pos.x), float(pos.y)))
        elif m := _STATUS.match(topic):
            status[m.group("id")].append((t, cv.json_from_msg(msg)))
    grids = [(t, cv.grid_from_cloud(msg)) for t, msg in terrain]
    return {
        "terrain": grids,
        "tracks": dict(tracks),
        "status": dict(status),
        "kpis": kpis,
        "loads": dict(loads),
        "dumps": dict(dumps),
    }


def cycle_loads(
    loads: dict[str, list[tuple[float, float]]], dumps: dict[str, list[float]]
) -> dict[str, list[tuple[float, float]]]:
    """Per excavator, (time, bucket load m3) as each dump started: the cycle's dig result."""
    out: dict[str, list[tuple[float, float]]] = {}
    for exc, starts in dumps.items():
        series = loads.get(exc, [])
        times = np.array([t for t, _ in series])
        out[exc] = [
            (t, series[int(np.searchsorted(times, t, side="right")) - 1][1])
            for t in starts
            if len(times) and times[0] <= t
        ]
    return out


def _plot_fill(loads: list[tuple[float, float]], machine: str, path: Path) -> Path:
    """The run's fill plot (``executive.report.plot_fill``) from the recorded bucket loads."""

    heaped = get_machine(machine).bucket_heaped_m3
    records = RunRecords(
        cycles=[CycleRecord("", t, load_m3=v, fill_ratio=v / heaped) for t, v in loads]
    )
    return plot_fill(records, heaped, path)


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _plot_terrain(grids: list[tuple[float, Any]], path: Path) -> Path:
    plt = _pyplot()
    (t0, (h0, origin, res)), (t1, (h1, _, _)) = grids[0], grids[-1]
    extent = (origin[0], origin[0] + h0.shape[1] * res, origin[1], origin[1] + h0.shape[0] * res)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.8), dpi=100, constrained_layout=True)
    lo, hi = np.nanmin([np.nanmin(h0), np.nanmin(h1)]), np.nanmax([np.nanmax(h0), np.nanmax(h1)])
    for ax, h, title in (
        (axes[0], h0, f"before (t = {t0:.0f} s)"),
        (axes[1], h1, f"after (t = {t1:.0f} s)"),
    ):
        im = ax.imshow(h, origin="lower", extent=extent, cmap="terrain", vmin=lo, vmax=hi)
        ax.set_title(title)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
    fig.colorbar(im, ax=axes[:2], label="height [m]", shrink=0.8)
    diff = h1 - h0 if h1.shape == h0.shape else np.full_like(h0, np.nan)
    span = float(np.nanmax(np.abs(diff))) if np.isfinite(diff).any() else 1.0
    im = axes[2].imshow(diff, origin="lower", extent=extent, cmap="RdBu", vmin=-span, vmax=span)
    axes[2].set_title("after - before")
    axes[2].set_xlabel("x [m]")
    fig.colorbar(im, ax=axes[2], label="change [m]", shrink=0.8)
    fig.savefig(path)
    plt.close(fig)
    return path


def _plot_tracks(tracks: dict[str, list[tuple[float, float]]], path: Path) -> Path:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 7), dpi=100)
    for name, pts in sorted(tracks.items()):
        xy = np.asarray(pts)
        style = "--" if name.startswith("truck") else "-"
        (line,) = ax.plot(xy[:, 0], xy[:, 1], style, lw=1.5, label=name)
        ax.plot(*xy[0], "o", color=line.get_color())
        ax.plot(*xy[-1], "s", color=line.get_color())
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("base trajectories (o start, square end)")
    ax.legend(loc="best", fontsize=8)
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
    return path


_STATUS_COLOURS = {
    "RUNNING": "tab:blue",
    "SUCCESS": "tab:green",
    "FAILURE": "tab:red",
    "INVALID": "tab:gray",
}


def _plot_status(status: dict[str, list[tuple[float, dict[str, Any]]]], path: Path) -> Path:
    """One panel per excavator: which leaf was running (the tip) over time, coloured by the
    root's status."""
    plt = _pyplot()
    fig, axes = plt.subplots(
        len(status), 1, figsize=(11, 1.2 + 2.2 * len(status)), dpi=100, squeeze=False, sharex=True
    )
    for ax, (machine, rows) in zip(axes[:, 0], sorted(status.items()), strict=True):
        tips = [str(body.get("tip")) for _, body in rows]
        names = list(dict.fromkeys(tips))
        y = [names.index(tip) for tip in tips]
        t = [time for time, _ in rows]
        colours = [_STATUS_COLOURS.get(str(body.get("status")), "black") for _, body in rows]
        ax.step(t, y, where="post", color="0.7", lw=0.8)
        ax.scatter(t, y, c=colours, s=6)
        ax.set_yticks(range(len(names)), [n[:28] for n in names], fontsize=7)
        ax.set_title(f"{machine}: running leaf (colour = root status)", fontsize=9)
    axes[-1, 0].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
