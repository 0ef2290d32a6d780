"""The main job: the three load cases, each in the variants that compare a
bridge's own drive and brake laws with the constant torques of NEN 6786,
simulated through FMPy with the packed FMU, beside the NEN 6786 and
damped-model rules. Prints one table; writes peaks.csv, the figures and a
self-contained report.html.

Without --bridge: the paper's example bridge in every variant the paper
compares, written to out/. With --bridge FILE.toml: that bridge, written to
out/<file stem>/; bad input is one line on stderr and exit code 2, and
nothing is written.

Usage: python scripts/load_cases.py [--bridge FILE] [--fmu PATH] [--out DIR] [--stop-time S] [--no-plots]
(scripts/run_load_cases.sh builds the FMU and calls this.)
"""

import argparse
import csv
import math
import os
import re
import shutil
import sys
import tempfile
import time
from dataclasses import dataclass, field

from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException

import bridge_file
from bridge_file import BridgeFileError

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
DEFAULT_FMU = os.path.join(ROOT, "target", "fmu", "MovableBridgePowertrain.fmu")
DEFAULT_OUT = os.path.join(ROOT, "out")

SIGNALS = ["springTorque", "shaftTorque", "motorTorque", "brakeTorque", "w1", "w2",
           "peakSpringTorque", "peakTime", "brakeHeld"]
CALCULATED = ["epsilon", "omega", "zeta", "motor.wSync", "rule.omega", "rule.zeta", "rule.PhiZeta",
              "rule.nen", "rule.damped"]
LOAD_CASES = {1: "1 opening from closed", 2: "2 accelerating / decelerating", 3: "3 braking at full speed"}
# The same load cases run in the closing direction (direction = 2).
LOAD_CASES_CLOSING = {1: "1 closing from open", 2: "2 accelerating / decelerating, closing",
                      3: "3 braking at full speed, closing"}
# The longest run the job takes: its samples (every 5 ms or finer, at most
# 200 000 a run) are kept in memory for the figures.
MAX_STOP_TIME = 3600.0
# The file in a bridge's own output directory that marks it as one, so that
# a bridge file named like another output (bench_sweep.toml) never replaces it.
BRIDGE_MARK = ".bridge-report"



@dataclass
class Variant:
    load_case: int
    name: str
    start_values: dict
    reference: str = ""     # variant whose dynamic part this one is compared with
    rules_from: str = ""    # variant whose rules this row shows (the decelerating run: see decelerating())
    result: object = None
    calculated: dict = field(default_factory=dict)
    rules: dict = field(default_factory=dict)   # rule.nen and rule.damped this row is compared with
    overloads: list = field(default_factory=list)  # the FMU's logEvents lines of an overloaded motor
    idle_brake: list = field(default_factory=list)  # its line of a brake that never acts (README, Interpretations 6)
    slips: list = field(default_factory=list)       # its first line of a held brake that slips again

    @property
    def load_case_label(self):
        closing = self.start_values.get("direction") == 2
        return (LOAD_CASES_CLOSING if closing else LOAD_CASES)[self.load_case]


def decelerating(m1max, m2):
    """The constant drive torque that decelerates the running bridge with the
    drive's full dynamic torque Ma = M1max - M2: M1 = M2 - Ma. The rules of
    load case 2 (paper Table 2, "accelerating or decelerating") are built on
    Ma of the drive's capacity, so this row shows the accelerating run's rules:
    the FMU computes its own rules from the run's M1, which is below M2 here."""
    return 2 * m2 - m1max


def paper_variants(p):
    """Every variant the paper compares (Figs. 19-22, Tables 5 and 8), plus
    the decelerating run of load case 2, for the parameter set p."""
    acc = "accelerating, constant torque M1"
    v = [
        Variant(1, "constant torque", {"loadCase": 1, "drive": 1}),
        Variant(1, "squirrel-cage motor", {"loadCase": 1, "drive": 2}, "constant torque"),
    ]
    for b1 in (0, -3, -6):
        v.append(Variant(1, f"slip-ring motor b1 = {b1}", {"loadCase": 1, "drive": 3, "motor.b1": float(b1)},
                         "constant torque"))
    v.append(Variant(1, "constant torque, deck on supports", {"loadCase": 1, "drive": 1, "preloaded": False},
                     "constant torque"))
    v.append(Variant(2, acc, {"loadCase": 2, "drive": 1}))
    v.append(Variant(2, "decelerating, constant torque 2 M2 - M1",
                     {"loadCase": 2, "drive": 1, "M1": decelerating(p["M1"], p["M2"])}, rules_from=acc))
    v.append(Variant(3, "constant brake", {"loadCase": 3, "brake.law": 1}))
    for c in (0.05, 0.1, 1.0, 10.0):
        v.append(Variant(3, f"smoothed brake c1 = c2 = {c:g}",
                         {"loadCase": 3, "brake.law": 2, "brake.c1": c, "brake.c2": c}, "constant brake"))
    return v


def bridge_variants(given, p):
    """The variants for one engineer's bridge: its own drive law and, for
    comparison, the constant torque NEN 6786 assumes (the drive's maximum
    M1max); accelerating and decelerating with M1max; its own brake law and
    the constant brake. The file's data goes into every run."""
    drive = p["drive"]
    m1max = bridge_file.m1max(p)
    deck = ", deck on supports" if not p["preloaded"] else ""
    constant = f"constant torque {m1max:g} N.m{deck}"
    own = {1: constant,
           2: f"squirrel-cage motor{deck}",
           3: f"slip-ring motor b1 = {p['motor.b1']:g}{deck}"}[drive]

    def run(case, name, changes=None, **kw):
        return Variant(case, name, dict(given, loadCase=case, **(changes or {})), **kw)

    v = [run(1, own, reference=constant if drive != 1 else "")]
    if drive != 1:
        v.append(run(1, constant, {"drive": 1, "M1": m1max}))
    acc = f"accelerating, constant torque {m1max:g} N.m"
    m1_dec = decelerating(m1max, p["M2"])
    v.append(run(2, acc, {"drive": 1, "M1": m1max}))
    v.append(run(2, f"decelerating, constant torque {m1_dec:g} N.m", {"drive": 1, "M1": m1_dec}, rules_from=acc))
    if p["brake.law"] == 2:
        v.append(run(3, f"smoothed brake c1 = {p['brake.c1']:g}, c2 = {p['brake.c2']:g}", reference="constant brake"))
    v.append(run(3, "constant brake", {"brake.law": 1}))
    return v


# The FMU's logEvents lines of a squirrel-cage motor that leaves the stable
# part of its curve (README, Interpretations 12): at most one of each a run.
OVERLOAD = re.compile(r"motor (pulls out|overhauled|driven backwards) at t = ")
# Its emergency-stop line when the smoothed brake, above its pulse's window,
# gives no torque and nothing slows J1 (Interpretations 6).
IDLE_BRAKE = re.compile(r"emergency stop at t = .*(: the brake acts only once the speed falls below that edge"
                        r"|it gives no sliding torque)")
# Its line of a held brake that lets go again: the torque on J1 exceeds its holding capacity.
BRAKE_SLIPS = re.compile(r"brake slips at t = ")


class Refused(Exception):
    """The FMU refused a run, or stopped it short (`stopped`); the message is
    the FMU's own, from its logger."""

    def __init__(self, message, stopped=False):
        super().__init__(message)
        self.stopped = stopped


# What a bridge's report directory holds (the mark came later: a report
# written before it holds these files only, and is a report too).
REPORT_FILES = {BRIDGE_MARK, "peaks.csv", "report.html", "characteristics.png", "loadcase1.png", "loadcase2.png",
                "loadcase3.png"}


def is_bridge_report(path):
    """Whether `path` is a bridge file's report directory, which the next run
    of that file may replace."""
    if not os.path.isdir(path) or os.path.islink(path):
        return False
    names = set(os.listdir(path))
    return BRIDGE_MARK in names or names <= REPORT_FILES


def simulate(unzipdir, md, variant, stop_time, output_interval):
    """One run through FMPy, exactly as a user would; returns the result,
    the calculated parameters (read back from the FMU itself) and the FMU's
    logEvents lines of an overloaded motor (docs/model.md §3)."""
    calculated = {}
    errors = []
    overloads, idle_brake, slips = [], [], []
    vrs = {v.name: v.valueReference for v in md.modelVariables}

    def grab_calculated(t, recorder):
        if not calculated:
            values = recorder.fmu.getReal([vrs[n] for n in CALCULATED])
            calculated.update(zip(CALCULATED, values))
        return True

    def logger(component, instance, status, category, message):
        text = message.decode("utf-8", "replace")
        if status >= 2:  # fmi2Discard, fmi2Error, fmi2Fatal: why a run stopped
            errors.append(text)
        elif category == b"logEvents" and OVERLOAD.match(text):
            overloads.append(text)
        elif category == b"logEvents" and IDLE_BRAKE.match(text):
            idle_brake.append(text)
        elif category == b"logEvents" and BRAKE_SLIPS.match(text) and not slips:
            slips.append(text)

    try:
        # debug_logging switches the FMU's logEvents on (a few lines a run).
        result = simulate_fmu(unzipdir, model_description=md, start_values=variant.start_values,
                              stop_time=stop_time, output_interval=output_interval, logger=logger,
                              debug_logging=True, output=SIGNALS, step_finished=grab_calculated, validate=False)
    except FMICallException as e:
        raise Refused(errors[0] if errors else str(e)) from None
    # FMPy ends a run quietly where a step is discarded: a run that did not
    # reach its end is no result.
    reached = float(result["time"][-1]) if len(result) else 0.0
    if errors or not calculated or reached < stop_time * (1 - 1e-9):
        why = errors[-1] if errors else "no step was taken"
        raise Refused(f"the run stopped at t = {reached:g} s of {stop_time:g} s: {why}", stopped=True)
    return result, calculated, overloads, idle_brake, slips


def dynamic_reduction(peak, ref_peak, m2):
    """1 - (peak - M2) / (ref - M2): how much of the dynamic part the law removes."""
    if ref_peak is None or ref_peak - m2 == 0:
        return None
    return 1.0 - (peak - m2) / (ref_peak - m2)


def excess(rule, peak):
    """By how much a rule exceeds the simulated peak, relative to the peak."""
    return (rule - peak) / peak if peak else None


def table_rows(vs, m2):
    by_name = {v.name: v for v in vs}
    rows = []
    for v in vs:
        peak = float(v.result["peakSpringTorque"][-1])
        ref = by_name[v.reference] if v.reference else None
        ref_peak = float(ref.result["peakSpringTorque"][-1]) if ref else None
        rules = v.rules
        rows.append({
            "load case": v.load_case_label,
            "variant": v.name,
            "peak spring torque [N.m]": peak,
            "time of peak [s]": float(v.result["peakTime"][-1]),
            "NEN 6786 [N.m]": rules["rule.nen"],
            "damped rule [N.m]": rules["rule.damped"],
            "NEN 6786 exceeds peak by": excess(rules["rule.nen"], peak),
            "damped rule exceeds peak by": excess(rules["rule.damped"], peak),
            # A brake that never acts removes nothing: no reduction to show.
            "reduction of dynamic part": None if v.idle_brake else dynamic_reduction(peak, ref_peak, m2),
            "compared with": v.reference,
        })
    return rows


def run(fmu=DEFAULT_FMU, out=DEFAULT_OUT, stop_time=10.0, output_interval=0.005, plots=True, log=print,
        bridge=None):
    """Runs the job. `bridge` is the path of a bridge file, or None for the
    paper's data. Raises BridgeFileError for bad input before anything is
    written. Returns the table rows and the variants."""
    fmu = os.path.abspath(fmu)
    if not (math.isfinite(stop_time) and 0 < stop_time <= MAX_STOP_TIME):
        raise BridgeFileError(f"--stop-time {stop_time:g} must be > 0 and at most {MAX_STOP_TIME:g} s "
                              f"(the job keeps every 5 ms sample for its figures)")
    if not os.path.exists(fmu):
        raise SystemExit(f"no FMU at {fmu}: build it with `cargo build -p packaging --release`")
    md = read_model_description(fmu)
    given = bridge_file.read(bridge, md) if bridge else {}
    p = bridge_file.effective(given, md)
    vs = bridge_variants(given, p) if bridge else paper_variants(p)
    if bridge:
        out = os.path.join(out, os.path.splitext(os.path.basename(bridge))[0])
        if os.path.lexists(out) and not is_bridge_report(out):
            raise BridgeFileError(f"{os.path.relpath(out)} exists and is not a bridge file's report: "
                                  f"rename the bridge file, or move that {'directory' if os.path.isdir(out) else 'file'} away")

    # Samples every 5 ms, or 40 a period of a stiffer bridge's oscillation,
    # and at most 200 000 a run.
    # (Data the FMU will refuse may have no period: it says why, below.)
    period = bridge_file.period(p)
    if period is not None:
        output_interval = min(output_interval, period / 40)
    output_interval = max(output_interval, stop_time / 200_000)
    unzipdir = extract(fmu, tempfile.mkdtemp(prefix="bridge_fmu_"))
    t_all = time.perf_counter()
    try:
        for i, v in enumerate(vs, 1):
            t0 = time.perf_counter()
            try:
                v.result, v.calculated, v.overloads, v.idle_brake, v.slips = simulate(unzipdir, md, v, stop_time,
                                                                                      output_interval)
            except Refused as e:
                where = os.path.basename(bridge) if bridge else "the default data"
                what = "no result" if e.stopped else "the FMU refuses the data"
                raise BridgeFileError(f"{where}: {what} ({v.load_case_label}, {v.name}): {e}") from None
            log(f"[{i:2d}/{len(vs)}] {v.load_case_label:29s} {v.name:42s} peak "
                f"{v.result['peakSpringTorque'][-1]:7.3f} N.m  ({1e3 * (time.perf_counter() - t0):5.1f} ms)")
    finally:
        shutil.rmtree(unzipdir, ignore_errors=True)
    elapsed = time.perf_counter() - t_all
    by_name = {v.name: v for v in vs}
    for v in vs:
        v.rules = (by_name[v.rules_from] if v.rules_from else v).calculated

    rows = table_rows(vs, p["M2"])
    log("")
    log(format_table(rows))
    notes = [f"note: load case {v.load_case_label}, {v.name}: {line}" for v in vs for line in v.overloads + v.idle_brake]
    notes += [f"note: load case {v.load_case_label}, {v.name}: {line}: the torque on the held J1 exceeds the "
              f"brake's holding capacity, and J1 moves again" for v in vs for line in v.slips]
    weak = bridge_file.weak_drive(p)
    if weak:
        notes.insert(0, f"note: {weak}")
    if notes:
        log("")
        for line in notes:
            log(line)
    log(f"\n{len(vs)} runs in {elapsed:.2f} s")
    written = write_outputs(out, rows, vs, md, p, given, bridge, stop_time, plots, whole_dir=bool(bridge))
    shown = [os.path.relpath(x) if not os.path.relpath(x).startswith("..") else os.path.abspath(x) for x in written]
    log("written: " + ", ".join(shown))
    return rows, vs


def write_outputs(out, rows, vs, md, p, given, bridge, stop_time, plots, whole_dir):
    """Writes everything into a staging directory first and moves it into
    place only when all of it is there, so that out/ never holds a
    half-written result. whole_dir: out is the bridge's own directory and is
    replaced as a whole; otherwise the files replace their namesakes in out
    (which also holds the benchmarks' files)."""
    import report
    parent = os.path.dirname(os.path.abspath(out))
    os.makedirs(parent, exist_ok=True)
    stage = tempfile.mkdtemp(prefix=f".{os.path.basename(out)}.partial-", dir=parent)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(stage, 0o777 & ~umask)  # mkdtemp's 0700 would become the bridge directory's mode
    try:
        write_csv(rows, os.path.join(stage, "peaks.csv"))
        figures = []
        if plots:
            import figures as fig
            figures = fig.make_plots(vs, p, stage, stop_time)
        report.write(os.path.join(stage, "report.html"), rows, vs, md, p, given, bridge, figures, stop_time)
        names = sorted(os.listdir(stage))
        if whole_dir:
            with open(os.path.join(stage, BRIDGE_MARK), "w") as f:
                f.write("This directory is a bridge file's report (scripts/load_cases.py --bridge): "
                        "the next run of that file replaces it as a whole.\n")
        if whole_dir:
            old = None
            if os.path.exists(out):
                old = tempfile.mkdtemp(prefix=f".{os.path.basename(out)}.old-", dir=parent)
                os.replace(out, os.path.join(old, "d"))
            os.replace(stage, out)
            if old:
                shutil.rmtree(old, ignore_errors=True)
        else:
            os.makedirs(out, exist_ok=True)
            for n in names:
                os.replace(os.path.join(stage, n), os.path.join(out, n))
        return [os.path.join(out, n) for n in names]
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def write_csv(rows, path):
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if x is None else (f"{x:.6g}" if isinstance(x, float) else x)) for k, x in r.items()})


def format_table(rows):
    # Columns as wide as their longest entry (the paper's: 29 and 42).
    lc = max([29] + [len(r["load case"]) for r in rows])
    vw = max([42] + [len(r["variant"]) for r in rows])
    head = (f"{'load case':{lc}s} {'variant':{vw}s} {'peak':>8s} {'t_peak':>7s} {'NEN6786':>8s} {'damped':>8s} "
            f"{'dyn. red.':>9s}")
    lines = [head, f"{'':{lc}s} {'':{vw}s} {'[N.m]':>8s} {'[s]':>7s} {'[N.m]':>8s} {'[N.m]':>8s} {'':>9s}",
             "-" * len(head)]
    for r in rows:
        red = r["reduction of dynamic part"]
        lines.append(f"{r['load case']:{lc}s} {r['variant']:{vw}s} {r['peak spring torque [N.m]']:8.3f} "
                     f"{r['time of peak [s]']:7.3f} {r['NEN 6786 [N.m]']:8.3f} {r['damped rule [N.m]']:8.3f} "
                     f"{'' if red is None else f'{100 * red:8.1f}%':>9s}")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bridge", metavar="FILE.toml", help="a bridge file: TOML, keys = the FMU's parameter names")
    ap.add_argument("--fmu", default=DEFAULT_FMU)
    ap.add_argument("--out", default=DEFAULT_OUT)
    ap.add_argument("--stop-time", type=float, default=10.0)
    ap.add_argument("--no-plots", action="store_true")
    a = ap.parse_args(argv)
    try:
        run(a.fmu, a.out, a.stop_time, plots=not a.no_plots, bridge=a.bridge)
    except BridgeFileError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
