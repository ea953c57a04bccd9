"""The same 16-run sweep (sweeps/bench_16.toml) one run after another and on a 2-worker
LocalCluster: speed-up (target >= 1.8 on 2 cores) and memory per worker.

    .venv/bin/python benchmarks/bench_batch.py [--sweep FILE] [--workers N]
"""
from __future__ import annotations

import argparse
import io
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import psutil
from dask.distributed import Client, LocalCluster

from cosim.batch import FAULT, run_batch
from interface.config import REPO_ROOT

TARGET_SPEED_UP = 1.8


def timed_batch(sweep: Path, out: Path, **how) -> tuple[float, list[dict]]:
    start = time.perf_counter()
    records = run_batch(sweep, out_dir=out, progress_stream=io.StringIO(), **how)
    return time.perf_counter() - start, records


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sweep", default=str(REPO_ROOT / "sweeps" / "bench_16.toml"))
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    sweep = Path(args.sweep)
    # Other work on the machine takes cores from the batch: the load before each phase says how much.
    load_before = {}
    with tempfile.TemporaryDirectory(prefix="bench-batch-") as tmp:
        load_before["serial"] = os.getloadavg()[0]
        serial_time, serial = timed_batch(sweep, Path(tmp) / "serial", serial=True)
        # The cluster is started here, inside the timing, and reached by its address: the
        # same path as `--scheduler`, and its workers' memory can be read.
        load_before["parallel"] = os.getloadavg()[0]
        start = time.perf_counter()
        with LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True, dashboard_address=None,
                          silence_logs=40) as cluster, Client(cluster) as client:
            idle = client.run(lambda: psutil.Process().memory_info().rss)
            batch_time, parallel = timed_batch(sweep, Path(tmp) / "parallel", scheduler=cluster.scheduler_address)
            busy = client.run(lambda: psutil.Process().memory_info().rss)
        parallel_time = time.perf_counter() - start
    faults = [r for r in serial + parallel if r["outcome"] == FAULT]
    sim_time = sum(r["sim_time"] or 0.0 for r in serial)
    result = {
        "runs": len(serial),
        "simulated_s_per_run": round(sim_time / len(serial), 2),
        "serial_wall_s": round(serial_time, 2),
        f"parallel_{args.workers}_workers_wall_s": round(parallel_time, 2),
        "cluster_startup_and_shutdown_s": round(parallel_time - batch_time, 2),
        "speed_up": round(serial_time / parallel_time, 2),
        "speed_up_without_cluster_startup": round(serial_time / batch_time, 2),
        "target_met": serial_time / parallel_time >= TARGET_SPEED_UP,
        # CPU seconds the runs got per second of wall time and worker: below 1, other work took cores.
        "serial_cpu_per_wall": round(sum(r["cpu_time"] for r in serial) / serial_time, 2),
        "parallel_cpu_per_wall_and_worker": round(sum(r["cpu_time"] for r in parallel) / batch_time / args.workers, 2),
        "run_process_peak_rss_mb_max": max((r["peak_rss_mb"] or 0) for r in parallel),
        "worker_rss_mb_idle": sorted(round(v / 2**20, 1) for v in idle.values()),
        "worker_rss_mb_after": sorted(round(v / 2**20, 1) for v in busy.values()),
        "load_average_1min_before": load_before,
        "faults": len(faults),
        "first_fault": faults[0]["error"] if faults else None,
    }
    print(json.dumps(result, indent=2))
    return 1 if faults else 0


if __name__ == "__main__":
    sys.exit(main())
