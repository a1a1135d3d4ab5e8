"""digsite's benchmark harness: ``digsite bench [NAME ...] [--json]``.

Each ``bench/bench_*.py`` module registers functions with ``@benchmark("name")``; a benchmark
returns a dict of figures with at least ``median_s``. Benchmarks time medians over repeats and
report ratios against baselines run in the same process, because these machines are shared and
noisy. Tests never assert on time; benchmarks do not assert at all.
"""

from __future__ import annotations

import importlib
import json
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from base.errors import InputError

Bench = Callable[["Ctx"], dict[str, Any]]
REGISTRY: dict[str, Bench] = {}


def benchmark(name: str) -> Callable[[Bench], Bench]:
    def deco(fn: Bench) -> Bench:
        REGISTRY[name] = fn
        return fn

    return deco


class Ctx:
    """What a benchmark gets: whether this is a quick smoke run, and a timing helper."""

    def __init__(self, quick: bool) -> None:
        self.quick = quick

    def repeats(self, full: int, quick: int = 3) -> int:
        return quick if self.quick else full

    @staticmethod
    def time(fn: Callable[[], Any], repeat: int, warmup: int = 1) -> dict[str, float]:
        """Median, p99 and min of ``repeat`` calls of ``fn`` after ``warmup`` calls."""
        for _ in range(warmup):
            fn()
        samples = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            fn()
            samples.append(time.perf_counter() - t0)
        samples.sort()
        p99 = samples[min(len(samples) - 1, round(0.99 * (len(samples) - 1)))]
        return {
            "median_s": statistics.median(samples),
            "p99_s": p99,
            "min_s": samples[0],
            "repeats": float(repeat),
        }


def machine_info() -> dict[str, Any]:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version()}


def discover() -> None:
    for path in sorted(Path(__file__).parent.glob("bench_*.py")):
        importlib.import_module(f"bench.{path.stem}")


def run_benchmarks(names: list[str], *, as_json: bool, list_only: bool, quick: bool) -> int:
    discover()
    if list_only:
        print("\n".join(sorted(REGISTRY)))
        return 0
    unknown = [n for n in names if n not in REGISTRY]
    if unknown:
        raise InputError(
            f"unknown benchmark '{unknown[0]}'", field="NAME", valid=", ".join(sorted(REGISTRY))
        )
    info = machine_info()
    ctx = Ctx(quick)
    for name in names or sorted(REGISTRY):
        result = {"name": name, **REGISTRY[name](ctx), "machine": info}
        if as_json:
            print(json.dumps(result), flush=True)
        else:
            figures = ", ".join(
                f"{k}={_fmt(v)}" for k, v in result.items() if k not in ("name", "machine")
            )
            print(f"{name}: {figures}", flush=True)
    if not as_json:
        print(
            f"machine: {info['cpu']}, {info['cores']} cores, Python {info['python']}",
            file=sys.stderr,
        )
    return 0


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)
