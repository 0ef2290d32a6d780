"""The main job's code path (scripts/load_cases.py) on a short horizon,
checked against independent truth: the rules of docs/model.md §5 written out
in reference.py, the closed forms of §6, and the laws of §3 along the FMU's
own trajectories."""

import csv
import math
import os
import sys

import numpy as np
import pytest

from reference import PAPER, exact_modes, step_extremum, table2_rules

ROOT = os.path.join(os.path.dirname(__file__), "..", "..")
sys.path.insert(0, os.path.join(ROOT, "scripts"))
import figures  # noqa: E402
import load_cases  # noqa: E402

FMU = os.path.join(ROOT, "target", "fmu", "MovableBridgePowertrain.fmu")

# docs/model.md §7, by short names
D = dict(J1=0.175, J2=0.117, k=2.5, c=0.054, M1=19.11, M2=7.35, wn=102.1, w0=0.0,
         Mst=11.76, Mbd=19.11, sb=0.40, sn=0.03, Mmax=19.11)


@pytest.fixture(scope="module")
def job(tmp_path_factory):
    if not os.path.exists(FMU):
        pytest.fail(f"{FMU} missing: run `cargo build -p packaging --release` (scripts/test.sh does)")
    out = tmp_path_factory.mktemp("out")
    rows, vs = load_cases.run(FMU, str(out), stop_time=3.0, plots=True, log=lambda *a: None)
    return rows, vs, out


def test_every_variant_of_the_paper_is_in_the_table(job):
    rows, _, _ = job
    names = [r["variant"] for r in rows]
    for expected in ["constant torque", "squirrel-cage motor", "slip-ring motor b1 = 0", "slip-ring motor b1 = -3",
                     "slip-ring motor b1 = -6", "constant torque, deck on supports", "accelerating, constant torque M1",
                     "decelerating, constant torque 2 M2 - M1",
                     "constant brake", "smoothed brake c1 = c2 = 0.05", "smoothed brake c1 = c2 = 0.1",
                     "smoothed brake c1 = c2 = 1", "smoothed brake c1 = c2 = 10"]:
        assert expected in names


def test_rules_in_the_table_match_table_2(job):
    rows, vs, _ = job
    for r, v in zip(rows, vs):
        lc = v.start_values["loadCase"]
        # the decelerating row is judged by the rules of the drive's capacity M1
        m1max = D["Mbd"] if v.start_values.get("drive") in (2, 3) else D["M1"]
        nen, damped = table2_rules(PAPER, lc, m1max)
        assert r["NEN 6786 [N.m]"] == pytest.approx(nen, rel=1e-12), v.name
        assert r["damped rule [N.m]"] == pytest.approx(damped, rel=1e-12), v.name
        omega, zeta, e = exact_modes(PAPER)
        assert v.calculated["epsilon"] == pytest.approx(e, rel=1e-14)
        assert v.calculated["omega"] == pytest.approx(omega, rel=1e-14)
        assert v.calculated["zeta"] == pytest.approx(zeta, rel=1e-14)


def test_constant_torque_peak_is_eq_67(job):
    rows, _, _ = job
    peak, t_peak = step_extremum(PAPER, D["M1"] - D["M2"])
    row = next(r for r in rows if r["variant"] == "constant torque")
    assert row["peak spring torque [N.m]"] == pytest.approx(peak, rel=1e-5)
    assert row["time of peak [s]"] == pytest.approx(t_peak, abs=1e-4)
    row = next(r for r in rows if r["variant"] == "accelerating, constant torque M1")
    assert row["peak spring torque [N.m]"] == pytest.approx(peak, rel=1e-5)


def test_decelerating_run_is_the_damped_step_down(job):
    """Load case 2 with the drive's dynamic torque reversed: the drive steps
    from M2 to M2 - Ma (Ma = M1 - M2). Eq. 62 with dM = -Ma: the spring
    torque falls to its first extremum, Eq. 67, at pi/wd; since that trough
    is smaller in magnitude than the static M2, the peak |Mk| is M2 at t = 0."""
    rows, vs, _ = job
    v = next(v for v in vs if v.name == "decelerating, constant torque 2 M2 - M1")
    ma = D["M1"] - D["M2"]
    assert v.start_values["M1"] == pytest.approx(D["M2"] - ma, rel=1e-15)   # -4.41 N.m
    trough, t_trough = step_extremum(PAPER, -ma)
    assert -D["M2"] < trough < 0, "premise: the shaft torque reverses, but less than M2"
    row = next(r for r in rows if r["variant"] == v.name)
    assert row["peak spring torque [N.m]"] == pytest.approx(D["M2"], rel=1e-9)
    assert row["time of peak [s]"] == 0.0
    t, mk = np.asarray(v.result["time"]), np.asarray(v.result["springTorque"])
    i = int(np.argmin(mk))
    assert t[i] == pytest.approx(t_trough, abs=0.005)     # the output interval
    assert mk[i] == pytest.approx(trough, abs=2e-3)       # a sample next to the extremum
    assert mk[i] >= trough - 1e-6                         # and never beyond it


def test_constant_brake_peak_is_the_damped_closed_form(job):
    rows, _, _ = job
    omega, zeta, e = exact_modes(D)
    mk_eq = -e * D["Mmax"] + (1 - e) * D["M2"]
    trough = mk_eq - (D["M2"] - mk_eq) * math.exp(-math.pi * zeta / math.sqrt(1 - zeta ** 2))
    row = next(r for r in rows if r["variant"] == "constant brake")
    assert row["peak spring torque [N.m]"] == pytest.approx(abs(trough), rel=1e-5)


def test_reductions_are_against_the_reference_variant(job):
    rows, _, _ = job
    by = {r["variant"]: r for r in rows}
    ref = by["constant torque"]["peak spring torque [N.m]"] - D["M2"]
    sc = by["squirrel-cage motor"]
    assert sc["reduction of dynamic part"] == pytest.approx(1 - (sc["peak spring torque [N.m]"] - D["M2"]) / ref)
    assert by["constant torque"]["reduction of dynamic part"] is None


def test_csv_holds_the_printed_table(job):
    rows, _, out = job
    with open(os.path.join(out, "peaks.csv")) as f:
        got = list(csv.DictReader(f))
    assert len(got) == len(rows)
    for g, r in zip(got, rows):
        assert g["variant"] == r["variant"]
        assert float(g["peak spring torque [N.m]"]) == pytest.approx(r["peak spring torque [N.m]"], rel=1e-5)


def test_figures_are_written(job):
    _, _, out = job
    for name in ["characteristics.png", "loadcase1.png", "loadcase2.png", "loadcase3.png"]:
        path = os.path.join(out, name)
        assert os.path.getsize(path) > 10_000, name
        with open(path, "rb") as f:
            assert f.read(8) == b"\x89PNG\r\n\x1a\n"


def test_fmu_motor_torque_lies_on_the_laws_of_model_md(job):
    _, vs, _ = job
    wsync = D["wn"] / (1 - D["sn"])
    for v in vs:
        drive = v.start_values.get("drive")
        if v.load_case != 1 or drive not in (2, 3):
            continue
        u = np.asarray(v.result["w1"]) / wsync
        if drive == 2:
            law = figures.squirrel_cage(1 - u, D["Mst"], D["Mbd"], D["sb"])
        else:
            law = figures.slip_ring(u, D["Mst"], D["Mbd"], D["sb"], 4.7, v.start_values["motor.b1"])
        md = np.asarray(v.result["motorTorque"])
        # Exactly at a saw-tooth kink the two sides agree; at the jump to the
        # natural curve (b1 != 0) a sample can sit on either side: skip it.
        near_switch = np.abs(u - (1 - D["sb"])) < 1e-9
        np.testing.assert_allclose(md[~near_switch], law[~near_switch], rtol=1e-9, atol=1e-9, err_msg=v.name)
        assert md.max() <= D["Mbd"] + 1e-12


def test_no_variant_of_the_papers_data_gets_a_note(tmp_path):
    """The README says so: over the main job's 10 s none of its runs is
    overloaded, none of its brakes idles or lets go, its drive can open the
    bridge."""
    lines = []
    rows, vs = load_cases.run(FMU, str(tmp_path), stop_time=10.0, plots=False, log=lines.append)
    assert len(vs) == 13 and not [line for line in lines if line.startswith("note:")], lines
    assert all(v.overloads == v.idle_brake == v.slips == [] for v in vs)
