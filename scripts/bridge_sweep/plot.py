"""The peak over a sweep against the design-code rules, per load case.

Per load case one row of two panels: the histogram of peakSpringTorque over
the rows that ran, beside the range of rule.nen (NEN 6786) and rule.damped;
and the peak over the swept parameter with the largest effect on it (largest
|Spearman rank correlation|), with both rules at the same points. Reads only
the columns it needs from the output file.
"""

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
from scipy import stats

from bridge_sweep.store import file_format
from bridge_sweep.variables import ID, RESULTS, STATUS

LOAD_CASES = {1: "1 opening from closed", 2: "2 accelerating at speed", 3: "3 braking at full speed"}
MAX_POINTS = 20_000  # scatter points drawn per load case (a random subset beyond that)


def _read(path, input_columns):
    cols = [c for c in input_columns if c != ID] + ["peakSpringTorque", "rule.nen", "rule.damped", STATUS]
    if file_format(path, "output") == "csv":
        return pd.read_csv(path, usecols=cols)
    return pq.read_table(path, columns=cols).to_pandas()


def most_influential(frame, candidates):
    best, best_rho = None, 0.0
    for name in candidates:
        x = pd.to_numeric(frame[name], errors="coerce")
        if x.nunique() < 2:
            continue
        rho = stats.spearmanr(x, frame["peakSpringTorque"]).statistic
        if np.isfinite(rho) and abs(rho) >= abs(best_rho):
            best, best_rho = name, rho
    return best, best_rho


def plot(output, fig_path, input_columns, iface):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    frame = _read(output, input_columns)
    frame = frame[frame[STATUS] == "ok"]
    if frame.empty:
        raise SystemExit("sweep: --plot: no row ran ok, nothing to draw")
    default_case = int(iface.settable["loadCase"].start)
    cases = frame["loadCase"].astype(int) if "loadCase" in frame else pd.Series(default_case, index=frame.index)
    swept = [c for c in input_columns if c not in (ID, "loadCase")]
    groups = sorted(cases.unique())
    fig, axes = plt.subplots(len(groups), 2, figsize=(11, 3.4 * len(groups)), squeeze=False)
    unit = iface.all["peakSpringTorque"].unit or "N.m"
    rng = np.random.default_rng(0)
    for row, case in zip(axes, groups):
        f = frame[cases == case]
        peak = f["peakSpringTorque"].to_numpy()
        h, s = row
        rules = (("rule.nen", "tab:red", "NEN 6786"), ("rule.damped", "tab:green", "damped rule"))
        lo = min(peak.min(), *(f[n].min() for n, _, _ in rules))
        hi = max(peak.max(), *(f[n].max() for n, _, _ in rules))
        bins = np.linspace(lo, hi + 1e-9 * max(1.0, abs(hi)), min(60, max(10, len(f) // 20)) + 1)
        h.hist(peak, bins=bins, color="tab:blue", alpha=0.8, label=f"peak ({len(f):,} runs)")
        above = []
        for name, color, label in rules:
            rule = f[name].to_numpy()
            share = 100.0 * np.mean(peak > rule)
            above.append(f"{label} {share:.1f} %")
            if np.ptp(rule) > 1e-9 * max(1.0, abs(rule.max())):  # the rule varies with the swept data
                h.hist(rule, bins=bins, histtype="step", lw=1.8, color=color, label=f"{label} (per run)")
            else:
                h.axvline(rule[0], color=color, lw=2, label=f"{label} {rule[0]:.2f} {unit}")
        h.set_xlabel(f"peak spring torque [{unit}]")
        h.set_ylabel("runs")
        h.set_title(f"load case {LOAD_CASES.get(case, case)}: peak up to {peak.max():.2f} {unit}\n"
                    f"runs whose peak exceeds the rule: {', '.join(above)}", fontsize=10)
        h.legend(fontsize=8)
        name, rho = most_influential(f, swept)
        if name is None:
            s.set_visible(False)
            continue
        pick = f if len(f) <= MAX_POINTS else f.iloc[rng.choice(len(f), MAX_POINTS, replace=False)]
        x = pd.to_numeric(pick[name])
        s.scatter(x, pick["rule.damped"], s=2, color="tab:green", label="damped rule")
        s.scatter(x, pick["rule.nen"], s=2, color="tab:red", label="NEN 6786")
        s.scatter(x, pick["peakSpringTorque"], s=4, color="tab:blue", label="peak")
        var = iface.all[name]
        s.set_xlabel(f"{name} [{var.unit}]" if var.unit else name)
        if var.kind != "Real":  # an enumeration, an integer or a Boolean: ticks at its values, by name
            values = sorted(int(v) for v in pd.unique(x))
            names = dict((value, item) for item, value in var.items)
            s.set_xticks(values, [f"{v} {names[v]}" if v in names else str(v) for v in values])
        s.set_ylabel(f"torque [{unit}]")
        s.set_title(f"against {name}, the largest effect (Spearman rho = {rho:+.2f})",
                    fontsize=10)
        s.legend(fontsize=8, markerscale=3)
    fig.tight_layout()
    fig.savefig(fig_path, dpi=110)
    plt.close(fig)
    return fig_path
