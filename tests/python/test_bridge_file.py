"""The main job with an engineer's own bridge file
(`scripts/run_load_cases.sh --bridge FILE.toml`): a valid file runs every
load case with its data and writes out/<stem>/ with a self-contained report;
bad input is one line on stderr, exit code 2, and nothing in out/.

Expected numbers are independent truth: the closed forms and Table 2 rules
of docs/model.md (reference.py) for the file's data, and the values the
file gives."""

import base64
import csv
import html
import os
import re
import subprocess
import sys

import pytest
from fmpy import read_model_description

from reference import PAPER, exact_modes, step_extremum, table2_rules

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
SCRIPT = os.path.join(ROOT, "scripts", "load_cases.py")
sys.path.insert(0, os.path.join(ROOT, "scripts"))
import load_cases  # noqa: E402

# The issue's own example: two top-level keys, two tables.
MYBRIDGE = """\
J1 = 0.21
drive = 2
[motor]
Mst = 14.0
[brake]
c1 = 0.8
"""
GIVEN = {"J1": 0.21, "drive": 2, "motor.Mst": 14.0, "brake.c1": 0.8}


def job(tmp_path, text, name="mybridge.toml", stop=3.0):
    """Runs the job as the user does (a new Python process); returns the
    completed process and the out directory."""
    bridge = tmp_path / name
    bridge.write_text(text)
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, SCRIPT, "--bridge", str(bridge), "--out", str(out),
                           "--stop-time", str(stop)], capture_output=True, text=True, timeout=300)
    return proc, out


@pytest.fixture(scope="module")
def mybridge(fmu_path, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bridge")
    (tmp / "mybridge.toml").write_text(MYBRIDGE)
    rows, vs = load_cases.run(fmu_path, str(tmp / "out"), stop_time=3.0, log=lambda *a: None,
                              bridge=str(tmp / "mybridge.toml"))
    return rows, vs, tmp / "out" / "mybridge"


def p_of_file():
    return dict(PAPER, **GIVEN)


def by_variant(rows):
    return {r["variant"]: r for r in rows}


def test_bridge_runs_every_load_case_in_its_own_and_the_code_variants(mybridge):
    rows, vs, _ = mybridge
    cases = {(v.load_case, v.name) for v in vs}
    assert cases == {(1, "squirrel-cage motor"), (1, "constant torque 19.11 N.m"),
                     (2, "accelerating, constant torque 19.11 N.m"), (2, "decelerating, constant torque -4.41 N.m"),
                     (3, "smoothed brake c1 = 0.8, c2 = 1"), (3, "constant brake")}
    for v in vs:
        for name, value in GIVEN.items():
            if not (name == "drive" and v.name.startswith(("constant", "accelerating", "decelerating"))):
                assert v.start_values[name] == value, (v.name, name)


def test_bridge_peaks_follow_the_closed_forms_with_the_files_data(mybridge):
    rows, _, _ = mybridge
    p = p_of_file()
    by = by_variant(rows)
    # constant torque at the drive's maximum M1max = motor.Mbd: Eq. 67 with J1 = 0.21
    peak, t_peak = step_extremum(p, p["motor.Mbd"] - p["M2"])
    for name in ("constant torque 19.11 N.m", "accelerating, constant torque 19.11 N.m"):
        assert by[name]["peak spring torque [N.m]"] == pytest.approx(peak, rel=1e-5), name
        assert by[name]["time of peak [s]"] == pytest.approx(t_peak, abs=1e-4), name
    assert peak != pytest.approx(15.908, abs=1e-2), "J1 of the file changes the peak"
    # decelerating: the trough is smaller than M2 in magnitude, so the peak is M2 at 0
    trough, _ = step_extremum(p, -(p["motor.Mbd"] - p["M2"]))
    assert abs(trough) < p["M2"]
    assert by["decelerating, constant torque -4.41 N.m"]["peak spring torque [N.m]"] == pytest.approx(p["M2"], rel=1e-9)


def test_bridge_rules_are_table_2_for_the_files_data(mybridge):
    rows, vs, _ = mybridge
    p = p_of_file()
    for r, v in zip(rows, vs):
        nen, damped = table2_rules(p, v.load_case, p["motor.Mbd"])
        assert r["NEN 6786 [N.m]"] == pytest.approx(nen, rel=1e-12), v.name
        assert r["damped rule [N.m]"] == pytest.approx(damped, rel=1e-12), v.name
        assert r["NEN 6786 exceeds peak by"] == pytest.approx(nen / r["peak spring torque [N.m]"] - 1, rel=1e-12)


def test_bridge_outputs_go_to_out_stem(mybridge):
    rows, _, out = mybridge
    assert sorted(os.listdir(out)) == [".bridge-report", "characteristics.png", "loadcase1.png", "loadcase2.png",
                                       "loadcase3.png", "peaks.csv", "report.html"]
    assert not [n for n in os.listdir(out.parent) if n != "mybridge"], "no staging directory left behind"
    with open(out / "peaks.csv") as f:
        got = list(csv.DictReader(f))
    assert [g["variant"] for g in got] == [r["variant"] for r in rows]


def report_text(out):
    return open(out / "report.html", encoding="utf-8").read()


def cells(row_html):
    return [html.unescape(re.sub(r"<[^>]+>", "", c)).strip() for c in re.findall(r"<td[^>]*>(.*?)</td>", row_html)]


def test_report_marks_each_input_as_given_or_defaulted_with_units(mybridge, model_description):
    page = report_text(mybridge[2])
    table = page.split("<h2>1. Input data</h2>")[1].split("<h2>")[0]
    rows = {c[0]: c for c in (cells(r) for r in re.findall(r"<tr class=\w+>(.*?)</tr>", table))}
    params = [v for v in model_description.modelVariables if v.causality == "parameter" and v.name != "loadCase"]
    assert set(rows) == {v.name for v in params}
    for v in params:
        name, value, unit, source = rows[v.name][:4]
        assert source == ("given" if v.name in GIVEN else "default"), v.name
        assert unit == (v.unit or (v.declaredType.unit if v.declaredType else None) or ""), v.name
        want = GIVEN.get(v.name, PAPER.get(v.name))
        if isinstance(want, float):
            assert float(value) == pytest.approx(want, rel=1e-12), v.name
    assert rows["drive"][1] == "2 (squirrelCage)"
    assert rows["J1"][2] == "kg.m2"


def test_report_holds_derived_quantities_results_figures_limits_and_version(mybridge, model_description):
    rows, _, out = mybridge
    page = report_text(out)
    p = p_of_file()
    omega, zeta, e = exact_modes(p)
    derived = page.split("<h2>2. Derived quantities</h2>")[1].split("<h2>")[0]
    values = {c[0].split(" (")[1].rstrip(")"): float(c[1]) for c in (cells(r) for r in re.findall(r"<tr>(<td>.*?)</tr>", derived))}
    z = p["c"] / (2 * (p["k"] * p["J2"]) ** 0.5)
    for name, want in {"epsilon": e, "omega": omega, "zeta": zeta, "rule.zeta": z,
                       "rule.PhiZeta": 1 + 2.718281828459045 ** (-3.141592653589793 * z)}.items():
        assert values[name] == pytest.approx(want, rel=1e-4), name
    results = page.split("<h2>3.")[1].split("<h2>")[0]
    for case in ("1 opening from closed", "2 accelerating / decelerating", "3 braking at full speed"):
        assert f"Load case {case}" in results
    for r in rows:
        assert f"<td>{html.escape(r['variant'])}</td><td class=n>{r['peak spring torque [N.m]']:.3f}</td>" in results
        assert f"{r['NEN 6786 [N.m]'] - r['peak spring torque [N.m]']:+.3f}" in results
    # four figures, embedded as PNG data: nothing outside the file
    images = re.findall(r"<img [^>]*src='([^']+)'", page)
    assert len(images) == 4
    for src in images:
        assert src.startswith("data:image/png;base64,")
        assert base64.b64decode(src.split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
    links = re.findall(r"(?:src|href)=['\"]?([^'\" >]*)", page)
    assert links and all(x.startswith("data:") for x in links), "self-contained: no external resource"
    assert "@media print" in page
    limits = page.split("<h2>5. Limits of the model</h2>")[1]
    readme = open(os.path.join(ROOT, "README.md"), encoding="utf-8").read()
    for bold in re.findall(r"^- \*\*(.+?)\*\*", readme.split("## Limits of the model")[1], re.M):
        assert re.sub(r"`(.+?)`", r"<code>\1</code>", html.escape(bold)) in limits
    assert model_description.guid in page
    assert f"{model_description.modelName} {model_description.version}" in page


def test_paper_report_explains_why_each_rule_column_is_one_value(fmu_path, tmp_path):
    rows, _ = load_cases.run(fmu_path, str(tmp_path), stop_time=1.0, plots=False, log=lambda *a: None)
    assert len({round(r["NEN 6786 [N.m]"], 9) for r in rows}) == 1
    assert len({round(r["damped rule [N.m]"], 9) for r in rows}) == 1
    page = open(tmp_path / "report.html", encoding="utf-8").read()
    assert "Why every row shows the same two rule values" in page
    assert "M1max = brake.Mmax = 19.11 N.m" in page
    assert "pulls out" not in page, "no motor of the paper's variants pulls out"


def test_an_overloaded_motor_is_flagged_on_the_console_and_in_the_report(tmp_path):
    # A motor started at 90 rad/s, above its breakdown speed of 63.15, under
    # 25 N.m, above its breakdown torque of 19.11: it slows through it, and
    # later the load turns it back through standstill.
    proc, out = job(tmp_path, 'drive = "squirrelCage"\nM2 = 25.0\nw0 = 90.0\n', stop=10.0)
    assert proc.returncode == 0, proc.stderr
    printed = [line for line in proc.stdout.splitlines() if line.startswith("note: ")]
    own = "note: load case 1 opening from closed, squirrel-cage motor: motor "
    # The other notes of this bridge: the drive cannot open it, the brake cannot hold it.
    notes = [n for n in printed if n.startswith(own)]
    assert len(printed) == 5 and "cannot open the bridge" in printed[0], printed
    assert [n[len(own):].split(" at t = ")[0] for n in notes] == ["pulls out", "driven backwards"], proc.stdout
    assert all(n.startswith(own) for n in notes), notes
    times = [float(re.search(r"at t = (\S+) s", n).group(1)) for n in notes]
    assert 0.0 < times[0] < times[1] < 10.0, notes
    page = open(out / "mybridge" / "report.html", encoding="utf-8").read()
    warnings = [w for w in re.findall(r"<p class=warn>(.*?)</p>", page) if "The drive is overloaded here" in w]
    assert len(warnings) == 2, warnings
    for n, w in zip(notes, warnings):
        assert html.escape(n[len("note: load case "):]) in w and "The drive is overloaded here" in w, (n, w)
    with open(os.path.join(ROOT, "README.md"), encoding="utf-8") as f:
        assert "\n".join(printed) in f.read(), "README.md quotes this run's notes as printed"


def bad(tmp_path, text):
    proc, out = job(tmp_path, text, stop=1.0)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert not out.exists() or not os.listdir(out), "nothing written to out/"
    return lines[0]


def test_unknown_key_names_the_closest_variable(tmp_path):
    line = bad(tmp_path, "J1 = 0.21\n[motor]\nMsd = 14.0\n")
    assert "unknown variable motor.Msd" in line
    assert "did you mean motor.Mst?" in line
    assert "did you mean J2?" in bad(tmp_path, "J3 = 0.1\n")


def test_value_the_fmu_refuses_gives_the_fmus_own_message(tmp_path):
    line = bad(tmp_path, "J1 = -0.1\n")
    assert "J1 must be finite and > 0 (got -0.1)" in line
    line = bad(tmp_path, "[motor]\nMst = 19.5\n")
    assert "motor.Mst = 19.5 must be < motor.Mbd = 19.11" in line


def test_toml_syntax_error_gives_its_line(tmp_path):
    line = bad(tmp_path, "J1 = 0.21\nk = 2.5\nc = \n")
    assert "TOML syntax error" in line and "line 3" in line


def test_wrong_type_output_and_job_variables_are_refused(tmp_path):
    assert "J1 must be a number in kg.m2" in bad(tmp_path, 'J1 = "heavy"\n')
    assert "springTorque is an output" in bad(tmp_path, "springTorque = 3.0\n")
    assert "loadCase cannot be set" in bad(tmp_path, "loadCase = 2\n")
    assert "drive must be one of constant (1)" in bad(tmp_path, "drive = 7\n")
    assert "drive = external" in bad(tmp_path, 'drive = "external"\n')


def test_enumeration_by_name_and_deck_on_supports(tmp_path):
    proc, out = job(tmp_path, 'drive = "slipRing"\npreloaded = false\n[motor]\nb1 = -6\n', stop=1.0)
    assert proc.returncode == 0, proc.stderr
    with open(out / "mybridge" / "peaks.csv") as f:
        variants = [r["variant"] for r in csv.DictReader(f)]
    assert variants[:2] == ["slip-ring motor b1 = -6, deck on supports", "constant torque 19.11 N.m, deck on supports"]


def test_a_failed_run_keeps_the_previous_result(tmp_path):
    proc, out = job(tmp_path, MYBRIDGE, stop=1.0)
    assert proc.returncode == 0, proc.stderr
    before = sorted(os.listdir(out / "mybridge"))
    proc, _ = job(tmp_path, MYBRIDGE + "k = -1.0\n", stop=1.0)
    assert proc.returncode == 2
    assert sorted(os.listdir(out / "mybridge")) == before
    assert os.listdir(out) == ["mybridge"]


def test_files_that_are_no_toml_text_give_one_line(tmp_path):
    (tmp_path / "adir.toml").mkdir()
    proc = subprocess.run([sys.executable, SCRIPT, "--bridge", str(tmp_path / "adir.toml"), "--out",
                           str(tmp_path / "out")], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2 and "a directory, not a bridge file" in proc.stderr, proc.stderr
    (tmp_path / "latin1.toml").write_bytes("# br\xfccke\nJ1 = 0.2\n".encode("latin-1"))
    proc = subprocess.run([sys.executable, SCRIPT, "--bridge", str(tmp_path / "latin1.toml"), "--out",
                           str(tmp_path / "out")], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2 and "not UTF-8 text" in proc.stderr, proc.stderr
    line = bad(tmp_path, "J1 = 1" + "0" * 400 + "\n")
    assert "J1 = 1000" in line and "beyond any floating-point number" in line and len(line) < 200, line
    assert "got true" in bad(tmp_path, "J1 = true\n")
    assert "springTorque is an output" in bad(tmp_path, "springTorque = 3.0\n")
    assert "epsilon is a calculatedParameter" in bad(tmp_path, "epsilon = 3.0\n")


def test_a_run_the_fmu_cannot_finish_is_no_result(tmp_path):
    """M1 = 1e200 is valid data, but the motion overflows at once: the FMU
    discards the first step, and the job says so instead of reporting the
    run's first sample as its peak. A stop time out of range is refused."""
    line = bad(tmp_path, "M1 = 1e200\n")
    assert "no result (1 opening from closed, constant torque 1e+200 N.m)" in line, line
    assert "the run stopped at t = 0 s of 1 s: " in line and "NaN or infinite" in line, line
    for stop in ("0", "-1", "nan", "1e7"):
        proc, out = job(tmp_path, MYBRIDGE, stop=stop)
        assert proc.returncode == 2 and f"--stop-time {float(stop):g} must be > 0" in proc.stderr, proc.stderr


def test_a_bridge_file_never_replaces_an_output_that_is_not_its_report(tmp_path):
    """The report goes to out/<stem>/, replaced as a whole by the next run of
    that file; a file named after another output (out/bench_sweep/ of the
    benchmarks, out/peaks.csv of the main job) is refused and that kept."""
    out = tmp_path / "out"
    (out / "bench_sweep").mkdir(parents=True)
    (out / "bench_sweep" / "results.json").write_text("{}")
    (out / "peaks.csv").write_text("load case\n")
    for name in ("bench_sweep.toml", "peaks.csv.toml"):
        proc, _ = job(tmp_path, MYBRIDGE, name=name, stop=1.0)
        assert proc.returncode == 2 and "is not a bridge file's report" in proc.stderr, proc.stderr
    assert (out / "bench_sweep" / "results.json").read_text() == "{}"
    assert (out / "peaks.csv").read_text() == "load case\n"
    proc, _ = job(tmp_path, MYBRIDGE, stop=1.0)
    assert proc.returncode == 0, proc.stderr
    proc, _ = job(tmp_path, MYBRIDGE, stop=1.0)
    assert proc.returncode == 0, "its own report is replaced: " + proc.stderr
    # A report written before the mark existed holds the report's files only: replaced too.
    os.remove(out / "mybridge" / ".bridge-report")
    proc, _ = job(tmp_path, MYBRIDGE, stop=1.0)
    assert proc.returncode == 0 and (out / "mybridge" / ".bridge-report").exists(), proc.stderr


def test_a_brake_that_never_acts_is_flagged_and_shows_no_reduction(tmp_path):
    """Closing under the deck's weight, the smoothed brake gives no torque at
    full speed and nothing slows J1 (README, Interpretations 6): the job
    prints the FMU's line as a note, the report shows it in red, and the row
    shows no reduction of the dynamic part instead of 100 %."""
    proc, out = job(tmp_path, 'direction = "closing"\ndrive = 2\n', stop=3.0)
    assert proc.returncode == 0, proc.stderr
    notes = [line for line in proc.stdout.splitlines() if line.startswith("note: ")]
    assert len(notes) == 1 and notes[0].startswith("note: load case 3 braking at full speed, closing, smoothed brake"), notes
    assert "and may never" in notes[0], notes
    with open(out / "mybridge" / "peaks.csv") as f:
        rows = {r["variant"]: r for r in csv.DictReader(f)}
    smoothed = rows["smoothed brake c1 = 1, c2 = 1"]
    assert smoothed["load case"] == "3 braking at full speed, closing" and smoothed["reduction of dynamic part"] == ""
    page = open(out / "mybridge" / "report.html", encoding="utf-8").read()
    assert any("The brake gives no torque in this run" in w for w in re.findall(r"<p class=warn>(.*?)</p>", page))


def test_a_rule_below_the_peak_is_red_in_the_report(tmp_path):
    """The margin cell of a rule that does not cover the peak carries the
    warn class (one class attribute: a second one is dropped by parsers)."""
    from html.parser import HTMLParser
    text = 'drive = 3\nc = 0.08\nM2 = 6.0\nw0 = 5.0\npreloaded = false\n[motor]\nb1 = -4.5\nb0 = 3.0\n' \
           '[brake]\nlaw = "constant"\nMmax = 15.0\nMhold = 18\n'
    proc, out = job(tmp_path, text, stop=10.0)
    assert proc.returncode == 0, proc.stderr

    class Cells(HTMLParser):
        def __init__(self):
            super().__init__()
            self.cells, self.cls = [], None

        def handle_starttag(self, tag, attrs):
            if tag == "td":
                classes = [v for k, v in attrs if k == "class"]
                assert len(classes) <= 1, f"a browser keeps the first of {classes}"
                self.cls = classes[0] if classes else ""

        def handle_data(self, data):
            if self.cls is not None:
                self.cells.append((self.cls, data))
                self.cls = None

    parser = Cells()
    parser.feed(open(out / "mybridge" / "report.html", encoding="utf-8").read())
    margins = [(cls, d) for cls, d in parser.cells if re.match(r"[+-]\d+\.\d+ \(", d)]
    assert margins and any(d.startswith("-") for _, d in margins), margins
    for cls, d in margins:
        assert ("warn" in cls.split()) == d.startswith("-"), (cls, d)


def test_a_drive_too_weak_to_open_and_a_brake_too_weak_to_hold_are_flagged(tmp_path):
    """M1 = 5 below M2 = 7.35: the constant drive cannot open the bridge, so
    load case 1 sinks the deck and the rules bound nothing; a brake that
    holds 5 N.m against 7.35 lets go. Both are notes and red paragraphs."""
    proc, out = job(tmp_path, "M1 = 5.0\n", stop=3.0)
    assert proc.returncode == 0, proc.stderr
    notes = [line for line in proc.stdout.splitlines() if line.startswith("note: ")]
    assert len(notes) == 1 and "M1max = 5 N.m is below the load M2 = 7.35 N.m: it cannot open the bridge" in notes[0]
    assert "runs the deck below its closed position" in notes[0], notes
    import bridge_file
    on_supports = dict(PAPER, M1=5.0, drive=1, direction=1, preloaded=False, **{"motor.Mbd": 19.11})
    assert "leaves the deck on its supports" in bridge_file.weak_drive(on_supports)
    page = open(out / "mybridge" / "report.html", encoding="utf-8").read()
    assert any("cannot open the bridge" in w for w in re.findall(r"<p class=warn>(.*?)</p>", page))
    proc, out = job(tmp_path, "[brake]\nlaw = 1\nMmax = 5.0\nMhold = 5.0\n", stop=5.0)
    assert proc.returncode == 0, proc.stderr
    notes = [line for line in proc.stdout.splitlines() if line.startswith("note: ")]
    assert len(notes) == 1 and notes[0].startswith("note: load case 3 braking at full speed, constant brake: brake slips"), notes
    assert notes[0].endswith("the torque on the held J1 exceeds the brake's holding capacity, and J1 moves again"), notes
    page = open(out / "mybridge" / "report.html", encoding="utf-8").read()
    assert any("holding capacity" in w for w in re.findall(r"<p class=warn>(.*?)</p>", page))


# A bridge of real size (kN.m, tonnes of inertia): its drive line swings with
# a period of 32 ms, not the paper's 1.05 s.
REAL_SIZE = """\
J1 = 12
J2 = 85
k = 4e5
c = 600
M1 = 2600
M2 = 900
wn = 153
drive = "slipRing"
[motor]
Mst = 1800
Mbd = 2600
b1 = -400
[brake]
Mmax = 2400
Mhold = 2600
c1 = 0.5
c2 = 0.5
"""


def test_a_stiff_bridge_gets_figures_at_its_own_time_scale(tmp_path):
    """The figures show three periods past the peak (0.1 s here; at least
    3 s only for a bridge as slow as the paper's), the samples resolve the
    swing (40 a period), and the layout needs no squeezing: matplotlib
    warns of nothing."""
    import figures
    import numpy as np
    proc, out = job(tmp_path, REAL_SIZE, stop=10.0)
    assert proc.returncode == 0 and "Warning" not in proc.stderr, proc.stderr
    (tmp_path / "realsize.toml").write_text(REAL_SIZE)
    _, vs = load_cases.run(load_cases.DEFAULT_FMU, str(tmp_path / "o"), stop_time=2.0, plots=False,
                           log=lambda *a: None, bridge=str(tmp_path / "realsize.toml"))
    p = dict(PAPER, J1=12.0, J2=85.0, k=4e5)
    period = 2 * 3.141592653589793 / (4e5 / 12 + 4e5 / 85) ** 0.5
    member = load_cases.Variant(1, "x", {})
    member.result = {"peakTime": [0.016]}
    assert figures._window([member], 10.0, p) == 0.1 and 3 * period < 0.1
    member.result = {"peakTime": [0.53]}
    assert figures._window([member], 10.0, PAPER) == 3.0, "the paper's bridge keeps its 3 s"
    for v in vs:  # 40 samples a period, by the period written out above
        assert np.max(np.diff(v.result["time"])) <= period / 40 * (1 + 1e-9), v.name
    with open(out / "mybridge" / "peaks.csv") as f:
        rows = list(csv.DictReader(f))
    assert float(rows[0]["time of peak [s]"]) == pytest.approx(0.0163, abs=5e-4), rows[0]


def test_item_names_are_read_as_a_sweep_reads_them_whatever_their_case():
    md = read_model_description(os.path.join(ROOT, "target", "fmu", "MovableBridgePowertrain.fmu"))
    v = {x.name: x for x in md.modelVariables}["drive"]
    import bridge_file
    assert [bridge_file.convert("f", v, x) for x in ("squirrelCage", "SquirrelCage", "SLIPRING", 1)] == [2, 2, 3, 1]
    with pytest.raises(bridge_file.BridgeFileError, match="got \"squirrel cage\""):
        bridge_file.convert("f", v, "squirrel cage")


def test_sweep_specs_check_the_id_column_and_real_values(tmp_path):
    from bridge_sweep.spec import Spec, SpecError
    kind = {"J1": "Real"}.get
    Spec("[parameters]\nid = ['a', 'b']\nJ1 = [0.1, 0.2]").check_kinds(kind)
    with pytest.raises(SpecError, match="J1 takes numbers"):
        Spec("[parameters]\nJ1 = ['abc']").check_kinds(kind)
