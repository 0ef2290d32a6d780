"""The report of one run of the main job: a single self-contained HTML file
(figures embedded) that an engineer can print and put in the bridge's file.

It holds the input data with units, each value marked as given or
defaulted; the derived quantities; per load case the simulated peaks beside
the NEN 6786 and damped rules and by how much each rule exceeds them; the
figures; the model's limits (the README's own section); and what is needed
to reproduce the result: the software version, the FMU's GUID, the commit.
"""

import base64
import datetime
import html
import os
import re
import subprocess

import bridge_file

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DERIVED = [("epsilon", "ε", "inertia ratio J2 / (J1 + J2)"),
           ("omega", "ω", "natural frequency of the two inertias"),
           ("zeta", "ζ", "modal damping ratio of the two inertias"),
           ("rule.omega", "rule.ω", "natural frequency of the design code (rotor clamped)"),
           ("rule.zeta", "rule.ζ", "damping ratio of the design code (rotor clamped)"),
           ("rule.PhiZeta", "Φζ", "dynamic factor of the damped rules, 1 + exp(−π rule.ζ)"),
           ("motor.wSync", "motor.wSync", "synchronous speed of the induction motor")]

CSS = """
body { font-family: 'DejaVu Sans', Arial, sans-serif; font-size: 10.5pt; margin: 2em auto; max-width: 62em; color: #111; }
h1 { font-size: 16pt; margin-bottom: 0.2em; } h2 { font-size: 13pt; margin-top: 1.6em; border-bottom: 1px solid #999; }
table { border-collapse: collapse; margin: 0.6em 0; } th, td { border: 1px solid #bbb; padding: 2px 6px; }
th { background: #eee; text-align: left; } td.n { text-align: right; font-variant-numeric: tabular-nums; }
tr.defaulted td { color: #555; } .given { font-weight: bold; } .note { font-size: 9.5pt; color: #333; }
.warn { color: #a00; font-weight: bold; }
img { max-width: 100%; } figure { margin: 1em 0; page-break-inside: avoid; break-inside: avoid; }
table, .limits li { page-break-inside: avoid; break-inside: avoid; }
@media print { body { margin: 0; max-width: none; font-size: 9.5pt; } h2 { page-break-after: avoid; } }
"""


def esc(x):
    return html.escape(str(x))


def num(x, digits=4):
    if x is None:
        return ""
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, float):
        return f"{x:.{digits}g}"
    return str(x)


def commit():
    try:
        out = subprocess.run(["git", "-C", ROOT, "describe", "--always", "--dirty", "--abbrev=12"],
                             capture_output=True, text=True, timeout=10)
        return out.stdout.strip() or "not a git checkout"
    except (OSError, subprocess.SubprocessError):
        return "not a git checkout"


def limits():
    """The README's "Limits of the model", as HTML list items."""
    try:
        text = open(os.path.join(ROOT, "README.md"), encoding="utf-8").read()
    except OSError:
        return "<p>(README.md not found)</p>"
    m = re.search(r"^## Limits of the model\n(.*?)(?=^## |\Z)", text, re.S | re.M)
    if not m:
        return "<p>(no limits section in README.md)</p>"
    items = [re.sub(r"\s+", " ", i).strip() for i in re.split(r"^- ", m.group(1).strip(), flags=re.M) if i.strip()]

    def inline(s):
        s = esc(s)
        s = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", s)
        return re.sub(r"`(.+?)`", r"<code>\1</code>", s)
    return "<ul class=limits>" + "".join(f"<li>{inline(i)}</li>" for i in items) + "</ul>"


def value_text(v, value):
    items = {i: n for n, i in bridge_file.enumeration_items(v).items()}
    if items:
        return f"{value} ({items.get(value, '?')})"
    return num(value, 6)


def inputs_table(md, p, given):
    rows = []
    for name, v in bridge_file.parameters(md).items():
        if name == "loadCase":
            continue
        state = "given" if name in given else "default"
        rows.append(f"<tr class={'given' if name in given else 'defaulted'}><td><code>{esc(name)}</code></td>"
                    f"<td class=n>{esc(value_text(v, p[name]))}</td><td>{esc(bridge_file.unit(v))}</td>"
                    f"<td>{state}</td><td>{esc(v.description or '')}</td></tr>")
    return ("<table><tr><th>parameter</th><th>value</th><th>unit</th><th>source</th><th>meaning</th></tr>"
            + "".join(rows) + "</table>")


def derived_table(md, calculated):
    units = {v.name: bridge_file.unit(v) for v in md.modelVariables}
    rows = "".join(f"<tr><td>{esc(sym)} (<code>{esc(n)}</code>)</td><td class=n>{num(calculated[n], 5)}</td>"
                   f"<td>{esc(units.get(n, ''))}</td><td>{esc(text)}</td></tr>" for n, sym, text in DERIVED)
    return f"<table><tr><th>quantity</th><th>value</th><th>unit</th><th>meaning</th></tr>{rows}</table>"


def pct(x):
    return "" if x is None else f"{100 * x:+.1f} %"


def results_tables(rows):
    out = []
    cases = []
    for r in rows:
        if r["load case"] not in cases:
            cases.append(r["load case"])
    for case in cases:
        body = []
        for r in (r for r in rows if r["load case"] == case):
            peak = r["peak spring torque [N.m]"]
            nen, damped = r["NEN 6786 [N.m]"], r["damped rule [N.m]"]
            # One class attribute per cell: a second one is dropped by HTML parsers.
            cls = lambda rule: "n" if rule >= peak else "'n warn'"
            red = r["reduction of dynamic part"]
            body.append(
                f"<tr><td>{esc(r['variant'])}</td><td class=n>{peak:.3f}</td><td class=n>{r['time of peak [s]']:.3f}</td>"
                f"<td class=n>{nen:.3f}</td><td class={cls(nen)}>{nen - peak:+.3f} ({pct(r['NEN 6786 exceeds peak by'])})</td>"
                f"<td class=n>{damped:.3f}</td><td class={cls(damped)}>{damped - peak:+.3f} ({pct(r['damped rule exceeds peak by'])})</td>"
                f"<td class=n>{'' if red is None else f'{100 * red:.1f} %'}</td><td>{esc(r['compared with'])}</td></tr>")
        out.append(f"<h3>Load case {esc(case)}</h3><table><tr><th>variant</th><th>peak |Mk| [N.m]</th>"
                   "<th>at t [s]</th><th>NEN 6786 [N.m]</th><th>NEN − peak [N.m]</th><th>damped rule [N.m]</th>"
                   "<th>damped − peak [N.m]</th><th>reduction of the dynamic part</th><th>compared with</th></tr>"
                   + "".join(body) + "</table>")
    return "".join(out)


def weak_drive_warning(p):
    why = bridge_file.weak_drive(p)
    return f"<p class=warn>{esc(why[0].upper() + why[1:])}.</p>" if why else ""


def overload_warnings(vs):
    """A paragraph per line of an overloaded squirrel-cage motor (the FMU's
    own logEvents line): that run's peak is not that of the designed
    operation; and per line of a brake that never acts."""
    return "".join(
        f"<p class=warn>Load case {esc(v.load_case_label)}, {esc(v.name)}: {esc(line)}. The drive is overloaded here "
        "(or a swing took the motor out of the stable part of its curve): this run's peak is not that of the "
        "drive's designed operation.</p>" for v in vs for line in v.overloads) + "".join(
        f"<p class=warn>Load case {esc(v.load_case_label)}, {esc(v.name)}: {esc(line)}. The brake gives no torque "
        "in this run and the bridge runs on: its peak is no braking peak, and it shows no reduction.</p>"
        for v in vs for line in v.idle_brake) + "".join(
        f"<p class=warn>Load case {esc(v.load_case_label)}, {esc(v.name)}: {esc(line)}. The torque on the held J1 "
        "exceeds the brake's holding capacity, and J1 moves again after the hold.</p>" for v in vs for line in v.slips)


def notes(rows, p):
    out = ["<p class=note><b>Peak</b> is the FMU's <code>peakSpringTorque</code>: the exact largest |k (φ1 − φ2)| "
           "over the run, found on the stepper's own interpolant, not at the output samples. A negative margin "
           "(in red) means the rule does <i>not</i> cover the simulated peak. The <b>reduction of the dynamic part</b> "
           "compares peak − M2 with that of the variant named in the last column.</p>",
           "<p class=note><b>Decelerating</b> runs with the constant torque M2 − Ma (Ma = M1max − M2, the drive's full "
           "dynamic torque, reversed). The shaft is unloaded, so its largest |Mk| is often the static M2 at t = 0. "
           "Its rules are those of load case 2 for the drive's capacity M1max, the same as for accelerating "
           "(paper Table 2: one rule for both).</p>"]
    nen = {round(r["NEN 6786 [N.m]"], 9) for r in rows}
    damped = {round(r["damped rule [N.m]"], 9) for r in rows}
    if len(nen) == 1 and len(damped) == 1:
        out.append("<p class=note><b>Why every row shows the same two rule values.</b> With w0 = 0 each NEN 6786 rule "
                   "of Table 2 reduces to M2 + Φa ε (M − M2) and each damped rule to M2 + Φζ ε (M − M2), with M = M1max "
                   "in load cases 1 and 2 and M = brake.Mmax in load case 3 (while Φa ε &lt; 1 and Φζ ε &lt; 1). With "
                   f"this data M1max = brake.Mmax = {p['brake.Mmax']:g} N.m, so the three load cases give one NEN value "
                   "and one damped value. This is not a bug: a different brake.Mmax or w0 separates them.</p>")
    return "".join(out)


def figure(path):
    with open(path, "rb") as f:
        data = base64.b64encode(f.read()).decode("ascii")
    name = os.path.basename(path)
    return f"<figure><img alt='{esc(name)}' src='data:image/png;base64,{data}'><figcaption>{esc(name)}</figcaption></figure>"


def write(path, rows, vs, md, p, given, bridge, figures, stop_time):
    title = f"Bridge {os.path.splitext(os.path.basename(bridge))[0]}" if bridge else "The paper's example bridge"
    source = esc(os.path.abspath(bridge)) if bridge else "none: the FMU's defaults (the paper's case study)"
    own = next(v for v in vs if v.load_case == 1)
    tol = md.defaultExperiment.tolerance if md.defaultExperiment is not None else None
    doc = f"""<!DOCTYPE html>
<html lang=en><head><meta charset=utf-8><title>{esc(title)}: peak shaft torques</title><style>{CSS}</style></head>
<body>
<h1>{esc(title)}: peak shaft torques of the load cases of NEN 6786</h1>
<p>Simulated with the FMU <code>{esc(md.modelName)}</code> through FMPy, {stop_time:g} s per run, relative tolerance
{esc(tol or 'the FMU default')}; created {datetime.datetime.now().astimezone().strftime('%Y-%m-%d %H:%M %Z')}.</p>
<table>
<tr><th>bridge file</th><td>{source}</td></tr>
<tr><th>software version</th><td>{esc(md.modelName)} {esc(md.version or '?')}, commit {esc(commit())}</td></tr>
<tr><th>FMU GUID</th><td><code>{esc(md.guid)}</code></td></tr>
<tr><th>FMI</th><td>{esc(md.fmiVersion)} Co-Simulation</td></tr>
</table>

<h2>1. Input data</h2>
<p class=note>Values in bold were given in the bridge file; the others are the FMU's defaults (the paper's case study).
<code>loadCase</code> is set by the job, which runs every load case.</p>
{inputs_table(md, p, given)}

<h2>2. Derived quantities</h2>
{derived_table(md, own.calculated)}

<h2>3. Peak spring torques and the design rules</h2>
{results_tables(rows)}
{weak_drive_warning(p)}{overload_warnings(vs)}
{notes(rows, p)}

<h2>4. Figures</h2>
{''.join(figure(f) for f in figures) or '<p>(figures not drawn: --no-plots)</p>'}

<h2>5. Limits of the model</h2>
{limits()}
<p class=note>The model and its rules are described in the project's <code>docs/model.md</code>. Model after
K. Sektani, A. Tsouvalas, A. Metrikine (Faculty of Civil Engineering and Geosciences, Delft University of Technology).</p>
</body></html>
"""
    with open(path, "w", encoding="utf-8") as f:
        f.write(doc)
