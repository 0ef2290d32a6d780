"""The figures of the main job: the torque-speed laws with the FMU's own
trajectories on them, and per load case the spring torque, the drive or
brake torque and the motor speed against time, beside the design rules.

Drawn for a reader who looks once: the rules in black and grey (never a
variant's colour), every peak dot labelled with its value, variants that
coincide drawn so that both stay visible, and the legend outside the plots.
"""

import math
import os

import numpy as np

import bridge_file

# Variant colours: no red or green, so that nothing reads as a pass/fail mark,
# and none of them black or grey, which are the rules'.
COLOURS = ["#1f77b4", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22"]
NEN_STYLE = dict(color="black", ls="--", lw=1.3)
DAMPED_STYLE = dict(color="0.45", ls="-.", lw=1.3)


# --- The laws of docs/model.md §3-4, written again independently in Python:
# they draw the characteristics, and the tests check the FMU's trajectories
# on them.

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


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _save(fig, out, name, written):
    path = os.path.join(out, name)
    fig.savefig(path, dpi=100)
    _pyplot().close(fig)
    written.append(path)


def characteristics(vs, p, out, written):
    """Paper Figs. 18 and 21a, for this bridge's motor and brake data."""
    plt = _pyplot()
    mst, mbd, sb, sn, b0, wn = (p[n] for n in ("motor.Mst", "motor.Mbd", "motor.sb", "motor.sn", "motor.b0", "wn"))
    m1, mmax = p["M1"], p["brake.Mmax"]
    wsync = wn / (1 - sn)
    w_breakdown = (1 - sb) * wsync
    fig, (a, b) = plt.subplots(1, 2, figsize=(13, 5.2))

    # The FMU's samples first and faint, so that the laws stay readable on top.
    for v in vs:
        if v.load_case == 1 and v.start_values.get("drive", p["drive"]) in (2, 3):
            a.plot(v.result["w1"], v.result["motorTorque"], ".", ms=3, color="0.75", zorder=1)
    a.plot([], [], ".", ms=6, color="0.75", label="FMU trajectories (samples)")
    w = np.linspace(0, wsync * 1.12, 1600)
    a.plot(w, np.full_like(w, m1), color="black", ls="--", lw=1.2, label=f"constant torque M1 = {m1:g} N.m", zorder=3)
    a.plot(w, squirrel_cage(1 - w / wsync, mst, mbd, sb), color=COLOURS[0], lw=1.8, label="squirrel cage", zorder=3)
    b1s = sorted({0.0, -3.0, -6.0, p["motor.b1"]}, reverse=True)
    for i, b1 in enumerate(b1s):
        a.plot(w, slip_ring(w / wsync, mst, mbd, sb, b0, b1), color=COLOURS[1 + i], lw=1.2,
               label=f"slip ring b1 = {b1:g} N.m", zorder=3)
    top = max(mbd, m1) * 1.25
    for x, text, ha in [(w_breakdown, "breakdown\n(1 - sb) wSync", "center"), (wn, "nominal\nwn", "right"),
                        (wsync, "synchronous\nwSync", "left")]:
        a.axvline(x, color="0.6", lw=0.8, zorder=2)
        a.text(x, top * 0.97, f"{text}\n{x:.1f} rad/s", ha=ha, va="top", fontsize=8,
               bbox=dict(fc="white", ec="none", alpha=0.85, pad=1))
    a.annotate("at u = 1 - sb the last rotor resistor is cut out:\n"
               "the slip-ring torque jumps from its saw-tooth\nonto the natural (squirrel-cage) curve",
               xy=(w_breakdown, squirrel_cage(sb, mst, mbd, sb) * 0.97), xytext=(0.03 * wsync, 0.18 * top),
               fontsize=8, arrowprops=dict(arrowstyle="->", color="0.3"))
    a.set(xlabel="motor speed w1 [rad/s]", ylabel="motor torque Md [N.m]", title="Motor torque-speed laws",
          ylim=(0, top), xlim=(0, wsync * 1.12))
    a.grid(alpha=0.3)
    a.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=3, frameon=False)

    vv = np.linspace(0, wn * 1.05, 800)

    def pulse_torque(c1, c2, normalize=True):
        """Mb over vv by docs/model.md §4, clipped at 0 and, normalised, scaled to Mmax at its top."""
        bp = np.maximum(0, brake_pulse(vv, c1, c2, wn))
        if not normalize:
            return mmax * bp
        bmax = brake_pulse(np.linspace(0, wn, 20001), c1, c2, wn).max()
        return mmax * bp / bmax if bmax > 0 else 0 * vv

    c1, c2 = p["brake.c1"], p["brake.c2"]
    own_is_paper_like = c1 == c2 and p["brake.normalize"]
    for i, c in enumerate(sorted({0.05, 0.1, 1.0, 10.0} | ({c1} if own_is_paper_like else set()))):
        b.plot(vv, pulse_torque(c, c), color=COLOURS[i], label=f"smoothed c1 = c2 = {c:g} s/rad")
    if not own_is_paper_like:  # this bridge's own pulse, which none of the curves above is
        scaled = "" if p["brake.normalize"] else ", not normalised"
        b.plot(vv, pulse_torque(c1, c2, p["brake.normalize"]), color="black", lw=1.8,
               label=f"this bridge: c1 = {c1:g}, c2 = {c2:g} s/rad{scaled}")
    b.plot(vv, np.full_like(vv, mmax), color="black", ls="--", lw=1.2, label=f"constant Mmax = {mmax:g} N.m")
    b.axvline(wn, color="0.6", lw=0.8)
    b.text(wn, mmax * 1.22, f"wn\n{wn:g} rad/s", ha="right", va="top", fontsize=8)
    b.set(xlabel="sliding speed |w1| [rad/s]", ylabel="brake torque Mb [N.m]",
          title="Brake torque-speed laws (normalised to Mmax)", ylim=(0, mmax * 1.25))
    b.grid(alpha=0.3)
    b.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2, frameon=False)
    fig.tight_layout()
    _save(fig, out, "characteristics.png", written)


def _window(members, stop, p):
    """The time window that holds every peak with room after it, and at
    least three periods of the drive line's oscillation (3 s at most, as
    for the paper's bridge, whose period is 1.05 s): a stiff bridge swings
    in hundredths of a second. Rounded up to half a second, or below a
    second to 1, 2 or 5 of its decade."""
    latest = max(float(v.result["peakTime"][-1]) for v in members)
    period = bridge_file.period(p) or 1.0
    want = max(min(3.0, 3 * period), 1.6 * latest)
    if want >= 1.0:
        return min(stop, math.ceil(2 * want) / 2)
    decade = 10 ** math.floor(math.log10(want))
    return min(stop, next(m * decade for m in (1, 2, 5, 10) if m * decade >= want * (1 - 1e-12)))


def _same(r, q):
    """Two runs whose spring torques a reader cannot tell apart (within 1.5 %
    of their scale, about a line's width) up to and a little past both peaks,
    where they matter."""
    a, b = np.asarray(r["springTorque"]), np.asarray(q["springTorque"])
    if a.shape != b.shape:
        return False
    t_late = 1.2 * max(float(r["peakTime"][-1]), float(q["peakTime"][-1])) + 0.1
    n = int(np.searchsorted(r["time"], t_late)) + 1
    return float(np.max(np.abs(a[:n] - b[:n]))) <= 0.015 * max(1.0, float(np.max(np.abs(a[:n]))))


def _label_peaks(ax, dots, t_end, span):
    """Each peak dot gets its value; labels of dots close to each other are
    stacked instead of printed over one another, and coinciding dots share one."""
    placed = []
    for t, mk, colour in dots:
        if any(abs(t - t0) < 1e-3 and abs(mk - m0) < 1e-3 for t0, m0, _ in placed):
            continue
        # Stacked to the right of the labels already near it, by their widths
        # (about 5.5 points a character at this size).
        shift = sum(5.5 * len(f"{abs(m0):.2f}") + 6 for t0, m0, _ in placed
                    if abs(t - t0) < 0.12 * t_end and abs(mk - m0) < 0.12 * span)
        near = shift > 0
        up = mk >= 0
        placed.append((t, mk, colour))
        ax.annotate(f"{abs(mk):.2f}", (t, mk), xytext=(5 + shift, 7 if up else -13),
                    textcoords="offset points", fontsize=8, color=colour, fontweight="bold", zorder=6,
                    bbox=dict(fc="white", ec="none", alpha=0.85, pad=0.6),
                    arrowprops=dict(arrowstyle="-", color=colour, lw=0.6) if near else None)


def load_case(case, members, p, out, written, stop):
    """Paper Figs. 19, 20, 21b, 22 for one load case."""
    plt = _pyplot()
    fig, (a, b, c) = plt.subplots(1, 3, figsize=(16, 5.4))
    braking = case == 3
    t_end = _window(members, stop, p)
    dots = []
    lowest = 0.0
    n_dashed = 0
    for i, v in enumerate(members):
        r = v.result
        colour = COLOURS[i % len(COLOURS)]
        # A variant that lies on an earlier one is drawn dashed on top of a
        # wide pale band, so that both stay visible.
        under = any(_same(r, m.result) for m in members[:i])
        dashes = [(0, (4, 3)), (0, (1, 1.5)), (0, (7, 2, 1, 2))]
        style = dict(lw=1.4, ls=dashes[n_dashed % len(dashes)]) if under else dict(lw=1.4)
        n_dashed += under
        if not under and any(_same(r, m.result) for m in members[i + 1:]):
            style = dict(lw=5, alpha=0.35)
        t_peak = float(r["peakTime"][-1])
        label = f"{v.name}: peak {float(r['peakSpringTorque'][-1]):.2f} N.m at {t_peak:.2f} s"
        if under:
            label += " (dashed: on the curve of " + next(m.name for m in members[:i]
                                                          if _same(r, m.result)) + ")"
        a.plot(r["time"], r["springTorque"], color=colour, label=label, **style)
        b.plot(r["time"], r["brakeTorque" if braking else "motorTorque"], color=colour, **style)
        c.plot(r["time"], r["w1"], color=colour, **style)
        mk_peak = float(r["peakSpringTorque"][-1]) * np.sign(np.interp(t_peak, r["time"], r["springTorque"]) or 1.0)
        a.plot(t_peak, mk_peak, "o", color=colour, ms=8 if style.get("alpha") else 5, zorder=5,
               mfc="none" if style.get("alpha") else colour)
        dots.append((t_peak, mk_peak, colour))
        lowest = min(lowest, float(np.min(r["springTorque"])))
        if braking and np.any(r["brakeHeld"]):
            t_hold = float(r["time"][np.argmax(r["brakeHeld"])])
            for ax in (a, b, c):
                ax.axvline(t_hold, color=colour, ls=":", lw=1)
    nen = sorted({round(float(v.rules["rule.nen"]), 9) for v in members})
    damped = sorted({round(float(v.rules["rule.damped"]), 9) for v in members})
    # The rules bound the magnitude |Mk|: where the torque reverses far enough
    # to be compared with them, draw them on both sides.
    signs = (1, -1) if -lowest > 0.5 * min(nen + damped) else (1,)
    for level in nen:
        for s in signs:
            a.axhline(s * level, **NEN_STYLE)
    for level in damped:
        for s in signs:
            a.axhline(s * level, **DAMPED_STYLE)
    sign_text = "±" if len(signs) == 2 else ""
    for level in nen:
        a.plot([], [], label=f"NEN 6786 rule {sign_text}{level:.2f} N.m", **NEN_STYLE)
    for level in damped:
        a.plot([], [], label=f"damped rule {sign_text}{level:.2f} N.m", **DAMPED_STYLE)
    top = max(nen + damped + [abs(d[1]) for d in dots]) * 1.2   # room for the peak labels above the rules
    _label_peaks(a, dots, t_end, top)
    a.set(xlabel="time [s]", ylabel="spring torque Mk [N.m]", title="Spring torque",
          xlim=(0, t_end), ylim=(-top if len(signs) == 2 else min(0.0, lowest * 1.1), top))
    a.grid(alpha=0.3)

    what = "brake" if braking else "motor"
    levels = [float(np.min(v.result["brakeTorque" if braking else "motorTorque"])) for v in members] + \
             [float(np.max(v.result["brakeTorque" if braking else "motorTorque"])) for v in members] + [0.0]
    span = max(levels) - min(levels) or 1.0
    b.set(xlabel="time [s]", ylabel=f"{what} torque [N.m]", title=f"{what.capitalize()} torque (colours as in the legend)",
          xlim=(0, t_end), ylim=(min(levels) - 0.1 * span, max(levels) + 0.15 * span))
    b.axhline(0, color="0.6", lw=0.8)
    b.grid(alpha=0.3)
    if braking and any(np.any(v.result["brakeHeld"]) for v in members):
        b.set_xlabel("time [s]\nDotted: J1 stops and the brake holds it. While held, Mb = Md - Ms = -Ms:\n"
                     "the brake carries the deck's load M2 and its swing through the shaft, hence negative.",
                     fontsize=9)

    wn, wsync = p["wn"], p["wn"] / (1 - p["motor.sn"])
    inside = [np.asarray(v.result["w1"])[np.asarray(v.result["time"]) <= t_end] for v in members]
    w_top = max(0.0, min(1.2 * wsync, 1.08 * max(float(np.max(w)) for w in inside)))
    w_low = min(0.0, max(-1.2 * wsync, 1.08 * min(float(np.min(w)) for w in inside)))
    if w_top == w_low:
        w_top = 1.0
    # The nominal speed, on the side the runs move to (closing: negative),
    # where the plot reaches it: a label outside the axes would take the
    # layout's room.
    for level in (wn, -wn):
        if w_low <= level <= w_top:
            c.axhline(level, color="0.6", lw=0.8)
            c.text(0.01 * t_end, level, "wn" if level > 0 else "-wn", va="bottom", fontsize=8, color="0.4")
    c.set(xlabel="time [s]", ylabel="motor speed w1 [rad/s]", title="Motor speed", xlim=(0, t_end),
          ylim=(w_low, w_top))
    notes = []
    if any(float(np.max(w)) > w_top for w in inside):
        notes.append("A constant torque above M2 accelerates the bridge without\n"
                     "limit (the model has no speed control): the curve leaves\n"
                     "the plot, long after the torque peak.")
    if any(float(np.min(w)) < w_low for w in inside):
        notes.append("A brake that never acts, or a load that overhauls the\n"
                     "drive, lets the bridge run on faster: the curve leaves\n"
                     "the plot (see the notes of the results).")
    if not braking and any(float(w[0]) > 0 > float(np.min(w)) for w in inside):
        notes.append("A constant torque below M2 stays on after the bridge stops,\n"
                     "so it reverses; the torque peak comes long before.")
    if notes:
        c.set_xlabel("time [s]\n" + "\n".join(notes), fontsize=9)
    c.grid(alpha=0.3)
    handles, labels = a.get_legend_handles_labels()
    ncol = 2 if len(labels) > 2 else len(labels)
    fig.legend(handles, labels, loc="lower center", ncol=ncol, fontsize=9, frameon=False)
    shown = f"the first {t_end:g} s of {stop:g} s: every peak is inside" if t_end < stop else f"{stop:g} s"
    fig.suptitle(f"Load case {members[0].load_case_label}: {shown}", fontsize=11)
    rows = math.ceil(len(labels) / ncol)
    fig.set_size_inches(16, 4.6 + 0.22 * rows)
    fig.tight_layout(rect=(0, (0.22 * rows + 0.1) / (4.6 + 0.22 * rows), 1, 0.96))
    _save(fig, out, f"loadcase{case}.png", written)


def make_plots(vs, p, out, stop):
    """Writes every figure into out; returns their paths."""
    written = []
    characteristics(vs, p, out, written)
    groups = {}
    for v in vs:
        groups.setdefault(v.load_case, []).append(v)
    for case, members in sorted(groups.items()):
        load_case(case, members, p, out, written, stop)
    return written
