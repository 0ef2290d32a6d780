#!/usr/bin/env python3
"""Parameter studies of the packed FMU on Dask: one row in, one row out.

    .venv/bin/python scripts/sweep.py --input IN.csv --output OUT.csv [--workers N]
        [--scheduler ADDRESS] [--stop-time 10] [--tolerance 1e-6] [--resume] [--plot FIG.png]
    .venv/bin/python scripts/sweep.py --spec SPEC.toml [--write-rows ROWS.csv] [--output OUT.parquet] ...

Input rows (CSV or Parquet, or a TOML spec expanded by bridge_sweep.spec) go
in batches to Dask workers: a LocalCluster of --workers processes by default,
or the cluster of --scheduler (whose workers need only Python with FMPy and
Dask: the FMU and this code travel through Dask). Each worker process runs
its rows on one FMI instance (bridge_sweep.runner). Finished batches are on
disk at once (bridge_sweep.store), so Ctrl-C loses only the batches in flight
and --resume continues. The output has the input columns, then
peakSpringTorque, peakTime, rule.nen, rule.damped, w1, w2, status, message.
"""

import argparse
import hashlib
import json
import logging
import math
import os
import resource
import signal
import sys
import threading
import time

import pandas as pd

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from bridge_sweep import store  # noqa: E402
from bridge_sweep.progress import Progress  # noqa: E402
from bridge_sweep.variables import (FAILED, ID, KINDS, MESSAGE, RESULTS, STATUS,  # noqa: E402
                                    Interface, typed_chunk)

DEFAULT_FMU = os.path.join(HERE, "..", "target", "fmu", "MovableBridgePowertrain.fmu")
IN_FLIGHT_PER_WORKER = 3  # batches queued per worker: enough to keep it busy, few enough to stay small
# A task costs the driver and scheduler about a millisecond or more; a row about 60 us of compute.
MIN_BATCH, MAX_BATCH, TASKS_PER_WORKER = 100, 2000, 8


def parse(argv):
    p = argparse.ArgumentParser(prog="sweep.py", description=__doc__.split("\n\n")[0])
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--input", help="rows to run: .csv or .parquet, columns = FMU variable names (+ id)")
    src.add_argument("--spec", help="TOML spec of lists and ranges (see scripts/bridge_sweep/spec.py)")
    p.add_argument("--output", help="results: .csv or .parquet, one row per input row, in input order")
    p.add_argument("--write-rows", help="with --spec: write the expanded rows to this .csv/.parquet")
    p.add_argument("--fmu", default=DEFAULT_FMU, help="the FMU (default: target/fmu/MovableBridgePowertrain.fmu)")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                   help="worker processes of the local cluster (default: one per core)")
    p.add_argument("--scheduler", help="address of a running Dask scheduler, e.g. tcp://10.0.0.5:8786")
    p.add_argument("--stop-time", type=float, default=None, help="seconds per run (default: the FMU's, 10)")
    p.add_argument("--tolerance", type=float, default=None, help="relative tolerance (default: the FMU's, 1e-6)")
    p.add_argument("--batch-size", type=int, default=None,
                   help="rows per Dask task and per part on disk (default: about 8 tasks per worker, "
                        f"{MIN_BATCH} to {MAX_BATCH} rows; on --resume, the interrupted sweep's)")
    p.add_argument("--resume", action="store_true", help="continue an interrupted sweep into the same --output")
    p.add_argument("--plot", help="figure of the peaks per load case against the rules (.png)")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    p.add_argument("--stats", help="write the sweep's timings and counts to this .json")
    a = p.parse_args(argv)
    if a.output is None and a.write_rows is None:
        p.error("nothing to do: give --output (and/or --write-rows with --spec)")
    if a.write_rows and not a.spec:
        p.error("--write-rows needs --spec")
    if a.plot and not a.output:
        p.error("--plot needs --output")
    if (a.batch_size is not None and a.batch_size < 1) or a.workers < 1:
        p.error("--batch-size and --workers must be >= 1")
    for name, x in (("--stop-time", a.stop_time), ("--tolerance", a.tolerance)):
        if x is not None and not (math.isfinite(x) and x > 0):
            p.error(f"{name} must be a finite number > 0 (got {x:g})")
    if a.input and a.output and (os.path.abspath(a.input) == os.path.abspath(a.output) or (
            os.path.exists(a.input) and os.path.exists(a.output) and os.path.samefile(a.input, a.output))):
        p.error("--output is the --input file: the results would overwrite the rows")
    return a


class Source:
    """The input rows: a file or an expanded spec, streamed in batches."""

    def __init__(self, args):
        if args.spec:
            from bridge_sweep.spec import Spec
            try:
                with open(args.spec, encoding="utf-8") as f:
                    self.text = f.read()
            except (OSError, UnicodeDecodeError) as e:
                raise SystemExit(f"sweep: cannot read the spec {args.spec}: {getattr(e, 'strerror', None) or e}")
            self.spec = Spec(self.text, args.spec)
            self.columns, self.rows = self.spec.names, len(self.spec)
            self.fingerprint = store.fingerprint_text(self.text)
        else:
            self.spec, self.path = None, args.input
            store.file_format(args.input, "input")
            if not os.path.isfile(args.input):
                raise SystemExit(f"sweep: no input file {args.input}")
            try:
                self.columns, self.rows = store.columns_of(args.input), store.count_rows(args.input)
            except pd.errors.EmptyDataError:
                raise SystemExit(f"sweep: {args.input} is empty: it needs a header of variable names") from None
            self.fingerprint = store.fingerprint_file(args.input)

    def chunks(self, size):
        if self.spec is not None:
            return store.rechunk(self.spec.frames(size), size)
        return store.read_chunks(self.path, size)


def default_batch_size(rows, args):
    """About TASKS_PER_WORKER tasks per worker (a real cluster's size is not known yet: 4 assumed)."""
    workers = 4 if args.scheduler else args.workers
    return min(MAX_BATCH, max(MIN_BATCH, -(-rows // (TASKS_PER_WORKER * workers))))


def make_batch(index, frame, by_kind, size, stop_time, tolerance):
    arrays, typed, unreadable = typed_chunk(frame, by_kind)
    batch = {"first": index * size, "rows": len(frame), "unreadable": unreadable,
             "vrs": {k: tuple(v.value_reference for v in by_kind[k]) for k in KINDS},
             "values": arrays, "stop_time": stop_time, "tolerance": tolerance}
    for name, series in typed.items():
        frame[name] = series
    return batch, frame


def part_table(frame, result):
    import pyarrow as pa
    from bridge_sweep.runner import STATUS_CODES
    table = pa.Table.from_pandas(frame, preserve_index=False)
    for j, name in enumerate(RESULTS):
        table = table.append_column(name, pa.array(result["results"][:, j], pa.float64()))
    table = table.append_column(STATUS, pa.array([STATUS_CODES[s] for s in result["status"]], pa.string()))
    return table.append_column(MESSAGE, pa.array([m or "" for m in result["messages"]], pa.string()))


def lost_batch(batch, error):
    """A batch whose task could not complete (e.g. its workers kept dying): every row failed."""
    import numpy as np
    n = batch["rows"]
    return {"results": np.full((n, len(RESULTS)), np.nan), "status": np.full(n, 2, np.int8),
            "messages": [f"the batch could not be run: {type(error).__name__}: " + " ".join(str(error).split())] * n}


def code_zip(directory):
    """This package as a zip, and its content hash, for a real cluster's scheduler and workers."""
    import glob
    import uuid
    import zipfile
    files = sorted(glob.glob(os.path.join(HERE, "bridge_sweep", "*.py")))
    sha = hashlib.sha256(b"".join(open(f, "rb").read() for f in files)).hexdigest()[:12]
    # A fresh file name each time: re-importing a zip under a name a process
    # has imported before trips CPython's zipimport cache (cpython#121342,
    # a KeyError in distributed's import_file), so no path is ever reused.
    path = os.path.join(directory, f"bridge_sweep_{sha}_{uuid.uuid4().hex[:8]}.zip")
    with zipfile.ZipFile(path, "w") as z:
        for f in files:
            z.write(f, os.path.join("bridge_sweep", os.path.basename(f)))
    return path, sha


def _has_plugin(dask_scheduler, name):
    """Runs on the scheduler: has this package version been installed there already?"""
    return name in dask_scheduler.plugins and name in dask_scheduler.worker_plugins


def install_code(client, directory):
    """The tasks name our functions, so the scheduler and every worker (also one
    that joins later) must import this package. Installed once per cluster and
    package version: the same plugins that `client.upload_file` registers, but
    under a name of our own, so a second sweep on the same cluster finds them
    instead of piling up another copy and re-importing it in every worker."""
    from distributed.diagnostics.plugin import SchedulerUploadFile, UploadFile
    path, sha = code_zip(directory)
    name = f"bridge_sweep-{sha}"
    if client.run_on_scheduler(_has_plugin, name=name):
        return
    client.register_plugin(SchedulerUploadFile(path), name=name)
    client.register_plugin(UploadFile(path), name=name)


def start_client(args, fmu_bytes):
    """A Dask client (a new LocalCluster, or the given scheduler) whose workers hold the FMU."""
    import tempfile

    import cloudpickle
    import dask
    from distributed import Client, LocalCluster

    # Dask keeps its last messages under 1 MB for debugging (1000 by default);
    # every submitted batch is one, which alone would grow the driver by ~50 MB.
    dask.config.set({"distributed.admin.low-level-log-length": 20})

    import bridge_sweep.runner
    import bridge_sweep.variables
    # The plugin travels by value, so that a worker that joins or restarts can
    # build it before anything else is installed there.
    for m in (bridge_sweep.variables, bridge_sweep.runner):
        cloudpickle.register_pickle_by_value(m)
    if args.scheduler:
        try:
            client = Client(args.scheduler, timeout="20s")
        except OSError as e:
            raise SystemExit(f"sweep: cannot reach the Dask scheduler at {args.scheduler}: {e}")
        cluster = None
        with tempfile.TemporaryDirectory() as d:
            install_code(client, d)
    else:
        cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.ERROR)
        client = Client(cluster)
    client.register_plugin(bridge_sweep.runner.FMUPlugin(fmu_bytes), name=bridge_sweep.runner.PLUGIN)
    return client, cluster


def run(args):
    t_start = time.perf_counter()
    fmu = os.path.abspath(args.fmu)
    if not os.path.isfile(fmu):
        raise SystemExit(f"sweep: no FMU at {fmu}: build it with `cargo build -p packaging --release`")
    iface = Interface(fmu)
    source = Source(args)
    iface.check_columns(source.columns)  # before anything runs
    if source.spec is not None:
        source.spec.check_kinds(lambda name: iface.settable[name].kind if name in iface.settable else None)
    stats = {"rows": source.rows, "ran": 0}
    if args.write_rows:
        store.write_frames(source.chunks(args.batch_size or 10_000), args.write_rows)
        print(f"sweep: {source.rows:,} rows written to {args.write_rows}", file=sys.stderr)
    if not args.output:
        return stats
    store.file_format(args.output, "output")
    stop_time = args.stop_time if args.stop_time is not None else (iface.default_stop_time or 10.0)
    tolerance = args.tolerance if args.tolerance is not None else iface.default_tolerance
    with open(fmu, "rb") as f:
        fmu_bytes = f.read()
    parts = store.Parts(args.output)
    if args.batch_size is None:
        earlier = parts.manifest() if args.resume else None
        args.batch_size = earlier["batch_size"] if earlier else default_batch_size(source.rows, args)
    manifest = {**source.fingerprint, "rows": source.rows, "columns": source.columns,
                "batch_size": args.batch_size, "stop_time": stop_time, "tolerance": tolerance,
                "fmu_sha256": hashlib.sha256(fmu_bytes).hexdigest()}
    done = parts.open(manifest, args.resume)
    n_batches = -(-source.rows // args.batch_size)
    already = sum(min(args.batch_size, source.rows - i * args.batch_size) for i in done if i < n_batches)
    if done:
        print(f"sweep: resuming, {already:,} of {source.rows:,} rows already on disk", file=sys.stderr)
    by_kind = iface.columns_by_kind(source.columns)

    if args.resume and not done:
        print(f"sweep: nothing to resume in {parts.dir}: running the whole sweep", file=sys.stderr)
    t_cluster = time.perf_counter()
    try:
        client, cluster = start_client(args, fmu_bytes) if len(done) < n_batches else (None, None)
    except BaseException:
        if not done:
            parts.remove()  # nothing ran: no unfinished sweep to leave behind
        raise
    # Only the main thread may set a handler (sweep() can be a library call).
    _interrupted.clear()
    previous_sigint = signal.signal(signal.SIGINT, _note_interrupt) if threading.current_thread() is threading.main_thread() else None
    try:
        t_run = time.perf_counter()
        stats["cluster_start_s"] = t_run - t_cluster
        if client is not None:
            stats["workers"] = len(client.scheduler_info(n_workers=-1)["workers"])
            stats["ran"], stats["workers_busy_s"] = _sweep(client, source, done, by_kind, parts, args, stop_time,
                                                           tolerance, already)
        stats["run_s"] = time.perf_counter() - t_run
    except SystemExit:
        if not done and not any(n.endswith(".parquet") for n in os.listdir(parts.dir)):
            parts.remove()  # nothing finished: no unfinished sweep to leave behind
        raise
    except KeyboardInterrupt:
        on_disk = len([n for n in os.listdir(parts.dir) if n.endswith(".parquet")])
        print(f"\nsweep: interrupted; {on_disk} finished batches are on disk in {parts.dir}. "
              f"Run the same command with --resume to continue.", file=sys.stderr)
        raise SystemExit(130)
    finally:
        if previous_sigint is not None:
            signal.signal(signal.SIGINT, previous_sigint)
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    stats["driver_max_rss_mb_before_merge"] = _peak_rss_mb()
    parts.assemble(n_batches)
    stats["total_s"] = time.perf_counter() - t_start
    stats["runs_per_s"] = stats["ran"] / stats["run_s"] if stats["run_s"] > 0 else 0.0
    print(f"sweep: {source.rows:,} rows in {args.output}; ran {stats['ran']:,} in {stats['run_s']:.2f} s "
          f"({stats['runs_per_s']:,.0f} runs/s) on {stats.get('workers', 0)} workers, "
          f"{stats['total_s']:.2f} s in all (cluster start {stats['cluster_start_s']:.2f} s)", file=sys.stderr)
    usage = resource.getrusage(resource.RUSAGE_SELF)
    stats["driver_max_rss_mb"] = _peak_rss_mb()
    stats["driver_cpu_s"] = usage.ru_utime + usage.ru_stime
    if args.stats:
        with open(args.stats, "w") as f:
            json.dump(stats, f, indent=1)
    if args.plot:
        from bridge_sweep.plot import plot
        plot(args.output, args.plot, source.columns, iface)
        print(f"sweep: figure in {args.plot}", file=sys.stderr)
    return stats


_interrupted = []


def _note_interrupt(signum, frame):
    """SIGINT: remembered, then raised as usual."""
    _interrupted.append(signum)
    raise KeyboardInterrupt


# Seconds between two looks at a cluster's workers (a test sets it shorter).
WATCH_S = float(os.environ.get("BRIDGE_SWEEP_TEST_WATCH_S", "30"))


def _watch_workers(client, address, stop):
    """On a cluster of its own (--scheduler), a sweep whose workers are all
    gone waits for one without end: say so, and say when one is back."""
    alone = False
    while not stop.wait(WATCH_S):
        try:
            n = len(client.scheduler_info(n_workers=-1)["workers"])
        except Exception:  # the client is closing: nothing to tell
            continue
        if n == 0 and not alone:
            print(f"\nsweep: no worker is connected to the scheduler: the sweep waits for one "
                  f"(start `dask worker {address}`)", file=sys.stderr, flush=True)
        elif n and alone:
            print(f"sweep: {n} worker{'s' if n > 1 else ''} connected again", file=sys.stderr, flush=True)
        alone = n == 0


def _sweep(client, source, done, by_kind, parts, args, stop_time, tolerance, already):
    """Submits batches (a bounded number in flight) and writes each as it completes; returns the
    runs and the seconds the workers spent running them."""
    from distributed import as_completed

    from bridge_sweep.runner import run_batch_on_worker
    progress = None if args.quiet else Progress(source.rows, already)
    workers = max(1, len(client.scheduler_info(n_workers=-1)["workers"]))
    pending = {}
    todo = ((i, f) for i, f in enumerate(source.chunks(args.batch_size)) if i not in done)
    ac = as_completed()

    def submit_next():
        for index, frame in todo:
            batch, frame = make_batch(index, frame, by_kind, args.batch_size, stop_time, tolerance)
            fut = client.submit(run_batch_on_worker, batch, key=f"bridge-batch-{index}-{os.getpid()}-{id(ac)}",
                                pure=False, retries=1)
            pending[fut] = (index, batch, frame)
            ac.add(fut)
            return True
        return False

    for _ in range(IN_FLIGHT_PER_WORKER * workers):
        if not submit_next():
            break
    stop_watch = threading.Event()
    if args.scheduler:
        threading.Thread(target=_watch_workers, args=(client, args.scheduler, stop_watch), daemon=True).start()
    try:
        ran, busy = _collect(ac, pending, parts, progress, submit_next)
    finally:
        stop_watch.set()
    if progress:
        progress.finish()
    return ran, busy


def _collect(ac, pending, parts, progress, submit_next):
    """Writes each batch as it completes and submits the next; returns the
    runs and the seconds the workers spent on them."""
    ran, busy, succeeded = 0, 0.0, False
    for fut in ac:
        # A Ctrl-C whose KeyboardInterrupt never reached this loop still
        # stops the sweep here, between two batches: the full test suite
        # lost one in 3 of 7 runs (where it went is not known; the Dask
        # client runs code of its own in this thread).
        if _interrupted:
            raise KeyboardInterrupt
        index, batch, frame = pending.pop(fut)
        try:
            result = fut.result()
            succeeded = True
        except Exception as e:
            if not succeeded:  # nothing has ever worked: a broken set-up, not a bad batch
                raise SystemExit(f"sweep: the first batch failed on the cluster: {type(e).__name__}: {e}")
            result = lost_batch(batch, e)  # the task itself was lost; its rows say so
        parts.write(index, part_table(frame, result))
        busy += result.get("busy_s", 0.0)
        ran += batch["rows"]
        if progress:
            progress.update(batch["rows"])
        fut.release()
        submit_next()
    return ran, busy


def _peak_rss_mb():
    """This process's peak memory. VmHWM, where there is one: ru_maxrss also
    counts the parent's memory before exec (Linux keeps it across exec)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main(argv=None):
    return run(parse(sys.argv[1:] if argv is None else argv))


if __name__ == "__main__":
    main()
