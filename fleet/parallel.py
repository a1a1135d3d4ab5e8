"""Many independent runs at once: in this process, on a local Dask cluster, or on a scheduler.

``run_tasks(fn, args)`` calls ``fn(*a)`` for every ``a`` and returns the results in the order
of ``args``. ``dask.distributed`` (the ``dask`` extra) is imported only when a cluster is asked
for: a ``LocalCluster`` of single-threaded worker processes (the simulations are pure Python,
so threads would share one core), or the scheduler at an address a user already runs.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from base.errors import InputError


def run_tasks(
    fn: Callable[..., Any],
    args: Sequence[tuple[Any, ...]],
    *,
    workers: int = 2,
    scheduler: str | None = None,
    on_row: Callable[[Any], None] | None = None,
) -> list[Any]:
    """``fn(*a)`` for every ``a``: in this process (``workers`` 0, no scheduler), on a
    ``LocalCluster`` of ``workers`` single-threaded processes, or on the Dask scheduler at
    ``scheduler``. Rows come back in the order of ``args``."""
    if not args:
        return []
    rows: list[Any] = []
    if scheduler is None and workers <= 0:
        for a in args:
            rows.append(fn(*a))
            if on_row is not None:
                on_row(rows[-1])
        return rows
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise InputError(
            "studies on Dask need the dask extra: pip install 'digsite[dask]'",
            field="--workers",
            valid="--workers 0 to run serially",
        ) from None
    cluster = None
    if scheduler is None:
        cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=40,
        )
    client = Client(cluster if cluster is not None else scheduler)
    try:
        futures = [client.submit(fn, *a, pure=False) for a in args]
        index = {f.key: i for i, f in enumerate(futures)}
        rows = [None] * len(args)
        for fut in as_completed(futures):
            row = fut.result()
            rows[index[fut.key]] = row
            if on_row is not None:
                on_row(row)
        return [r for r in rows if r is not None]
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
