"""digsite's benchmark harness: ``digsite bench [NAME ...] [--json]``.

Each ``bench/bench_*.py`` module registers functions with ``@benchmark("name")``; a benchmark
returns a dict of figures with at least ``median_s``. Every result also carries ``reference_s``,
the median time of a fixed pure-Python and small-numpy workload measured in the same process
just before and after the benchmark, and each time and real-time factor normalised to it
(``*_norm``), so figures from two machines (or one machine under two loads) compare as ratios.
Benchmarks time medians over repeats and report ratios against baselines run in the same
process, because these machines are shared and noisy. Tests never assert on time; benchmarks
do not assert at all.
"""

from __future__ import annotations

import importlib
import json
import math
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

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


def _reference_work() -> float:
    """A fixed workload of the kinds digsite's hot paths mix: interpreted loops and dict/attr
    traffic (tree ticks, the coordinator) and small numpy operations (the simulator's step)."""
    acc = 0.0
    d: dict[int, float] = {}
    for i in range(20_000):
        d[i & 255] = d.get(i & 255, 0.0) + i * 0.5
        acc += math.sqrt(i + 1.0)
    a = np.arange(256.0)
    for _ in range(2_000):
        a = np.sin(a) * 0.5 + a[::-1] * 0.25
    return acc + float(a.sum()) + sum(d.values())


def reference_s(repeat: int = 7) -> float:
    """Median seconds of the reference workload, measured now in this process: dividing a time
    by it (``*_norm``) gives a figure that compares across machines and loads."""
    samples = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        _reference_work()
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples)


def normalised(result: dict[str, Any], ref_s: float) -> dict[str, float]:
    """``*_norm`` for every time (``_s``, ``_ms``, ``_us``: divided by the reference) and every
    real-time factor (``rtf``: multiplied by it), so both read as machine-independent ratios."""
    out = {}
    for key, value in result.items():
        if not isinstance(value, int | float) or isinstance(value, bool) or key == "repeats":
            continue
        if key.startswith("goal"):  # a target, not a measurement
            continue
        if key.endswith(("_s", "_ms", "_us")):
            scale = {"_s": 1.0, "_ms": 1e-3, "_us": 1e-6}[key[key.rindex("_") :]]
            out[f"{key}_norm"] = value * scale / ref_s
        elif "rtf" in key:
            out[f"{key}_norm"] = value * ref_s
    return out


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
        before = reference_s()
        figures = REGISTRY[name](ctx)
        ref = statistics.median([before, reference_s()])  # the load may change meanwhile
        result = {"name": name, **figures, "reference_s": ref, **normalised(figures, ref)}
        result["machine"] = info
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
