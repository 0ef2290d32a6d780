"""scripts/sweep.py end to end, against independent truth.

- On a real Dask cluster started here (a `dask scheduler` and two `dask worker`
  processes on 127.0.0.1 with their own ports, whose environment does not
  have our code: it and the FMU travel through Dask): every ok row equals a
  single `simulate_fmu` run at the same tolerance to 1e-12 relative; refused
  rows carry the FMU's own message; a worker killed mid-sweep loses no row and
  duplicates none; a TOML spec, --write-rows, Parquet in and out, --plot.
- On the default LocalCluster: Ctrl-C and a killed driver leave the finished
  rows on disk, and --resume runs exactly the missing ones.
"""

import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from fmpy import simulate_fmu

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
SWEEP = os.path.join(ROOT, "scripts", "sweep.py")
DASK = os.path.join(os.path.dirname(sys.executable), "dask")
RESULTS = ["peakSpringTorque", "peakTime", "rule.nen", "rule.damped", "w1", "w2"]
HOOK = "BRIDGE_SWEEP_TEST_"


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def sweep(*args, env=None, check=True):
    p = subprocess.run([sys.executable, SWEEP, "--quiet", *map(str, args)], env=env, capture_output=True,
                       text=True, timeout=180)
    if check and p.returncode != 0:
        raise AssertionError(f"sweep.py failed ({p.returncode}):\n{p.stderr}")
    return p


def truth(unzipdir, start_values, stop_time, tolerance):
    """One simulate_fmu run, the way a user would do it (with its own output grid)."""
    r = simulate_fmu(unzipdir, start_values=start_values, stop_time=stop_time, relative_tolerance=tolerance,
                     output=["peakSpringTorque", "peakTime", "w1", "w2"], validate=False)
    return {n: float(r[n][-1]) for n in ["peakSpringTorque", "peakTime", "w1", "w2"]}


def assert_close(got, want, what):
    assert abs(got - want) <= 1e-12 * max(abs(want), 1e-300) or got == want, f"{what}: {got!r} != {want!r}"


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A real scheduler and two workers; yields (address, dir of the kill mark, run-log dir)."""
    tmp = tmp_path_factory.mktemp("cluster")
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {k: v for k, v in os.environ.items() if not k.startswith(HOOK) and k != "PYTHONPATH"}
    mark = tmp / "killed"
    mark.write_text("")  # present = disarmed; the kill test removes it to arm the hook once
    env.update({HOOK + "KILL_ROW": "23", HOOK + "KILL_MARK": str(mark), HOOK + "RUN_LOG": str(tmp / "runs")})
    os.makedirs(tmp / "runs")
    procs = [subprocess.Popen([DASK, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                              env=env, cwd=tmp, stdout=subprocess.DEVNULL, stderr=open(tmp / "scheduler.log", "w"))]
    try:
        for i in range(2):
            procs.append(subprocess.Popen(
                [DASK, "worker", address, "--nthreads", "1", "--nworkers", "1", "--host", "127.0.0.1",
                 "--worker-port", str(free_port()), "--nanny-port", str(free_port()), "--no-dashboard",
                 "--local-directory", str(tmp / f"w{i}")],
                env=env, cwd=tmp, stdout=subprocess.DEVNULL, stderr=open(tmp / f"worker{i}.log", "w")))
        from distributed import Client
        with Client(address, timeout="60s") as c:
            c.wait_for_workers(2, timeout=90)
        yield address, mark, tmp / "runs"
    finally:
        for group in (procs[1:], procs[:1]):  # the workers, then the scheduler
            for p in group:
                p.terminate()
            for p in group:
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()


ROWS = [  # id, start values; a refused, a NaN and an unreadable row among good ones
    ("open-const", {"loadCase": 1}),
    ("open-cage", {"loadCase": 1, "drive": 2, "c": 0.03}),
    ("open-slip", {"loadCase": 1, "drive": 3, "motor.b1": -6.0}),
    ("neg-J1", {"loadCase": 1, "J1": -1.0}),
    ("supports", {"loadCase": 1, "preloaded": False, "k": 3.1}),
    ("accel", {"loadCase": 2, "M1": 12.0, "J2": 0.2}),
    ("nan-k", {"loadCase": 1, "k": float("nan")}),
    ("brake-const", {"loadCase": 3, "brake.law": 1, "c": 0.1}),
    ("brake-smooth", {"loadCase": 3, "brake.c1": 0.1, "brake.c2": 0.1}),
    ("closing", {"loadCase": 1, "direction": 2, "drive": 2}),
    ("bad-cell", {"loadCase": 1}),
    ("after-bad", {"loadCase": 3, "k": 2.0, "c": 0.08}),
]
COLUMNS = ["id", "loadCase", "direction", "drive", "J1", "J2", "k", "c", "M1", "preloaded", "motor.b1",
           "brake.law", "brake.c1", "brake.c2"]


def input_csv(path, md_defaults):
    """The rows as a CSV with every column (defaults filled in from the model description)."""
    lines = [",".join(COLUMNS)]
    for rid, values in ROWS:
        cells = [rid]
        for col in COLUMNS[1:]:
            v = values.get(col, md_defaults[col])
            cells.append(("true" if v else "false") if isinstance(v, bool) else str(v))
        if rid == "bad-cell":
            cells[COLUMNS.index("c")] = "0.05x"
        if rid == "open-cage":
            cells[COLUMNS.index("drive")] = "squirrelCage"  # an enumeration item by name
        lines.append(",".join(cells))
    path.write_text("\n".join(lines) + "\n")


@pytest.fixture(scope="module")
def defaults(model_description):
    out = {}
    for v in model_description.modelVariables:
        if v.start is not None:
            out[v.name] = {"Real": float, "Boolean": lambda s: s in ("true", True, "1")}.get(v.type, int)(v.start)
    return out


def test_rows_equal_single_simulate_fmu_runs(cluster, unzipdir, defaults, tmp_path):
    address, _, _ = cluster
    input_csv(tmp_path / "in.csv", defaults)
    stop, tol = 6.0, 1e-7
    sweep("--input", tmp_path / "in.csv", "--output", tmp_path / "out.csv", "--scheduler", address,
          "--stop-time", stop, "--tolerance", tol, "--batch-size", 3)
    out = pd.read_csv(tmp_path / "out.csv", keep_default_na=False, float_precision="round_trip")
    assert list(out.columns) == COLUMNS + RESULTS + ["status", "message"]
    assert list(out["id"]) == [r for r, _ in ROWS]  # one row per input row, in input order
    status = dict(zip(out["id"], out["status"]))
    assert {r for r, s in status.items() if s != "ok"} == {"neg-J1", "nan-k", "bad-cell"}
    msg = dict(zip(out["id"], out["message"]))
    assert "J1 must be finite and > 0 (got -1)" in msg["neg-J1"]
    assert "k" in msg["nan-k"] and "NaN" in msg["nan-k"]
    assert msg["bad-cell"] == "c: not a number (got '0.05x')"
    for (rid, values), (_, row) in zip(ROWS, out.iterrows()):
        if status[rid] != "ok":
            assert all(row[n] == "" for n in RESULTS), rid
            continue
        want = truth(unzipdir, values, stop, tol)
        for n, x in want.items():
            assert_close(float(row[n]), x, f"{rid} {n}")


def test_a_killed_worker_loses_no_row_and_repeats_none(cluster, unzipdir, tmp_path):
    address, mark, runs = cluster
    n = 60
    rows = pd.DataFrame({"id": range(n), "c": np.linspace(0.02, 0.1, n), "k": np.linspace(2.0, 3.0, n)})
    rows.to_csv(tmp_path / "in.csv", index=False)
    for f in runs.iterdir():
        f.unlink()
    mark.unlink()  # arm: the worker that reaches row 23 kills itself (SIGKILL), once
    sweep("--input", tmp_path / "in.csv", "--output", tmp_path / "out.parquet", "--scheduler", address,
          "--batch-size", 5)
    assert mark.exists(), "the kill hook did not fire"
    out = pq.read_table(tmp_path / "out.parquet").to_pandas()
    assert list(out["id"].astype(int)) == list(range(n))  # ids of a CSV stay text
    assert (out["status"] == "ok").all()
    ran = [int(x) for f in runs.iterdir() for x in f.read_text().split()]
    assert sorted(set(ran)) == list(range(n))  # the killed batch was run again elsewhere
    for i in (0, 23, 59):
        want = truth(unzipdir, {"c": rows.c[i], "k": rows.k[i]}, 10.0, 1e-6)
        assert_close(out["peakSpringTorque"][i], want["peakSpringTorque"], f"row {i}")


SPEC = """
[sample]
method = "lhs"
n = 12
seed = 7
[parameters]
loadCase = [1, 3]
c = { distribution = "loguniform", low = 0.027, high = 0.108 }
k = { low = 2.0, high = 3.0 }
"""


def test_spec_rows_parquet_and_plot(cluster, unzipdir, tmp_path):
    address, _, _ = cluster
    (tmp_path / "s.toml").write_text(SPEC)
    sweep("--spec", tmp_path / "s.toml", "--write-rows", tmp_path / "rows.parquet")
    rows = pq.read_table(tmp_path / "rows.parquet").to_pandas()
    assert list(rows.columns) == ["loadCase", "c", "k"] and len(rows) == 24
    sweep("--input", tmp_path / "rows.parquet", "--output", tmp_path / "a.parquet", "--scheduler", address,
          "--batch-size", 5, "--plot", tmp_path / "fig.png")
    sweep("--spec", tmp_path / "s.toml", "--output", tmp_path / "b.csv", "--scheduler", address, "--batch-size", 7)
    a = pq.read_table(tmp_path / "a.parquet").to_pandas()
    b = pd.read_csv(tmp_path / "b.csv", keep_default_na=False, float_precision="round_trip")
    assert np.array_equal(a[["loadCase", "c", "k"]].to_numpy(), rows.to_numpy())
    for n in ["c", "k"] + RESULTS:  # CSV keeps every digit (read back with round_trip)
        assert np.array_equal(a[n].to_numpy(), b[n].astype(float).to_numpy()), n
    i = 17
    want = truth(unzipdir, {"loadCase": int(rows.loadCase[i]), "c": rows.c[i], "k": rows.k[i]}, 10.0, 1e-6)
    assert_close(a["peakSpringTorque"][i], want["peakSpringTorque"], "spec row")
    assert (tmp_path / "fig.png").stat().st_size > 10_000
    # Several sweeps have now run on this cluster: our code was installed on
    # it once (re-importing it per sweep is what tripped zipimport's cache).
    from distributed import Client
    with Client(address, timeout="60s") as c:
        names = c.run_on_scheduler(lambda dask_scheduler: (sorted(dask_scheduler.plugins),
                                                           sorted(dask_scheduler.worker_plugins)))
    for kind in names:
        assert len([n for n in kind if n.startswith("bridge_sweep-")]) == 1, names
        assert not [n for n in kind if ".zip" in n], names  # none of upload_file's own


def test_unknown_column_is_refused_before_anything_runs(tmp_path):
    (tmp_path / "in.csv").write_text("J_1,c\n0.2,0.05\n")
    p = sweep("--input", tmp_path / "in.csv", "--output", tmp_path / "out.csv", check=False)
    assert p.returncode != 0
    assert "unknown column 'J_1'" in p.stderr and "closest variable name is 'J1'" in p.stderr
    assert not os.path.exists(tmp_path / "out.csv.parts") and not os.path.exists(tmp_path / "out.csv")


def test_bad_settings_and_inputs_are_refused_before_anything_runs(tmp_path):
    """Found by an exploratory test: each ran every row in vain, overwrote the
    input, or gave a traceback."""
    (tmp_path / "in.csv").write_text("J1,c\n0.2,0.05\n")
    for args, words in [(["--stop-time", "0"], "--stop-time must be a finite number > 0"),
                        (["--stop-time", "nan"], "--stop-time must be"),
                        (["--tolerance", "-1"], "--tolerance must be")]:
        p = sweep("--input", tmp_path / "in.csv", "--output", tmp_path / "out.csv", *args, check=False)
        assert p.returncode != 0 and words in p.stderr, p.stderr
    p = sweep("--input", tmp_path / "in.csv", "--output", tmp_path / "in.csv", check=False)
    assert p.returncode != 0 and "would overwrite the rows" in p.stderr, p.stderr
    assert (tmp_path / "in.csv").read_text() == "J1,c\n0.2,0.05\n"
    (tmp_path / "empty.csv").write_text("")
    p = sweep("--input", tmp_path / "empty.csv", "--output", tmp_path / "out.csv", check=False)
    assert p.returncode != 0 and "is empty" in p.stderr and "Traceback" not in p.stderr, p.stderr
    (tmp_path / "spec.toml").write_text("[parameters]\nloadCase = { low = 1, high = 3, num = 3 }\n")
    p = sweep("--spec", tmp_path / "spec.toml", "--output", tmp_path / "out.csv", check=False)
    assert p.returncode != 0 and "loadCase is not a real variable" in p.stderr, p.stderr
    p = sweep("--spec", tmp_path / "missing.toml", "--output", tmp_path / "out.csv", check=False)
    assert p.returncode != 0 and "cannot read the spec" in p.stderr and "Traceback" not in p.stderr, p.stderr
    assert not os.path.exists(tmp_path / "out.csv.parts") and not os.path.exists(tmp_path / "out.csv")


def test_a_cluster_without_workers_says_the_sweep_waits(tmp_path):
    """A scheduler with no worker (all stopped, or none started yet): the
    sweep does not sit silent at its last progress line, it says it waits
    for a worker, and how to start one."""
    import select
    (tmp_path / "in.csv").write_text("J1,c\n0.2,0.05\n")
    port = free_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith(HOOK) and k != "PYTHONPATH"}
    scheduler = subprocess.Popen([DASK, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                                 env=env, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    env[HOOK + "WATCH_S"] = "0.5"
    sweep_proc = subprocess.Popen([sys.executable, SWEEP, "--quiet", "--input", str(tmp_path / "in.csv"), "--output",
                                   str(tmp_path / "out.csv"), "--scheduler", f"tcp://127.0.0.1:{port}"],
                                  env=env, stderr=subprocess.PIPE)
    try:
        said, deadline = "", time.monotonic() + 60
        while "no worker is connected" not in said and time.monotonic() < deadline:
            ready, _, _ = select.select([sweep_proc.stderr], [], [], 1.0)
            if ready:  # the pipe's bytes as they come (a text reader would buffer past select)
                said += os.read(sweep_proc.stderr.fileno(), 65536).decode(errors="replace")
            assert sweep_proc.poll() is None or "no worker" in said, said
        time.sleep(0.2)
        said += os.read(sweep_proc.stderr.fileno(), 65536).decode(errors="replace") if \
            select.select([sweep_proc.stderr], [], [], 0)[0] else ""
        assert "the sweep waits for one (start `dask worker tcp://127.0.0.1:" in said, said
    finally:
        for p in (sweep_proc, scheduler):
            p.kill()
            p.wait()


def test_interrupt_kill_and_resume_run_every_row_once(tmp_path):
    n, size = 120, 5
    pd.DataFrame({"id": range(n), "c": np.linspace(0.02, 0.1, n)}).to_csv(tmp_path / "in.csv", index=False)
    out, parts = tmp_path / "out.csv", tmp_path / "out.csv.parts"
    args = [sys.executable, SWEEP, "--quiet", "--input", tmp_path / "in.csv", "--output", out,
            "--workers", "2", "--batch-size", size]

    def phase(name, stop_signal, min_parts):
        """Runs the sweep slowly, stops it by signal once `min_parts` more batches are on disk."""
        logs = tmp_path / name
        logs.mkdir()
        env = {**os.environ, HOOK + "RUN_LOG": str(logs), HOOK + "BATCH_DELAY": "0.25"}
        before = len(list(parts.glob("part-*.parquet"))) if parts.exists() else 0
        p = subprocess.Popen(list(map(str, args)) + (["--resume"] if before else []), env=env,
                             stderr=subprocess.PIPE, text=True)
        deadline = time.time() + 90
        while time.time() < deadline:
            if parts.exists() and len(list(parts.glob("part-*.parquet"))) >= before + min_parts:
                break
            time.sleep(0.05)
        p.send_signal(stop_signal)
        _, err = p.communicate(timeout=60)
        return p.returncode, err, logs

    def on_disk():
        return sorted(int(i) for f in parts.glob("part-*.parquet") for i in pq.read_table(f)["id"].to_pylist())

    code, err, _ = phase("first", signal.SIGINT, 3)
    assert code == 130 and "--resume" in err, err
    assert not out.exists()
    done1 = on_disk()
    assert len(done1) >= 3 * size and len(done1) == len(set(done1))

    code, _, _ = phase("second", signal.SIGKILL, 2)  # a killed driver: no chance to clean up
    assert code == -signal.SIGKILL
    done2 = on_disk()
    assert set(done1) < set(done2)

    logs = tmp_path / "third"
    logs.mkdir()
    p = subprocess.run(list(map(str, args)) + ["--resume"], env={**os.environ, HOOK + "RUN_LOG": str(logs)},
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    ran = sorted(int(x) for f in logs.iterdir() for x in f.read_text().split())
    assert ran == sorted(set(range(n)) - set(done2))  # exactly the missing rows, each once
    result = pd.read_csv(out)
    assert list(result["id"]) == list(range(n)) and (result["status"] == "ok").all()
    assert not parts.exists()
