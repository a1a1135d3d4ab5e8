"""``groot``: round trip of the Groot2 publisher (request to reply over ZeroMQ on loopback) on
the compiled large-pile tree, a status request ('S') and a full-tree request ('T'), while the
tree ticks in the run's thread (dry-run leaves) and the observer takes its snapshots."""

from __future__ import annotations

import os
import statistics
import struct
import threading
import time
from pathlib import Path
from typing import Any

import py_trees

from app.commands.plan import make_plan
from app.observers.groot import GrootObserver, free_port_pair
from bench import Ctx, benchmark
from executive.compiler import compile_plan
from executive.runner import tick_root
from trees.clock import ManualClock
from trees.dry import DryWorld, dry_registry
from trees.monitor import MonitorTree

ROOT = Path(__file__).resolve().parents[1]


def _stats(samples: list[float]) -> dict[str, float]:
    samples = sorted(samples)
    return {
        "median_us": statistics.median(samples) * 1e6,
        "p99_us": samples[round(0.99 * (len(samples) - 1))] * 1e6,
    }


@benchmark("groot")
def groot(ctx: Ctx) -> dict[str, Any]:
    import zmq

    plan = make_plan(str(ROOT / "examples/paper_large_pile.yaml"), None, [])
    world = DryWorld(
        route_points={rp.index: [s.id for s in rp.subtasks] for rp in plan.route_points},
        cycles=10_000,  # keeps the tree running for the whole benchmark
    )
    root = compile_plan(plan, registry=dry_registry(world))
    clock = ManualClock()
    tree = py_trees.trees.BehaviourTree(root)
    tree.setup(clock=clock, context=None)
    port = free_port_pair()
    obs = GrootObserver(port, snapshot_s=0.0)
    obs.monitor = MonitorTree(root)
    obs.start()
    stop = threading.Event()

    def run_ticks() -> None:  # the run's thread: tick, then snapshot, as the session does
        while not stop.is_set():
            tick_root(tree)
            clock.advance(0.1)
            obs.snapshot()
            time.sleep(0.001)

    ticker = threading.Thread(target=run_ticks, daemon=True)
    ticker.start()
    zctx = zmq.Context()
    req = zctx.socket(zmq.REQ)
    req.setsockopt(zmq.LINGER, 0)
    req.setsockopt(zmq.RCVTIMEO, 2000)
    req.connect(f"tcp://127.0.0.1:{port}")
    out: dict[str, Any] = {"tree_nodes": len(obs.monitor.nodes)}
    try:
        for kind, n in (("S", ctx.repeats(2000, 100)), ("T", ctx.repeats(300, 20))):
            samples = []
            for i in range(n + 10):
                head = struct.pack("<BBI", 2, ord(kind), i)
                t0 = time.perf_counter()
                req.send(head)
                reply = req.recv_multipart()
                dt = time.perf_counter() - t0
                if reply[0][:6] != head:
                    raise RuntimeError(f"reply to {kind} does not echo the request header")
                if i >= 10:  # warm-up
                    samples.append(dt)
            out |= {f"{kind}_{k}": v for k, v in _stats(samples).items()}
            out[f"{kind}_bytes"] = len(reply[1])
            out[f"{kind}_requests"] = n
    finally:
        stop.set()
        ticker.join()
        req.close(linger=0)
        zctx.term()
        obs.close()
    out["median_s"] = out["S_median_us"] / 1e6
    out["cpus"] = os.cpu_count()
    return out
