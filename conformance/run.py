"""``make conformance``: the real BehaviorTree.CPP loads and ticks every tree file digsite writes.

The files: every bundled library tree (``trees/library/*.xml``), the tree ``digsite plan
--tree-xml`` exports for every example task (``examples/*.yaml`` with a top-level ``kind``), and
the palette ``digsite trees nodes-model`` writes, which the harness registers its stand-ins
from. Each is run through ``conformance/harness.cpp`` (built by ``make conformance``), which
prints one JSON object per file: ``file``, ``loaded``, ``ticked``, ``error`` (and ``runs``,
``violations``). Only the digsite CLI is used, as a tree author would use it.

The runs script digsite's leaves the way a plan drives them: the route-point and sub-task
iterators succeed twice / once and then fail (two route points of one sub-task each), so every
loop ends. ``succeed``: every other leaf succeeds. ``dig-cycle``: the end condition
(``SubtaskDone``) fails twice before it holds, so two dig-dump cycles run per sub-task.
``recover``: the end condition fails once, and the first dig and the first base move of each
instance fail, so the recoveries (``ReduceDepth``, ``Replan``) run. Every run must end in
SUCCESS within the tick bound.

Usage: ``python conformance/run.py --harness PATH [--digsite PATH] [--out DIR]``; exit 0 when
every file loaded and ticked.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[1]
ITERATORS = "NextRoutePoint=SSF,NextSubtask=SF"
RUNS = (
    f"succeed:{ITERATORS}",
    f"dig-cycle:{ITERATORS},SubtaskDone=FFS",
    f"recover:{ITERATORS},SubtaskDone=FS,Dig=FS,BaseMove=FS",
)
MAX_TICKS = 100_000


def library_trees(repo: Path = REPO) -> list[Path]:
    return sorted((repo / "trees" / "library").glob("*.xml"))


def example_tasks(repo: Path = REPO) -> list[Path]:
    """Task files among the examples (site files have no top-level ``kind``)."""
    tasks = []
    for path in sorted((repo / "examples").glob("*.yaml")):
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
        if isinstance(data, dict) and "kind" in data:
            tasks.append(path)
    return tasks


def failure(file: Path, error: str) -> dict[str, object]:
    return {"file": str(file), "loaded": False, "ticked": False, "error": error}


def export_trees(
    digsite: str, tasks: list[Path], out_dir: Path
) -> tuple[list[Path], list[dict[str, object]]]:
    """``digsite plan TASK --tree-xml OUT`` for every task: the exports, and failed tasks."""
    out_dir.mkdir(parents=True, exist_ok=True)
    exports, failed = [], []
    for task in tasks:
        out = out_dir / f"{task.stem}.xml"
        out.unlink(missing_ok=True)
        cmd = [digsite, "plan", str(task), "--tree-xml", str(out)]
        done = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if done.returncode != 0 or not out.exists():
            failed.append(failure(out, f"{' '.join(cmd)}: exit {done.returncode}: {done.stderr}"))
        else:
            exports.append(out)
    return exports, failed


def nodes_model(digsite: str, out_dir: Path) -> Path:
    out = out_dir / "nodes-model.xml"
    subprocess.run([digsite, "trees", "nodes-model", "-o", str(out)], check=True)
    return out


def run_harness(harness: Path, model: Path, files: list[Path]) -> list[dict[str, object]]:
    """The harness's JSON objects: the nodes-model file first, then ``files`` in order."""
    cmd = [str(harness), "--nodes-model", str(model), "--max-ticks", str(MAX_TICKS)]
    for run in RUNS:
        cmd += ["--run", run]
    done = subprocess.run(
        [*cmd, *map(str, files)], capture_output=True, text=True, check=False, cwd=REPO
    )
    if done.returncode not in (0, 1):
        raise RuntimeError(f"{harness} exited {done.returncode}: {done.stderr.strip()}")
    return [json.loads(line) for line in done.stdout.splitlines() if line.startswith("{")]


def conformance(harness: Path, digsite: str, out_dir: Path) -> list[dict[str, object]]:
    """One result per file: the nodes-model file, the library trees, then the exports."""
    exports, failed = export_trees(digsite, example_tasks(), out_dir)
    model = nodes_model(digsite, out_dir)
    return run_harness(harness, model, [*library_trees(), *exports]) + failed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--harness", type=Path, required=True, help="btcpp-conformance binary")
    parser.add_argument("--digsite", default="digsite", help="the digsite CLI to export with")
    parser.add_argument("--out", type=Path, default=REPO / "build" / "btcpp" / "exports")
    args = parser.parse_args(argv)
    if not args.harness.exists():
        print(f"error: no harness at {args.harness}: run `make conformance`", file=sys.stderr)
        return 2
    results = conformance(args.harness, args.digsite, args.out)
    for result in results:
        print(json.dumps(result))
    good = sum(bool(r["loaded"] and r["ticked"]) for r in results)
    version = next((r.get("btcpp") for r in results if r.get("btcpp")), "?")
    print(
        f"{good} of {len(results)} files loaded and ticked by BehaviorTree.CPP {version}",
        file=sys.stderr,
    )
    return 0 if good == len(results) else 1


if __name__ == "__main__":
    sys.exit(main())
