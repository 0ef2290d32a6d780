"""The main job: the three load cases of the paper, in every variant it
compares, simulated through FMPy with the packed FMU, beside the NEN 6786
and damped-model rules. Prints one table, writes out/peaks.csv and figures.

Usage: python scripts/load_cases.py [--fmu PATH] [--out DIR] [--stop-time S] [--no-plots]
(scripts/run_load_cases.sh builds the FMU and calls this.)
"""

import argparse
import csv
import math
import os
import shutil
import sys
import tempfile
import time
from dataclasses import dataclass, field

import numpy as np
from fmpy import extract, read_model_description, simulate_fmu

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_FMU = os.path.join(HERE, "..", "target", "fmu", "MovableBridgePowertrain.fmu")

SIGNALS = ["springTorque", "shaftTorque", "motorTorque", "brakeTorque", "w1", "w2",
           "peakSpringTorque", "peakTime"]
CALCULATED = ["epsilon", "omega", "zeta", "rule.zeta", "rule.PhiZeta", "rule.nen", "rule.damped"]


@dataclass
class Variant:
    load_case: str          # as printed
    name: str
    start_values: dict
    reference: str = ""     # variant whose dynamic part this one is compared with
    result: object = None
    calculated: dict = field(default_factory=dict)


def variants():
    """Every variant the paper compares (Figs. 19-22, Tables 5 and 8), default data."""
    open_, acc, brake = "1 opening from closed", "2 accelerating", "3 braking at full speed"
    v = [
        Variant(open_, "constant torque", {"loadCase": 1, "drive": 1}),
        Variant(open_, "squirrel-cage motor", {"loadCase": 1, "drive": 2}, "constant torque"),
    ]
    for b1 in (0, -3, -6):
        v.append(Variant(open_, f"slip-ring motor b1 = {b1}", {"loadCase": 1, "drive": 3, "motor.b1": float(b1)},
                         "constant torque"))
    v.append(Variant(open_, "constant torque, deck on supports", {"loadCase": 1, "drive": 1, "preloaded": False},
                     "constant torque"))
    v.append(Variant(acc, "constant torque at nominal speed", {"loadCase": 2, "drive": 1}))
    v.append(Variant(brake, "constant brake", {"loadCase": 3, "brake.law": 1}))
    for c in (0.05, 0.1, 1.0, 10.0):
        v.append(Variant(brake, f"smoothed brake c1 = c2 = {c:g}",
                         {"loadCase": 3, "brake.law": 2, "brake.c1": c, "brake.c2": c}, "constant brake"))
    return v


def simulate(unzipdir, md, variant, stop_time, output_interval):
    """One run through FMPy, exactly as a user would; returns the result and
    the calculated parameters (read back from the FMU itself)."""
    calculated = {}

    def grab_calculated(t, recorder):
        if not calculated:
            fmu = recorder.fmu
            for name in CALCULATED:
                vr = recorder.modelDescription and next(
                    v.valueReference for v in recorder.modelDescription.modelVariables if v.name == name)
                calculated[name] = fmu.getReal([vr])[0]
        return True

    result = simulate_fmu(unzipdir, model_description=md, start_values=variant.start_values,
                          stop_time=stop_time, output_interval=output_interval,
                          output=SIGNALS, step_finished=grab_calculated, validate=False)
    return result, calculated


def dynamic_reduction(peak, ref_peak, m2):
    """1 - (peak - M2) / (ref - M2): how much of the dynamic part the law removes."""
    if ref_peak is None or ref_peak - m2 == 0:
        return None
    return 1.0 - (peak - m2) / (ref_peak - m2)


def run(fmu=DEFAULT_FMU, out=os.path.join(HERE, "..", "out"), stop_time=10.0, output_interval=0.005,
        plots=True, log=print):
    fmu = os.path.abspath(fmu)
    if not os.path.exists(fmu):
        sys.exit(f"no FMU at {fmu}: build it with `cargo build -p packaging --release`")
    os.makedirs(out, exist_ok=True)
    md = read_model_description(fmu)
    m2 = float(next(v.start for v in md.modelVariables if v.name == "M2"))
    unzipdir = extract(fmu, tempfile.mkdtemp(prefix="bridge_fmu_"))
    vs = variants()
    t_all = time.perf_counter()
    try:
        for i, v in enumerate(vs, 1):
            t0 = time.perf_counter()
            v.result, v.calculated = simulate(unzipdir, md, v, stop_time, output_interval)
            log(f"[{i:2d}/{len(vs)}] {v.load_case:24s} {v.name:38s} peak {v.result['peakSpringTorque'][-1]:7.3f} N.m"
                f"  ({1e3 * (time.perf_counter() - t0):5.1f} ms)")
    finally:
        shutil.rmtree(unzipdir, ignore_errors=True)

    by_name = {v.name: v for v in vs}
    rows = []
    for v in vs:
        peak = float(v.result["peakSpringTorque"][-1])
        ref = by_name[v.reference] if v.reference else None
        ref_peak = float(ref.result["peakSpringTorque"][-1]) if ref else None
        rows.append({
            "load case": v.load_case,
            "variant": v.name,
            "peak spring torque [N.m]": peak,
            "time of peak [s]": float(v.result["peakTime"][-1]),
            "NEN 6786 [N.m]": v.calculated["rule.nen"],
            "damped rule [N.m]": v.calculated["rule.damped"],
            "reduction of dynamic part": dynamic_reduction(peak, ref_peak, m2),
            "compared with": v.reference,
        })
    write_csv(rows, os.path.join(out, "peaks.csv"))
    log("")
    log(format_table(rows))
    log(f"\n{len(vs)} runs in {time.perf_counter() - t_all:.2f} s; table in {os.path.relpath(os.path.join(out, 'peaks.csv'))}")
    if plots:
        written = make_plots(vs, out, md)
        log("figures: " + ", ".join(os.path.relpath(p) for p in written))
    return rows, vs


def write_csv(rows, path):
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if x is None else (f"{x:.6g}" if isinstance(x, float) else x)) for k, x in r.items()})


def format_table(rows):
    head = f"{'load case':24s} {'variant':38s} {'peak':>8s} {'t_peak':>7s} {'NEN6786':>8s} {'damped':>8s} {'dyn. red.':>9s}"
    lines = [head, f"{'':24s} {'':38s} {'[N.m]':>8s} {'[s]':>7s} {'[N.m]':>8s} {'[N.m]':>8s} {'':>9s}", "-" * len(head)]
    for r in rows:
        red = r["reduction of dynamic part"]
        lines.append(f"{r['load case']:24s} {r['variant']:38s} {r['peak spring torque [N.m]']:8.3f} "
                     f"{r['time of peak [s]']:7.3f} {r['NEN 6786 [N.m]']:8.3f} {r['damped rule [N.m]']:8.3f} "
                     f"{'' if red is None else f'{100 * red:8.1f}%':>9s}")
    return "\n".join(lines)


# --- The laws of MODEL.md §3-4, written again independently in Python: they
# draw the characteristics, and the tests check the FMU's trajectories on them.

def squirrel_cage(s, mst, mbd, sb):
    a1 = (mst * (1 + sb ** 2) - 2 * mbd * sb) / (mbd - mst)
    b = mst * (1 + a1 + sb ** 2)
    return b * s / (s ** 2 + a1 * s + sb ** 2)


def tri(x):
    f = np.floor(x)
    frac = x - f
    return np.where(np.mod(f, 2) == 0, frac, 1 - frac)


def slip_ring(u, mst, mbd, sb, b0, b1):
    u = np.asarray(u, dtype=float)
    saw = mbd + b1 * tri(b0 * np.maximum(u, 0.0))
    return np.where(u <= 1 - sb, saw, squirrel_cage(1 - u, mst, mbd, sb))


def brake_pulse(v, c1, c2, wn):
    return 2 / math.pi * np.arctan(c1 * v) - 2 / math.pi * np.arctan(c2 * (v - wn)) - 1


def make_plots(vs, out, md):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    start = {v.name: v.start for v in md.modelVariables}
    f = lambda n: float(start[n])
    mst, mbd, sb, sn, b0, wn = f("motor.Mst"), f("motor.Mbd"), f("motor.sb"), f("motor.sn"), f("motor.b0"), f("wn")
    m1, mmax = f("M1"), f("brake.Mmax")
    wsync = wn / (1 - sn)
    written = []

    # Characteristics (paper Figs. 18 and 21a), with the FMU's own trajectories on them.
    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4.5))
    w = np.linspace(0, wsync, 800)
    a.plot(w, np.full_like(w, m1), "--", label="constant torque M1")
    a.plot(w, squirrel_cage(1 - w / wsync, mst, mbd, sb), label="squirrel cage")
    for b1 in (0, -3, -6):
        a.plot(w, slip_ring(w / wsync, mst, mbd, sb, b0, b1), ":", label=f"slip ring b1 = {b1}")
    for v in vs:
        if v.start_values.get("drive") in (2, 3) and v.start_values.get("loadCase") == 1:
            a.plot(v.result["w1"], v.result["motorTorque"], ".", ms=2, color="k", alpha=0.4)
    a.plot([], [], ".", color="k", label="FMU trajectories")
    a.set(xlabel="motor speed w1 [rad/s]", ylabel="motor torque Md [N.m]", title="Motor torque-speed laws")
    a.legend(fontsize=8); a.grid(alpha=0.3)
    vv = np.linspace(0, wn * 1.05, 800)
    for c in (0.05, 0.1, 1.0, 10.0):
        bp = brake_pulse(vv, c, c, wn)
        bmax = brake_pulse(np.linspace(0, wn, 20001), c, c, wn).max()
        b.plot(vv, mmax * np.maximum(0, bp) / bmax, label=f"smoothed c1 = c2 = {c:g}")
    b.plot(vv, np.full_like(vv, mmax), "--", label="constant Mmax")
    b.set(xlabel="sliding speed |w1| [rad/s]", ylabel="brake torque Mb [N.m]", title="Brake torque-speed laws (normalised)")
    b.legend(fontsize=8); b.grid(alpha=0.3)
    fig.tight_layout()
    path = os.path.join(out, "characteristics.png"); fig.savefig(path, dpi=110); plt.close(fig); written.append(path)

    # Torque-time and speed-time per load case (paper Figs. 19, 20, 21b, 22).
    groups = {}
    for v in vs:
        groups.setdefault(v.load_case, []).append(v)
    for case, members in groups.items():
        fig, (a, b, c) = plt.subplots(1, 3, figsize=(16, 4.8))
        for v in members:
            r = v.result
            line, = a.plot(r["time"], r["springTorque"], label=v.name)
            drive = "brakeTorque" if v.start_values["loadCase"] == 3 else "motorTorque"
            b.plot(r["time"], r[drive], color=line.get_color())
            c.plot(r["time"], r["w1"], color=line.get_color())
            a.plot(r["peakTime"][-1], r["peakSpringTorque"][-1] * np.sign(np.interp(r["peakTime"][-1], r["time"], r["springTorque"])),
                   "o", color=line.get_color(), ms=5)
        # One line per distinct level: the rules depend on the variant (M1max).
        for nen in sorted({round(v.calculated["rule.nen"], 9) for v in members}):
            a.axhline(nen, color="r", ls="--", lw=1.2, label=f"NEN 6786 rule {nen:.2f} N.m")
        for damped in sorted({round(v.calculated["rule.damped"], 9) for v in members}):
            a.axhline(damped, color="g", ls="-.", lw=1.2, label=f"damped rule {damped:.2f} N.m")
        a.set(xlabel="time [s]", ylabel="spring torque Mk [N.m]", title=f"Load case {case}")
        a.legend(fontsize=7); a.grid(alpha=0.3)
        b.set(xlabel="time [s]", ylabel=("brake" if members[0].start_values["loadCase"] == 3 else "motor") + " torque [N.m]")
        b.grid(alpha=0.3)
        c.set(xlabel="time [s]", ylabel="motor speed w1 [rad/s]"); c.grid(alpha=0.3)
        fig.tight_layout()
        path = os.path.join(out, f"loadcase{members[0].start_values['loadCase']}.png")
        fig.savefig(path, dpi=110); plt.close(fig); written.append(path)
    return written


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fmu", default=DEFAULT_FMU)
    ap.add_argument("--out", default=os.path.join(HERE, "..", "out"))
    ap.add_argument("--stop-time", type=float, default=10.0)
    ap.add_argument("--no-plots", action="store_true")
    a = ap.parse_args()
    run(a.fmu, a.out, a.stop_time, plots=not a.no_plots)


if __name__ == "__main__":
    main()
