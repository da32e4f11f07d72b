"""Many transformations: a manifest of clips x conditions, on this machine, on Ray or on Dask.

Every engine runs the same per-item function, ``sinew._native.run_item`` (the Rust function
behind ``sinew batch``): each item writes ``ID.mot`` and ``ID.report.json`` into the output
folder (atomically; an item already finished with the same job is skipped unless ``force``), a
failed item writes ``ID.error.txt`` and the batch goes on. The summary (``summary.csv``,
``summary.json``) is written at the end. Results do not depend on the engine or the worker
count: the same manifest gives byte-identical motions everywhere.

    import sinew.batch
    records = sinew.batch.run("manifest.json", "out", engine="dask", workers=2)

No scheduler is written here: ``local`` is the Rust batch runner (one thread per item),
``ray`` submits one Ray task per item (``ray.init`` is called if Ray is not initialised yet),
``dask`` maps the items over a ``dask.distributed`` client (a ``LocalCluster`` of
single-threaded worker processes unless a ``client`` is given). For a Slurm array use the
command line: ``sinew batch MANIFEST --out DIR --shard $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT``.
"""

from __future__ import annotations

import json
import os
import warnings
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

from . import _native

ENGINES = ("local", "ray", "dask")


def items(manifest: str, shard: Optional[Tuple[int, int]] = None) -> List[Dict[str, Any]]:
    """The manifest's items (dicts with ``id``, ``job`` and ``format``), checked as ``sinew batch`` checks them."""
    return [json.loads(t) for t in _native.read_manifest(os.fspath(manifest), shard)]


def run_item(item: Dict[str, Any], out_dir: str, force: bool = False) -> Dict[str, Any]:
    """Runs one item into ``out_dir`` (one thread) and returns its summary record. Never raises
    for a failed item: the record says ``status: failed`` with the error."""
    return json.loads(_native.run_item(json.dumps(item), os.fspath(out_dir), force, 1))


def run(
    manifest: str,
    out_dir: str,
    engine: str = "local",
    workers: Optional[int] = None,
    force: bool = False,
    shard: Optional[Tuple[int, int]] = None,
    client: Any = None,
    progress: Optional[Callable[[Dict[str, Any]], None]] = None,
) -> List[Dict[str, Any]]:
    """Runs every item of ``manifest`` into ``out_dir`` on ``engine`` and writes the summary.

    ``workers``: items at once (default: one per core; for ``ray`` the CPUs given to
    ``ray.init``, for ``dask`` the ``LocalCluster``'s worker processes). ``client``: an existing
    ``dask.distributed.Client`` (``dask``) — then ``workers`` is not used. ``progress(record)``
    is called as items finish (``ray`` and ``dask``). Returns the records in manifest order.
    """
    if engine not in ENGINES:
        raise ValueError(f"engine {engine!r}: expected one of {', '.join(ENGINES)}")
    out_dir = os.fspath(out_dir)
    os.makedirs(out_dir, exist_ok=True)
    texts = _native.read_manifest(os.fspath(manifest), shard)
    todo = [json.loads(t) for t in texts]
    workers = workers or os.cpu_count() or 1
    if engine == "local":
        records = [json.loads(r) for r in _native.run_items(texts, out_dir, force, workers)]
        if progress:
            for r in records:
                progress(r)
    elif engine == "ray":
        records = _run_ray(todo, out_dir, force, workers, progress)
    else:
        records = _run_dask(todo, out_dir, force, workers, client, progress)
    name = "summary" if shard is None else f"summary-{shard[0]}-of-{shard[1]}"
    _native.write_summary(out_dir, [json.dumps(r) for r in records], name)
    # Results that failed, did not converge or are not feasible are said, never silent.
    for r in records:
        if r["verdict"] != "feasible":
            warnings.warn(f"sinew batch: {r['id']}: {r['verdict']}: {r['message']}", UserWarning, stacklevel=2)
    return records


def _run_ray(todo: Sequence[Dict[str, Any]], out_dir: str, force: bool, workers: int, progress) -> List[Dict[str, Any]]:
    import ray

    if not ray.is_initialized():
        ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
    task = ray.remote(num_cpus=1, max_retries=0)(run_item)
    refs = [task.remote(item, out_dir, force) for item in todo]
    index = {ref: k for k, ref in enumerate(refs)}
    records: List[Optional[Dict[str, Any]]] = [None] * len(refs)
    pending = list(refs)
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        for ref in done:
            r = ray.get(ref)
            records[index[ref]] = r
            if progress:
                progress(r)
    return [r for r in records if r is not None]


def _run_dask(
    todo: Sequence[Dict[str, Any]], out_dir: str, force: bool, workers: int, client, progress
) -> List[Dict[str, Any]]:
    from dask.distributed import Client, LocalCluster, as_completed

    own = client is None
    cluster = None
    if own:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster)
    try:
        futures = client.map(run_item, list(todo), out_dir=out_dir, force=force, pure=False)
        index = {f.key: k for k, f in enumerate(futures)}
        records: List[Optional[Dict[str, Any]]] = [None] * len(futures)
        for f in as_completed(futures):
            r = f.result()
            records[index[f.key]] = r
            if progress:
                progress(r)
        return [r for r in records if r is not None]
    finally:
        if own:
            client.close()
            cluster.close()
