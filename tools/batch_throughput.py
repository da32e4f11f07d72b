"""Throughput of `sinew batch` and `sinew.batch.run` (issue 18): items per second and per core
for 1 and 2 workers on each engine, on the six clips x two conditions of
examples/batch/six_clips.json, each run into a fresh folder (nothing skipped).

    python tools/batch_throughput.py [--engines local,ray,dask] [--workers 1,2] [--cli target/release/sinew]

Prints a Markdown table (for docs/benchmarks.md) and a projection for a 10,000-clip library.
"""

import argparse
import os
import pathlib
import shutil
import subprocess
import tempfile
import time

import sinew.batch

ROOT = pathlib.Path(__file__).resolve().parents[1]
MANIFEST = ROOT / "examples" / "batch" / "six_clips.json"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--engines", default="cli,local,ray,dask")
    ap.add_argument("--workers", default="1,2")
    ap.add_argument("--cli", default=str(ROOT / "target" / "release" / "sinew"))
    args = ap.parse_args()
    rows = []
    scratch = pathlib.Path(tempfile.mkdtemp(prefix="sinew-throughput-"))
    for engine in args.engines.split(","):
        for workers in [int(w) for w in args.workers.split(",")]:
            out = scratch / f"{engine}-{workers}"
            start = time.perf_counter()
            if engine == "cli":
                subprocess.run([args.cli, "batch", str(MANIFEST), "--out", str(out), "--jobs", str(workers)],
                               check=True, capture_output=True)
                import json
                records = json.loads((out / "summary.json").read_text())
            else:
                records = sinew.batch.run(MANIFEST, out, engine=engine, workers=workers)
                if engine == "ray":
                    import ray
                    ray.shutdown()
            wall = time.perf_counter() - start
            compute = sum(r["seconds"] for r in records)
            n = len(records)
            rows.append((engine, workers, n, wall, compute, n / wall, n / wall / workers))
            print(f"{engine} x{workers}: {n} items in {wall:.1f} s", flush=True)
            shutil.rmtree(out, ignore_errors=True)
    print()
    print("| engine | workers | items | wall [s] | items/s | items/s per core | 10,000 clips × 2 conditions |")
    print("|---|---|---|---|---|---|---|")
    for engine, workers, n, wall, compute, rate, per_core in rows:
        hours = 20000 / rate / 3600
        print(f"| {engine} | {workers} | {n} | {wall:.1f} | {rate:.3f} | {per_core:.3f} | {hours:.1f} h |")
    shutil.rmtree(scratch, ignore_errors=True)


if __name__ == "__main__":
    main()
