"""The FMI 3.0 Co-Simulation FMU (target/fmu/fmi3/MovableBridgePowertrain.fmu)
through FMPy, against the FMI 2.0 FMU of the same core as the reference
and against the FMI 3.0 standard (issue 11).

- simulate_fmu: every load case, drive and brake law and an emergency stop
  through the input give the FMI 2.0 FMU's peaks and outputs to 1e-12
  relative at the same tolerance; with early return and event mode too.
- fmpy.fmi3.FMU3Slave: early return at each model event at the time the
  FMI 2.0 FMU's logEvents line gives, stepping on exactly; event mode with a
  PLC-style reaction; FMU states; every misuse; every parameter domain rule
  at both sides; NaN inputs; the tolerance of fmi3EnterInitializationMode.

Value references and types come from the FMU's modelDescription.xml (FMPy's
read_model_description); only the variable names of docs/interface.md appear
here. A missing FMU is a failure, not a skip."""

import math
import random
import re
import zipfile

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu

from fmi3_support import (DISCARD, ERROR, FMU2_PATH, FMU3_PATH, OK, OUTPUTS, OUTPUTS_REAL, Slave3, Unpacked,
                          fmi2_run, require)
from test_reliability import EXIT, SET, domain_cases, rust_display

TOL = 1e-8   # relative tolerance given to both FMUs
REL = 1e-12  # same core: FMI 3.0 equals FMI 2.0 to this, relative


@pytest.fixture(scope="module")
def fmu3(tmp_path_factory):
    return Unpacked(require(FMU3_PATH), str(tmp_path_factory.mktemp("fmu3")))


@pytest.fixture(scope="module")
def fmu2(tmp_path_factory):
    return Unpacked(require(FMU2_PATH), str(tmp_path_factory.mktemp("fmu2")))


def same(got, want, what):
    """Equal to REL relative, against the magnitude of the whole series."""
    got, want = np.atleast_1d(np.asarray(got, dtype=float)), np.atleast_1d(np.asarray(want, dtype=float))
    assert got.shape == want.shape, (what, got.shape, want.shape)
    scale = max(float(np.max(np.abs(want))) if want.size else 0.0, 1e-300)
    err = np.abs(got - want)
    i = int(np.argmax(err)) if err.size else 0
    assert err.size == 0 or err[i] <= REL * scale, f"{what}: {got.flat[i]!r} != {want.flat[i]!r} (sample {i})"


def same_samples(got, want, what):
    """Two lists [(t, outputs)] on the same grid, every output equal to REL."""
    assert [round(t, 12) for t, _ in got] == [round(t, 12) for t, _ in want], what
    for name in OUTPUTS:
        same([o[name] for _, o in got], [o[name] for _, o in want], f"{what}: {name}")


# ---------------------------------------------------------------------------
# The artefact

def test_fmu3_validates_with_fmpy():
    assert validate_fmu(require(FMU3_PATH)) == []


# The "structured" names of FMI 2.0 and 3.0 (the standards' variable naming
# conventions): an identifier of B-names, each a plain name or a quoted one,
# joined by "." with optional array indices, or der(identifier[, order]).
_Q_CHAR = r"[A-Za-z_0-9!#$%&()*+,\-./:;<>=?@\[\]^{}|~ ]"
_B_NAME = rf"(?:[A-Za-z_][A-Za-z_0-9]*|'(?:{_Q_CHAR}|\\['\"?\\abfnrtv])+')"
_IDENTIFIER = rf"{_B_NAME}(?:\[\d+(?:,\d+)*\])?(?:\.{_B_NAME}(?:\[\d+(?:,\d+)*\])?)*"
STRUCTURED = re.compile(rf"(?:{_IDENTIFIER}|der\({_IDENTIFIER}(?:,\d+)?\))")


def test_every_variable_and_type_name_follows_the_declared_naming_convention(fmu3, fmu2):
    """Both XMLs declare variableNamingConvention="structured", which covers
    the names of their type definitions as well as their variables."""
    for fmu in (fmu2, fmu3):
        assert fmu.md.variableNamingConvention == "structured"
        names = [v.name for v in fmu.md.modelVariables] + [t.name for t in fmu.md.typeDefinitions]
        bad = [n for n in names if not STRUCTURED.fullmatch(n)]
        assert not bad, (fmu.md.fmiVersion, bad)
    assert STRUCTURED.fullmatch("'rad/s [rpm], nominal 102.1'") and not STRUCTURED.fullmatch("rad/s [rpm]")


def test_fmu3_has_the_three_platforms_and_its_own_token(fmu3, fmu2):
    names = zipfile.ZipFile(FMU3_PATH).namelist()
    for folder, ext in [("x86_64-linux", ".so"), ("x86_64-windows", ".dll"), ("aarch64-linux", ".so")]:
        assert f"binaries/{folder}/MovableBridgePowertrain{ext}" in names, (folder, names)
    assert fmu3.md.fmiVersion == "3.0"
    assert fmu3.md.guid and fmu3.md.guid != fmu2.md.guid, "its own instantiationToken"
    assert fmu3.md.modelName == fmu2.md.modelName


def test_cosimulation_capabilities(fmu3, fmu2):
    cs3, cs2 = fmu3.md.coSimulation, fmu2.md.coSimulation
    assert cs3.modelIdentifier == "MovableBridgePowertrain"
    assert cs3.mightReturnEarlyFromDoStep is True
    assert cs3.hasEventMode is True
    # One binary serves Model Exchange too (tests/fmi3/test_fmi3_model_exchange.py).
    assert fmu3.md.modelExchange.modelIdentifier == cs3.modelIdentifier and fmu3.md.scheduledExecution is None
    assert cs3.canHandleVariableCommunicationStepSize == cs2.canHandleVariableCommunicationStepSize is True
    assert cs3.canGetAndSetFMUstate is True and cs3.canSerializeFMUstate is True  # FMPy spells it FMUstate


FMI3_TYPE = {"Real": ("Float64",), "Integer": ("Int32",), "Enumeration": ("Enumeration", "Int32"),
             "Boolean": ("Boolean",)}


def attribute(v, attr):
    """A variable's attribute, from its declared type where the variable has none."""
    x = getattr(v, attr, None)
    if x is None and attr in ("unit", "displayUnit", "min", "max", "nominal") and v.declaredType is not None:
        x = getattr(v.declaredType, attr, None)
    return x


def truth(start):
    assert str(start).lower() in ("true", "false", "1", "0"), start
    return str(start).lower() in ("true", "1")


def test_every_fmi2_variable_is_there_with_the_same_meaning(fmu3, fmu2):
    independent = [v for v in fmu3.md.modelVariables if v.causality == "independent"]
    assert len(independent) == 1 and independent[0].type == "Float64", "FMI 3.0: exactly one independent variable"
    assert independent[0].valueReference not in {v.valueReference for v in fmu2.md.modelVariables}
    for v2 in fmu2.md.modelVariables:
        v3 = fmu3.vars.get(v2.name)
        assert v3 is not None, v2.name
        assert v3.type in FMI3_TYPE[v2.type], (v2.name, v2.type, v3.type)
        for attr in ("causality", "variability", "description", "unit", "displayUnit", "min", "max", "nominal"):
            a2, a3 = attribute(v2, attr), attribute(v3, attr)
            if attr in ("min", "max", "nominal"):
                a2, a3 = (None if x is None else float(x) for x in (a2, a3))
            assert a3 == a2, (v2.name, attr, a2, a3)
        if v2.start is not None:
            if v2.type == "Boolean":
                assert truth(v3.start) == truth(v2.start), (v2.name, v2.start, v3.start)
            else:
                assert float(v3.start) == float(v2.start), (v2.name, v2.start, v3.start)
        if v2.type == "Enumeration" and v3.type == "Enumeration":
            i2 = [(i.name, i.value, i.description) for i in v2.declaredType.items]
            i3 = [(i.name, i.value, i.description) for i in v3.declaredType.items]
            assert v3.declaredType.name == v2.declaredType.name and i3 == i2, v2.name
    vrs = [v.valueReference for v in fmu3.md.modelVariables]
    assert len(vrs) == len(set(vrs)), "FMI 3.0: value references unique across all variables"


def test_value_references_are_the_fmi2_ones(fmu3, fmu2):
    for v2 in fmu2.md.modelVariables:
        assert fmu3.vars[v2.name].valueReference == v2.valueReference, v2.name


def test_units_and_display_units_are_the_fmi2_ones(fmu3, fmu2):
    def units(md):
        return {u.name: ({k: getattr(u.baseUnit, k) for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad",
                                                               "factor", "offset")} if u.baseUnit else None,
                         sorted((d.name, d.factor, d.offset) for d in u.displayUnits))
                for u in md.unitDefinitions}
    assert units(fmu3.md) == units(fmu2.md)


def test_model_structure_lists_outputs_and_initial_unknowns(fmu3):
    md = fmu3.md
    outputs = {v.name for v in md.modelVariables if v.causality == "output"}
    assert {u.variable.name for u in md.outputs} == outputs
    for u in md.outputs:
        # In Model Exchange the outputs depend on the states and the inputs:
        # no dependencies attribute, i.e. on all knowns.
        assert u.dependencies is None, u.variable.name
    initial = {u.variable.name for u in md.initialUnknowns}
    calculated = {v.name for v in md.modelVariables if v.causality == "calculatedParameter"}
    assert calculated <= initial and outputs <= initial, initial


def test_log_categories_and_default_experiment_are_the_fmi2_ones(fmu3, fmu2):
    assert [c.name for c in fmu3.md.logCategories] == [c.name for c in fmu2.md.logCategories]
    e3, e2 = fmu3.md.defaultExperiment, fmu2.md.defaultExperiment
    assert (e3.startTime, e3.stopTime, e3.tolerance, e3.stepSize) == (e2.startTime, e2.stopTime, e2.tolerance,
                                                                      e2.stepSize)


# ---------------------------------------------------------------------------
# simulate_fmu: FMI 3.0 equals FMI 2.0

STOP = 6.0
VARIANTS = {
    "lc1 constant": {"loadCase": 1},
    "lc1 squirrel cage": {"loadCase": 1, "drive": 2},
    "lc1 slip ring b1 = -3": {"loadCase": 1, "drive": 3},
    "lc1 slip ring b1 = 0": {"loadCase": 1, "drive": 3, "motor.b1": 0.0},
    "lc1 deck on supports": {"loadCase": 1, "preloaded": False},
    "lc1 closing": {"loadCase": 1, "direction": 2},
    "lc2 constant": {"loadCase": 2},
    "lc2 decelerating": {"loadCase": 2, "M1": 3.0},
    "lc2 squirrel cage": {"loadCase": 2, "drive": 2},
    "lc3 smoothed brake": {"loadCase": 3},
    "lc3 constant brake": {"loadCase": 3, "brake.law": 1},
    "lc3 constant brake closing": {"loadCase": 3, "brake.law": 1, "direction": 2},
    "lc3 smoothed c = 0.1": {"loadCase": 3, "brake.c1": 0.1, "brake.c2": 0.1},
    "lc3 low holding capacity": {"loadCase": 3, "brake.law": 1, "brake.Mhold": 5.0},
}


def step_input(name, t_step, before, after, dtype):
    return np.array([(0.0, before), (t_step, before), (t_step, after), (STOP, after)],
                    dtype=[("time", np.float64), (name, dtype)])


INPUTS = {
    "lc1 emergency stop at 3 s": ({"loadCase": 1}, step_input("emergencyStop", 3.0, False, True, np.bool_)),
    "lc1 external drive": ({"loadCase": 1, "drive": 4},
                           np.array([(0.0, 19.11), (STOP, 19.11)], dtype=[("time", np.float64), ("driveTorque", np.float64)])),
    "lc1 load torque step": ({"loadCase": 1}, step_input("loadTorque", 2.0, 0.0, 3.0, np.float64)),
}
CASES = {**{k: (v, None) for k, v in VARIANTS.items()}, **INPUTS}


def simulate(fmu, params, input=None, tol=TOL, **kw):
    return simulate_fmu(fmu.dir, model_description=fmu.md, validate=False, start_time=0.0, stop_time=STOP,
                        relative_tolerance=tol, output_interval=0.01, start_values=params, input=input,
                        output=OUTPUTS, **kw)


@pytest.mark.parametrize("case", list(CASES))
def test_simulate_fmu_peaks_and_outputs_equal_fmi2(fmu3, fmu2, case):
    params, u = CASES[case]
    r2 = simulate(fmu2, params, u)
    r3 = simulate(fmu3, params, u)
    same(r3["peakSpringTorque"][-1], r2["peakSpringTorque"][-1], "peakSpringTorque")
    same(r3["peakTime"][-1], r2["peakTime"][-1], "peakTime")
    same(r3["time"], r2["time"], "time")
    for name in OUTPUTS:
        same(r3[name], r2[name], name)


@pytest.mark.parametrize("case", ["lc1 deck on supports", "lc3 constant brake", "lc1 slip ring b1 = -3",
                                  "lc1 emergency stop at 3 s"])
def test_simulate_fmu_with_early_return_and_event_mode_keeps_the_peaks(fmu3, fmu2, case):
    """FMPy's own master with earlyReturnAllowed and eventModeUsed: extra
    rows at the events, the same peak and the same values on the grid."""
    params, u = CASES[case]
    r2 = simulate(fmu2, params, u)
    r3 = simulate(fmu3, params, u, early_return_allowed=True, use_event_mode=True)
    same(r3["peakSpringTorque"][-1], r2["peakSpringTorque"][-1], "peakSpringTorque")
    same(r3["peakTime"][-1], r2["peakTime"][-1], "peakTime")
    on_grid = np.isin(np.round(r3["time"], 9), np.round(r2["time"], 9))
    assert on_grid.sum() >= len(r2["time"]), "every grid point is recorded"
    # The first row of a grid time: the FMI 2.0 FMU applies an input set at t
    # in the step after t, while in Event Mode fmi3UpdateDiscreteStates
    # applies it at t (FMI 3.0 Event Mode), so a second row at t shows t+.
    grid3 = {}
    for i, t in enumerate(r3["time"]):
        grid3.setdefault(round(t, 9), i)
    idx = [grid3[round(t, 9)] for t in r2["time"]]
    for name in OUTPUTS_REAL:
        same(r3[name][idx], r2[name], name)


# ---------------------------------------------------------------------------
# Early return at the model's events (FMU3Slave)

H = 0.1            # communication step of the PLC-style master
REQUIRED = {"brake held", "brake slips", "lifts off", "lands"}  # issue 11; slip-ring switches: where outputs jump
EARLY_CASES = ["lc1 deck on supports", "lc3 constant brake", "lc3 low holding capacity", "lc3 smoothed brake",
               "lc3 constant brake closing", "lc1 slip ring b1 = -3", "lc1 slip ring b1 = 0"]


def fmi3_run(fmu3, params, stop=STOP, h=H, tol=TOL, **kw):
    on_early_return = kw.pop("on_early_return", None)
    on_event = kw.pop("on_event", None)
    with Slave3(fmu3, **kw) as s:
        s.initialize(params, tol=tol)
        samples, returns = s.run_grid(stop, h, on_early_return=on_early_return, on_event=on_event)
        return samples, returns, s.messages


@pytest.mark.parametrize("case", EARLY_CASES)
def test_without_early_return_allowed_fmi3_steps_like_fmi2(fmu3, fmu2, case):
    samples2, _ = fmi2_run(fmu2, VARIANTS[case], STOP, H, TOL)
    samples3, returns, _ = fmi3_run(fmu3, VARIANTS[case])
    assert returns == []
    same_samples(samples3, samples2, case)


@pytest.mark.parametrize("case", EARLY_CASES)
def test_early_return_at_each_event_at_the_fmi2_logged_time(fmu3, fmu2, case):
    samples2, events = fmi2_run(fmu2, VARIANTS[case], STOP, H, TOL)
    samples3, returns, _ = fmi3_run(fmu3, VARIANTS[case], early_return=True)
    event_times = {t: kind for t, kind, _ in events}
    times = [t for t, _ in returns]
    assert len(times) == len(set(times)), f"one early return per event time: {times}"
    for t, out in returns:
        # lastSuccessfulTime is the event time, bit for bit the one of the log.
        assert t in event_times, f"early return at t = {t!r}, not an event of the FMI 2.0 log {events}"
        kind = event_times[t]
        if kind == "brake held":
            assert out["brakeHeld"] is True and out["w1"] == 0.0, (t, out)
        elif kind == "brake slips":
            assert out["brakeHeld"] is False, (t, out)
        elif kind == "lifts off":
            assert out["onSupports"] is False, (t, out)
        elif kind == "lands":
            assert out["onSupports"] is True, (t, out)
    for t, kind, line in events:
        if kind in REQUIRED:
            assert t in times, f"no early return at '{line}'"
    required = [e for e in events if e[1] in REQUIRED]
    if case.startswith("lc3") or "supports" in case:
        assert required, f"{case}: the reference run has no event: the case tests nothing ({events})"
    # Stepping on from each early return continues exactly, peak included.
    same_samples(samples3, samples2, case)


def test_a_motor_overload_is_logged_as_in_fmi2_and_returns_no_step_early(fmu3, fmu2):
    """A squirrel-cage motor under a load above its breakdown torque pulls
    out and is turned back: the same logEvents lines as the FMI 2.0 FMU's,
    and no early return, since no mode changes there (the run has no other
    event)."""
    params = {"loadCase": 2, "drive": 2, "M2": 25.0}
    _, events2 = fmi2_run(fmu2, params, STOP, H, TOL)
    _, returns, messages = fmi3_run(fmu3, params, early_return=True, logging_on=True)
    lines2 = [line for _, _, line in events2]
    lines3 = [m for _, c, m in messages if c == "logEvents"]
    assert [kind for _, kind, _ in events2] == ["pulls out", "driven backwards"], events2
    assert lines3 == lines2
    assert returns == []


@pytest.mark.parametrize("params", [{"loadCase": 1, "drive": 2, "direction": 2, "preloaded": False},
                                    {"loadCase": 1, "drive": 2, "preloaded": False, "M2": 15.0},
                                    {"loadCase": 1, "drive": 2, "preloaded": False, "M2": 25.0}])
def test_a_motor_overload_in_a_step_that_returns_early_is_logged_by_the_step_that_reaches_it(fmu3, fmu2, params):
    """Squirrel-cage runs whose motor is turned back in a doStep that also
    holds a lift-off or a landing, before it or after it. Each doStep asks
    for the whole rest of the run and returns early at the next event: its
    lines are those of the FMI 2.0 FMU's single step from 0 to the end whose
    times lie in the span it reached, in order, so an overload after the
    early return waits for the step that reaches it."""
    _, events2 = fmi2_run(fmu2, params, STOP, STOP, TOL)
    kinds = [kind for _, kind, _ in events2]
    assert "driven backwards" in kinds and {"lifts off", "lands"} & set(kinds), events2
    with Slave3(fmu3, early_return=True, logging_on=True) as s:
        s.initialize(params, tol=TOL)
        spans, logged = [], []
        while s.t < STOP:
            start, before = s.t, len(s.messages)
            _, _, early, last = s.do_step(STOP - s.t)
            lines = [m for _, c, m in s.messages[before:] if c == "logEvents"]
            spans.append((start, last, early))
            logged.append(lines)
    assert sum(early for _, _, early in spans) >= 1, spans
    # The turn-back lies in a step that returns early at a later event; in
    # the runs that open, an earlier step, which asked for the whole run,
    # returned early at the lift-off before it.
    t_back = next(t for t, kind, _ in events2 if kind == "driven backwards")
    assert any(early and a < t_back < b for a, b, early in spans), (t_back, spans)
    returned_before = any(early and b < t_back for _, b, early in spans)
    assert returned_before == (params.get("direction") != 2), (t_back, spans)
    for (a, b, _), lines in zip(spans, logged):
        want = [line for t, _, line in events2 if a < t <= b or (a == 0.0 and t == 0.0)]
        assert lines == want, f"doStep from {a} to {b}"
    assert [line for lines in logged for line in lines] == [line for _, _, line in events2]


def test_slip_ring_jump_to_the_natural_curve_returns_early(fmu3, fmu2):
    """b1 = -3: the torque jumps where the resistors are all cut out; the
    master sees the jump at its time."""
    _, events = fmi2_run(fmu2, VARIANTS["lc1 slip ring b1 = -3"], STOP, H, TOL)
    natural = [t for t, kind, line in events if "natural motor curve" in line]
    assert natural, events
    _, returns, _ = fmi3_run(fmu3, VARIANTS["lc1 slip ring b1 = -3"], early_return=True)
    assert natural[0] in [t for t, _ in returns]


def test_outputs_at_an_early_return_are_the_state_at_that_time(fmu3):
    """The outputs at an early return are those of the run stepped to that
    time by a communication point placed there (to the stepper's tolerance:
    the internal steps differ), brake held from then on."""
    params = VARIANTS["lc3 constant brake"]
    _, returns, _ = fmi3_run(fmu3, params, early_return=True)
    t_held, at_return = returns[0]
    with Slave3(fmu3) as s:
        s.initialize(params, tol=TOL)
        s.do_step(t_held)
        direct = s.outputs()
    for name in ("phi1", "phi2", "w2", "springTorque", "peakSpringTorque"):
        assert at_return[name] == pytest.approx(direct[name], rel=1e-6, abs=1e-9), name
    assert at_return["brakeHeld"] is True and at_return["w1"] == 0.0


# ---------------------------------------------------------------------------
# Event mode: a PLC reacts at the exact event time

def test_event_mode_plc_trips_the_emergency_stop_at_lift_off(fmu3, fmu2):
    """Deck on supports, the drive lifts it: at lift-off the PLC (in Event
    Mode) reads onSupports and brakeHeld and trips the emergency stop. The
    same reaction through an early return in Step Mode gives the same run;
    the drive torque is zero from the event on."""
    params = VARIANTS["lc1 deck on supports"]
    _, events = fmi2_run(fmu2, params, STOP, H, TOL)
    t_lift = next(t for t, kind, _ in events if kind == "lifts off")
    seen = []

    def plc(s):
        seen.append((s.t, s.get("onSupports"), s.get("brakeHeld")))
        if s.get("onSupports") is False:
            s.set("emergencyStop", True)

    samples_a, returns_a, _ = fmi3_run(fmu3, params, early_return=True, event_mode=True, on_event=plc)
    assert seen and seen[0] == (t_lift, False, False), (seen, t_lift)
    assert returns_a[0][0] == t_lift

    def plc_step_mode(s):
        if s.get("onSupports") is False:
            s.set("emergencyStop", True)

    samples_b, returns_b, _ = fmi3_run(fmu3, params, early_return=True, on_early_return=plc_step_mode)
    same_samples(samples_a, samples_b, "event mode vs step mode")
    for t, out in samples_a:
        if t > t_lift:
            assert out["motorTorque"] == 0.0, (t, out)
    assert any(out["brakeTorque"] != 0.0 for t, out in samples_a if t > t_lift)


def test_event_mode_flags_and_discrete_outputs(fmu3):
    """eventHandlingNeeded comes with each early return at a model event; in
    Event Mode the discrete outputs are readable and unchanged by
    fmi3UpdateDiscreteStates and fmi3EnterStepMode; no time events."""
    with Slave3(fmu3, early_return=True, event_mode=True) as s:
        s.initialize(VARIANTS["lc3 constant brake"], tol=TOL)
        flags, n = None, 0
        while s.t < STOP and n < 50:
            event, terminate, early, last = s.do_step(min(H, STOP - s.t))
            n += 1
            if not event:
                continue
            assert early is True, "an event inside the step comes with an early return"
            s.enterEventMode()
            held, supports = s.get("brakeHeld"), s.get("onSupports")
            flags = s.update_discrete_states()
            assert flags[1] is False, "terminateSimulation"
            assert flags[4] is False, "no time events (nextEventTimeDefined)"
            assert (s.get("brakeHeld"), s.get("onSupports")) == (held, supports)
            s.enterStepMode()
            assert (s.get("brakeHeld"), s.get("onSupports")) == (held, supports)
        assert flags is not None, "no event in a braking run"


def test_event_mode_without_early_return_equals_fmi2(fmu3, fmu2):
    params = VARIANTS["lc3 constant brake"]
    samples2, _ = fmi2_run(fmu2, params, STOP, H, TOL)
    samples3, returns, _ = fmi3_run(fmu3, params, event_mode=True)
    assert returns == []
    same_samples(samples3, samples2, "event mode, no early return")


def test_emergency_stop_set_in_event_mode_entered_by_the_master(fmu3, fmu2):
    """The master plans a discrete input change: it enters Event Mode itself
    (fmi3EnterEventMode at a communication point), sets emergencyStop and
    goes back to Step Mode; this equals FMI 2.0 setting it before the step."""
    params = {"loadCase": 1}
    samples2, _ = fmi2_run(fmu2, params, STOP, H, TOL, inputs_at={3.0: {"emergencyStop": True}})
    with Slave3(fmu3, event_mode=True) as s:
        s.initialize(params, tol=TOL)
        samples, _ = s.run_grid(STOP, H, inputs_at={3.0: {"emergencyStop": True}})
    same_samples(samples, samples2, "emergency stop set in Event Mode")


# ---------------------------------------------------------------------------
# FMU states

def started(fmu3, params=None, t=1.0, **kw):
    s = Slave3(fmu3, **kw)
    s.initialize(params or {"loadCase": 3, "brake.law": 1}, tol=TOL)
    s.run_grid(t, H)
    return s


def test_fmu_state_get_set_and_serialize_continue_bit_for_bit(fmu3):
    with started(fmu3) as s:
        state = s.getFMUState()
        blob = s.serializeFMUState(state)
        s.do_step(0.5)
        s.do_step(0.5)
        at_2 = s.outputs()
        s.setFMUState(state)
        s.t = 1.0
        assert s.status(s.slave.doStep, 1.5, 0.5) == ERROR, "the restored time is 1"
        assert any("fmi3DoStep" in m for _, _, m in s.errors()), s.messages
    with started(fmu3) as s:
        state = s.getFMUState()
        s.do_step(0.5)
        s.do_step(0.5)
        at_2 = s.outputs()
        s.setFMUState(state)
        s.t = 1.0
        s.do_step(0.5)
        s.do_step(0.5)
        assert s.outputs() == at_2
        restored = s.deserializeFMUState(blob)
        s.setFMUState(restored)
        s.t = 1.0
        s.do_step(1.0)
        assert s.outputs()["peakSpringTorque"] == at_2["peakSpringTorque"]
        s.freeFMUState(state)
        s.freeFMUState(restored)


def test_serialized_state_restores_in_a_new_instance(fmu3):
    with started(fmu3) as a:
        blob = a.serializeFMUState(a.getFMUState())
        a.do_step(1.0)
        want = a.outputs()
    with Slave3(fmu3) as b:
        b.initialize({"loadCase": 3, "brake.law": 1}, tol=TOL)
        b.setFMUState(b.deserializeFMUState(blob))
        b.t = 1.0
        b.do_step(1.0)
        assert b.outputs() == want


def test_fmu_state_keeps_early_return_and_event_mode_runs_exact(fmu3):
    """A state got between events restores a run whose early returns and
    events repeat exactly."""
    with started(fmu3, t=0.5, early_return=True, event_mode=True) as s:
        state = s.getFMUState()
        a = s.run_grid(3.0, H)
        s.setFMUState(state)
        s.t = 0.5
        b = s.run_grid(3.0, H)
        assert a[1], "the braking run has events after 0.5 s"
        assert a == b


@pytest.mark.parametrize("how", ["flipped byte", "truncated", "random bytes", "empty"])
def test_corrupt_serialized_states_are_refused(fmu3, how):
    with started(fmu3) as s:
        blob = s.serializeFMUState(s.getFMUState())
        before = s.outputs()
        if how == "flipped byte":
            bad = bytearray(blob)
            bad[len(bad) // 2] ^= 0x10
            bad = bytes(bad)
        elif how == "truncated":
            bad = blob[:-3]
        elif how == "random bytes":
            bad = random.Random(11).randbytes(len(blob))
        else:
            bad = b""
        assert s.status(s.deserializeFMUState, bad) == ERROR
        assert s.errors(), "a message says why"
        assert "fmi3DeserializeFMUState" in s.errors()[-1][2], s.errors()
        assert s.outputs() == before, "nothing changed"


def test_a_state_from_another_parameter_set_is_refused(fmu3):
    with started(fmu3, {"loadCase": 3, "brake.law": 1, "k": 3.0}) as other, started(fmu3) as s:
        foreign = other.serializeFMUState(other.getFMUState())
        own = s.serializeFMUState(s.getFMUState())
        before = s.outputs()
        assert s.status(s.deserializeFMUState, foreign) == ERROR
        (_, _, text), = s.errors()
        assert "k = 3" in text and "k = 2.5" in text, text
        assert s.outputs() == before
        s.setFMUState(s.deserializeFMUState(own))
        s.do_step(0.5)


# ---------------------------------------------------------------------------
# Misuse: every wrong state per function, a wrong token, bad arguments

STATES = ["Instantiated", "InitializationMode", "StepMode", "EventMode", "Terminated"]


def in_state(fmu3, state):
    s = Slave3(fmu3, event_mode=(state == "EventMode"))
    if state != "Instantiated":
        s.enterInitializationMode(tolerance=TOL, startTime=0.0)
    if state in ("StepMode", "EventMode", "Terminated"):
        s.exitInitializationMode()   # with eventModeUsed: now in Event Mode
    if state == "Terminated":
        s.terminate()
    return s


def names_state(message, state):
    squeezed = message.replace(" ", "").lower()
    return state.lower() in squeezed


CALLS = {
    "fmi3DoStep": lambda s: s.slave.doStep(0.0, 0.1),
    "fmi3EnterInitializationMode": lambda s: s.slave.enterInitializationMode(tolerance=TOL, startTime=0.0),
    "fmi3ExitInitializationMode": lambda s: s.slave.exitInitializationMode(),
    "fmi3EnterEventMode": lambda s: s.slave.enterEventMode(),
    "fmi3EnterStepMode": lambda s: s.slave.enterStepMode(),
    "fmi3UpdateDiscreteStates": lambda s: s.slave.updateDiscreteStates(),
    "fmi3Terminate": lambda s: s.slave.terminate(),
}
WRONG = {
    "fmi3DoStep": ["Instantiated", "InitializationMode", "EventMode", "Terminated"],
    "fmi3EnterInitializationMode": ["InitializationMode", "StepMode", "EventMode", "Terminated"],
    "fmi3ExitInitializationMode": ["Instantiated", "StepMode", "EventMode", "Terminated"],
    "fmi3EnterEventMode": ["Instantiated", "InitializationMode", "EventMode", "Terminated"],
    "fmi3EnterStepMode": ["Instantiated", "StepMode", "Terminated"],
    "fmi3UpdateDiscreteStates": ["Instantiated", "StepMode", "Terminated"],
    "fmi3Terminate": ["Instantiated", "InitializationMode", "Terminated"],
}
# Where the standard is not explicit (fmi3EnterStepMode and
# fmi3UpdateDiscreteStates in Initialization Mode, fmi3Set{VariableType} in
# Terminated) the Reference FMUs accept the call, and so does this table.
WRONG_CASES = [(f, st) for f, sts in WRONG.items() for st in sts]


@pytest.mark.parametrize("function,state", WRONG_CASES, ids=[f"{f}-in-{s}" for f, s in WRONG_CASES])
def test_a_call_in_a_wrong_state_is_an_error_naming_function_and_state(fmu3, function, state):
    with in_state(fmu3, state) as s:
        assert s.status(CALLS[function], s) == ERROR, f"{function} in {state}: {s.messages}"
        errors = s.errors()
        assert errors, f"{function} in {state}: no message"
        text = errors[-1][2]
        assert function in text and names_state(text, state), text


def test_exit_initialization_with_event_mode_used_enters_event_mode(fmu3):
    """FMI 3.0 Co-Simulation: fmi3ExitInitializationMode goes to Event Mode
    when eventModeUsed, to Step Mode otherwise (the Reference FMUs'
    fmi3Functions.c; FMPy's and fmusim's masters call
    fmi3UpdateDiscreteStates and fmi3EnterStepMode next)."""
    with in_state(fmu3, "EventMode") as s:
        assert s.status(s.slave.doStep, 0.0, 0.1) == ERROR, "not in Step Mode yet"
    with in_state(fmu3, "EventMode") as s:
        s.update_discrete_states()
        s.enterStepMode()
        s.t = 0.0
        s.do_step(0.1)
    with in_state(fmu3, "StepMode") as s:
        s.t = 0.0
        s.do_step(0.1)


def test_the_independent_variable_is_the_fmus_time(fmu3):
    time = next(v.name for v in fmu3.md.modelVariables if v.causality == "independent")
    seen = []
    with Slave3(fmu3, early_return=True) as s:
        s.initialize({"loadCase": 3, "brake.law": 1}, tol=TOL)
        assert s.get(time) == 0.0
        s.run_grid(2.0, H, on_early_return=lambda sl: seen.append((sl.t, sl.get(time))))
        assert s.get(time) == s.t
    assert seen and all(t == got for t, got in seen), seen


def test_a_too_long_step_is_discarded_with_the_time_reached(fmu3):
    from ctypes import byref
    from fmpy.fmi3 import fmi3Boolean, fmi3Float64
    with in_state(fmu3, "StepMode") as s:
        event, terminate, early, last = fmi3Boolean(), fmi3Boolean(), fmi3Boolean(), fmi3Float64(-1.0)
        status = s.status(s.slave.fmi3DoStep, s.slave.component, 0.0, 1e7, fmi3Boolean(True), byref(event),
                          byref(terminate), byref(early), byref(last))
        assert status == DISCARD, s.messages
        assert 0.0 < last.value < 1e7, last.value
        assert any(c == "logStatusDiscard" for _, c, _ in s.messages), s.messages


def test_a_serialized_fmi2_state_is_refused(fmu3, fmu2):
    from fmi3_support import fmi2_state
    blob = fmi2_state(fmu2, {"loadCase": 3, "brake.law": 1}, 1.0, TOL)
    with started(fmu3) as s:
        before = s.outputs()
        assert s.status(s.deserializeFMUState, blob) == ERROR
        assert s.errors() and "fmi3DeserializeFMUState" in s.errors()[-1][2], s.messages
        assert s.outputs() == before


def test_enter_event_mode_without_event_mode_used_is_an_error(fmu3):
    with in_state(fmu3, "StepMode") as s:
        assert s.status(s.slave.enterEventMode) == ERROR
        assert "fmi3EnterEventMode" in s.errors()[-1][2] and "eventModeUsed" in s.errors()[-1][2], s.messages


def test_start_values_are_readable_in_instantiated(fmu3):
    """FMI 3.0 (unlike 2.0) allows fmi3Get{VariableType} in Instantiated:
    the start values of the model description."""
    with Slave3(fmu3) as s:
        for name, v in s.vars.items():
            if v.start is not None and v.causality in ("parameter", "input"):
                got = s.get(name)
                if v.type == "Boolean":
                    assert got is truth(v.start), name
                else:
                    assert got == float(v.start), name


def test_wrong_instantiation_token_and_empty_name_are_refused_with_a_message(fmu3):
    for token, name, why in [("{00000000-0000-0000-0000-000000000000}", "x", "instantiationToken"),
                             (None, "  ", "instanceName")]:
        s = Slave3(fmu3, token=token, name=name, instantiate=False)
        with pytest.raises(Exception, match="Failed to instantiate"):
            s.instantiate()
        assert s.messages and any(why in m for _, _, m in s.messages), s.messages
        s.slave.freeLibrary()


def test_bad_arguments_are_errors_that_name_the_reason(fmu3):
    v = fmu3.vars
    bad = [
        ("fixed parameter in Step Mode", lambda s: s.set("J1", 0.3), "J1"),
        ("output set", lambda s: s.set("phi1", 1.0), "phi1"),
        ("unknown value reference", lambda s: s.setFloat64([99999], [1.0]), "99999"),
        ("Boolean read as Float64", lambda s: s.getFloat64([v["brakeHeld"].valueReference]), "brakeHeld"),
        ("Float64 read as Boolean", lambda s: s.getBoolean([v["J1"].valueReference]), "J1"),
        ("step from the wrong time", lambda s: s.slave.doStep(0.5, 0.1), "fmi3DoStep"),
        ("zero step", lambda s: s.slave.doStep(0.0, 0.0), "fmi3DoStep"),
        ("negative step", lambda s: s.slave.doStep(0.0, -0.1), "fmi3DoStep"),
        ("NaN step", lambda s: s.slave.doStep(0.0, math.nan), "fmi3DoStep"),
    ]
    for what, call, named in bad:
        with in_state(fmu3, "StepMode") as s:
            assert s.status(call, s) == ERROR, what
            assert s.errors() and named in s.errors()[-1][2], (what, s.messages)


def test_debug_logging_categories(fmu3):
    with in_state(fmu3, "Instantiated") as s:
        assert s.status(s.setDebugLogging, True, ["logNoSuchThing"]) == ERROR
        assert "logNoSuchThing" in s.errors()[-1][2]
    with Slave3(fmu3, logging_on=True) as s:
        s.setDebugLogging(True, ["logEvents"])
        s.initialize({"loadCase": 3, "brake.law": 1}, tol=TOL)
        s.run_grid(3.0, H)
        lines = [m for _, c, m in s.messages if c == "logEvents"]
        assert any("brake held" in m for m in lines), s.messages
        assert all("#" not in m.replace("##", "") for _, _, m in s.messages), \
            "FMI 3.0 logMessage: a single # starts a value reference; escape it as ##"


# ---------------------------------------------------------------------------
# Every parameter domain rule at both sides (the cases of test_reliability.py)

DOMAIN = domain_cases()


@pytest.mark.parametrize("extra,name,value,refused", DOMAIN,
                         ids=[f"{c[1]}={c[2]!r}" + ("+" if c[0] else "") for c in DOMAIN])
def test_every_domain_rule_at_both_sides(fmu3, extra, name, value, refused):
    with Slave3(fmu3) as s:
        for n, x in extra:
            assert s.status(s.set, n, x) == OK, (n, x, s.messages)
        s.enterInitializationMode(tolerance=TOL, startTime=0.0)
        at_set = s.status(s.set, name, value)
        at_exit = s.status(s.exitInitializationMode) if at_set == OK else OK
        errors = s.errors()
        if refused is None:
            assert (at_set, at_exit) == (OK, OK), errors
            assert errors == []
            s.t = 0.0
            s.do_step(0.01)
            return
        status = at_set if refused == SET else at_exit
        assert status == ERROR, f"refused at {refused}: {s.messages}"
        if refused == EXIT:
            assert at_set == OK, "alone the value is fine; the set is checked at exit"
        assert len(errors) == 1, errors
        _, category, line = errors[0]
        assert category == "logStatusError"
        assert name in line and rust_display(value) in line, line
        assert any(r in line for r in ("must be", "need", "not an item", "must be finite")), line


def test_refused_parameters_leave_an_instance_that_resets_and_runs(fmu3):
    with Slave3(fmu3) as s:
        s.set("k", -1.0)
        s.enterInitializationMode(tolerance=TOL, startTime=0.0)
        assert s.status(s.exitInitializationMode) == ERROR
        s.reset()
        assert s.get("k") == 2.5
        s.initialize(tol=TOL)
        s.do_step(0.1)


def test_non_finite_inputs_are_refused_and_a_saved_state_goes_on(fmu3):
    for name in ["loadTorque", "driveTorque"]:
        for x in (math.nan, math.inf, -math.inf):
            with started(fmu3, {"loadCase": 1}, t=0.5) as s:
                state = s.getFMUState()
                s.do_step(0.5)
                want = s.outputs()
                s.setFMUState(state)
                s.t = 0.5
                s.messages.clear()
                assert s.status(s.set, name, x) == ERROR
                assert len(s.errors()) == 1 and name in s.errors()[0][2], s.messages
                s.setFMUState(state)     # fmi3Error: restore a state (or reset)
                s.do_step(0.5)
                assert s.outputs() == want


# ---------------------------------------------------------------------------
# The tolerance of fmi3EnterInitializationMode is the stepper's

@pytest.mark.parametrize("tol", [1e-4, 1e-6, 1e-10, None])
def test_tolerance_is_the_steppers_as_in_fmi2(fmu3, fmu2, tol):
    params = VARIANTS["lc3 smoothed brake"]
    samples2, _ = fmi2_run(fmu2, params, 3.0, H, tol)
    samples3, _, _ = fmi3_run(fmu3, params, stop=3.0, tol=tol)
    same_samples(samples3, samples2, f"tolerance {tol}")


def test_tolerance_changes_the_result(fmu3):
    loose, _, _ = fmi3_run(fmu3, VARIANTS["lc3 smoothed brake"], stop=3.0, tol=1e-3)
    tight, _, _ = fmi3_run(fmu3, VARIANTS["lc3 smoothed brake"], stop=3.0, tol=1e-10)
    a, b = loose[-1][1]["peakSpringTorque"], tight[-1][1]["peakSpringTorque"]
    assert a != b and abs(a - b) < 1e-2 * b, (a, b)
