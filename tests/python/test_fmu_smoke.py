"""Smoke test of the packed FMU through FMPy: the model description
validates, and the C API behaves as FMI 2.0 Co-Simulation wants (calling
sequence, causality rules, parameter validation with its log message,
calculated parameters, FMU states, discarded steps, logging, exports).

Run after `cargo build -p packaging --release` (scripts/build_fmu.sh)."""

import math
import os
import re
import shutil
import subprocess
import zipfile
from ctypes import byref

import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2LastSuccessfulTime, fmi2Terminated)
from fmpy.logging import addLoggerProxy
from fmpy.validation import validate_fmu

ROOT = os.path.join(os.path.dirname(__file__), "..", "..")
FMU = os.path.join(ROOT, "target", "fmu", "MovableBridgePowertrain.fmu")

ERROR, FATAL, DISCARD = 3, 4, 2

FMI2_CS_FUNCTIONS = """
fmi2GetTypesPlatform fmi2GetVersion fmi2SetDebugLogging fmi2Instantiate fmi2FreeInstance
fmi2SetupExperiment fmi2EnterInitializationMode fmi2ExitInitializationMode fmi2Terminate fmi2Reset
fmi2GetReal fmi2GetInteger fmi2GetBoolean fmi2GetString fmi2SetReal fmi2SetInteger fmi2SetBoolean fmi2SetString
fmi2GetFMUstate fmi2SetFMUstate fmi2FreeFMUstate fmi2SerializedFMUstateSize fmi2SerializeFMUstate
fmi2DeSerializeFMUstate fmi2GetDirectionalDerivative fmi2SetRealInputDerivatives fmi2GetRealOutputDerivatives
fmi2DoStep fmi2CancelStep fmi2GetStatus fmi2GetRealStatus fmi2GetIntegerStatus fmi2GetBooleanStatus
fmi2GetStringStatus""".split()
FMI2_ME_FUNCTIONS = """
fmi2EnterEventMode fmi2NewDiscreteStates fmi2EnterContinuousTimeMode fmi2CompletedIntegratorStep fmi2SetTime
fmi2SetContinuousStates fmi2GetDerivatives fmi2GetEventIndicators fmi2GetContinuousStates
fmi2GetNominalsOfContinuousStates""".split()


@pytest.fixture(scope="module")
def fmu():
    if not os.path.exists(FMU):
        pytest.fail(f"{FMU} missing: run `cargo build -p packaging --release` (scripts/build_fmu.sh does)")
    md = read_model_description(FMU)
    return md, extract(FMU)


class Slave:
    """An FMU2Slave with a logger that records (status, category, message)."""

    def __init__(self, fmu, logging_on=False, name="smoke"):
        md, unzipdir = fmu
        self.md = md
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.messages = []

        def logger(env, instance, status, category, message):
            self.messages.append((status, category.decode(), message.decode()))

        # Kept on self: ctypes callbacks must outlive the instance.
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(0)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(0)
        addLoggerProxy(byref(self.callbacks))
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(callbacks=self.callbacks, loggingOn=logging_on)

    def __getattr__(self, name):
        return getattr(self.fmu, name)

    def real(self, *names):
        return self.fmu.getReal([self.vr[n] for n in names])

    def set_real(self, **values):
        self.fmu.setReal([self.vr[n] for n in values], list(values.values()))

    def initialize(self, start=0.0, **values):
        self.fmu.setupExperiment(startTime=start)
        self.fmu.enterInitializationMode()
        if values:
            self.set_real(**values)
        self.fmu.exitInitializationMode()

    def error_messages(self):
        return [m for s, c, m in self.messages if s == ERROR and c == "logStatusError"]

    def close(self):
        self.fmu.freeInstance()


def expect_status(status, call):
    with pytest.raises(FMICallException) as info:
        call()
    assert info.value.status == status


def test_validate_reports_no_problems():
    assert validate_fmu(FMU) == []


def test_fmu_layout():
    with zipfile.ZipFile(FMU) as z:
        docs = os.path.join(os.path.dirname(__file__), "..", "..", "modelDescription", "documentation")
        figures = ["documentation/" + f for f in os.listdir(docs) if f != "index.html"]
        assert sorted(z.namelist()) == sorted(["binaries/linux64/MovableBridgePowertrain.so",
                                               "binaries/win64/MovableBridgePowertrain.dll",
                                               "documentation/index.html", "modelDescription.xml"] + figures)
        for f in figures:
            assert f.split("/")[1] in z.read("documentation/index.html").decode(), f"{f} shown by index.html"
        doc = z.read("documentation/index.html").decode()
        assert "<!-- VARIABLES -->" not in doc and "<code>rule.PhiZeta</code>" in doc


def test_every_fmi2_function_is_exported(fmu):
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("nm not installed")
    so = os.path.join(fmu[1], "binaries", "linux64", "MovableBridgePowertrain.so")
    out = subprocess.run([nm, "-D", "--defined-only", so], check=True, capture_output=True, text=True).stdout
    exported = {line.split()[-1] for line in out.splitlines() if line.strip()}
    assert set(FMI2_CS_FUNCTIONS + FMI2_ME_FUNCTIONS) <= exported
    assert not {s for s in exported if s.startswith("fmi2")} - set(FMI2_CS_FUNCTIONS + FMI2_ME_FUNCTIONS)


def test_calculated_parameters_follow_model_md(fmu):
    s = Slave(fmu)
    J1, J2, k, c, wn, sn = 0.2, 0.15, 3.0, 0.08, 90.0, 0.05
    s.setupExperiment(startTime=0)
    s.set_real(J1=J1, J2=J2, k=k, c=c, wn=wn, **{"motor.sn": sn})
    s.enterInitializationMode()
    names = ["epsilon", "omega", "zeta", "motor.wSync", "rule.omega", "rule.zeta", "rule.PhiZeta",
             "rule.nen", "rule.damped"]
    got = dict(zip(names, s.real(*names)))
    omega = math.sqrt(k / J1 + k / J2)
    e = J2 / (J1 + J2)
    rule_zeta = c / (2 * math.sqrt(k * J2))
    phi_zeta = 1 + math.exp(-math.pi * rule_zeta)
    # Load case 1, constant drive, w0 = 0: Ma = M1 - M2, Z = -pi z.
    M1, M2 = 19.11, 7.35
    Ma = M1 - M2
    expected = {
        "epsilon": e,
        "omega": omega,
        "zeta": (c / J1 + c / J2) / (2 * omega),
        "motor.wSync": wn / (1 - sn),
        "rule.omega": math.sqrt(k / J2),
        "rule.zeta": rule_zeta,
        "rule.PhiZeta": phi_zeta,
        "rule.nen": M2 + e * Ma + 0.9 * abs(e * Ma),
        "rule.damped": M2 + phi_zeta * e * Ma,
    }
    for n in names:
        assert got[n] == pytest.approx(expected[n], rel=1e-12), n
    s.exitInitializationMode()
    assert dict(zip(names, s.real(*names))) == got, "calculated parameters are fixed"
    s.close()


def test_calculated_parameters_that_overflow_are_refused_naming_them(fmu):
    """Data each finite can overflow what is computed from them: an inf read
    back with status OK would be nonsense. c = 1e308 overflows zeta (and a
    run from it fails at its first step): refused at exit, naming zeta, and
    not readable in initialization mode. M1 = 1e200 does not overflow the
    rules: they are linear in M1 for w0 = 0 (model.md §5), so rule.nen is
    the default's with M1 scaled."""
    s = Slave(fmu)
    s.setupExperiment(startTime=0)
    s.enterInitializationMode()
    s.set_real(c=1e308)
    expect_status(ERROR, lambda: s.real("zeta"))
    expect_status(ERROR, s.fmu.exitInitializationMode)
    errors = s.error_messages()
    assert len(errors) == 2 and all("zeta = inf" in m and "overflows" in m for m in errors), errors
    s.close()
    M1, M2, e = 1e200, 7.35, 0.117 / (0.175 + 0.117)
    s = Slave(fmu)
    s.initialize(M1=M1)
    nen, damped = s.real("rule.nen", "rule.damped")
    assert nen == pytest.approx(M2 + 1.9 * e * (M1 - M2), rel=1e-14)
    assert math.isfinite(damped) and damped > e * M1
    assert s.error_messages() == []
    s.close()


def test_wrong_state_call_is_an_error_naming_function_and_state(fmu):
    s = Slave(fmu)
    expect_status(ERROR, lambda: s.doStep(0.0, 0.1))
    assert any("fmi2DoStep" in m and "Instantiated" in m for m in s.error_messages()), s.messages
    s.initialize()
    expect_status(ERROR, lambda: s.setupExperiment(startTime=0))
    expect_status(ERROR, lambda: s.set_real(J1=0.3))  # fixed parameter after initialization
    assert "J1 is a fixed parameter" in s.error_messages()[-1]
    s.doStep(0.0, 0.1)  # the refused calls changed nothing
    s.close()


def test_bad_parameter_is_refused_at_exit_initialization_with_one_message(fmu):
    s = Slave(fmu)
    s.setupExperiment(startTime=0)
    s.enterInitializationMode()
    s.set_real(J1=-1.0)
    expect_status(ERROR, s.exitInitializationMode)
    errors = s.error_messages()
    assert len(errors) == 1, s.messages
    assert "J1" in errors[0] and "-1" in errors[0] and "> 0" in errors[0], errors[0]
    assert s.real("J1") == [-1.0]  # Error state: values readable for debugging
    expect_status(ERROR, lambda: s.doStep(0.0, 0.1))
    s.reset()  # Error -> Instantiated with the start values
    s.initialize()
    assert s.real("J1") == [0.175]
    s.close()


def test_values_are_checked_at_set_and_get(fmu):
    s = Slave(fmu)
    vr = s.vr
    expect_status(ERROR, lambda: s.setInteger([vr["loadCase"]], [4]))
    assert "not an item of enumeration LoadCase" in s.error_messages()[-1]
    expect_status(ERROR, lambda: s.set_real(k=float("nan")))
    expect_status(ERROR, lambda: s.set_real(driveTorque=float("inf")))
    expect_status(ERROR, lambda: s.setReal([vr["phi1"]], [1.0]))
    expect_status(ERROR, lambda: s.setReal([99999], [1.0]))
    s.setInteger([vr["loadCase"], vr["drive"]], [2, 3])
    s.setBoolean([vr["preloaded"]], [False])
    s.initialize()
    assert s.getInteger([vr["loadCase"], vr["drive"]]) == [2, 3]
    assert s.getBoolean([vr["preloaded"]]) == [False]
    expect_status(ERROR, lambda: s.getReal([vr["brakeHeld"]]))
    assert "use fmi2GetBoolean" in s.error_messages()[-1]
    expect_status(ERROR, lambda: s.getInteger([vr["J1"]]))
    expect_status(ERROR, lambda: s.getString([vr["J1"]]))
    assert s.getString([]) == []
    s.close()


def test_outputs_readable_in_initialization_mode(fmu):
    s = Slave(fmu)
    s.setupExperiment(startTime=0)
    s.enterInitializationMode()
    # Load case 1, preloaded: the shaft carries M2 at t = 0.
    assert s.real("springTorque", "w1", "w2") == pytest.approx([7.35, 0.0, 0.0])
    s.set_real(M2=5.0)
    assert s.real("springTorque") == pytest.approx([5.0])
    s.exitInitializationMode()
    assert s.real("springTorque") == pytest.approx([5.0])
    s.close()


def test_fmu_state_get_set_and_serialize(fmu):
    s = Slave(fmu)
    s.initialize()
    for i in range(10):
        s.doStep(i * 0.1, 0.1)
    state = s.getFMUstate()
    blob = s.serializeFMUstate(state)
    for i in range(10, 20):
        s.doStep(i * 0.1, 0.1)
    at_2 = s.real("phi1", "w1", "peakSpringTorque")
    s.setFMUstate(state)
    expect_status(ERROR, lambda: s.doStep(2.0, 0.1))  # back at t = 1
    for i in range(10, 20):
        s.doStep(i * 0.1, 0.1)
    assert s.real("phi1", "w1", "peakSpringTorque") == at_2
    restored = s.deSerializeFMUstate(blob)
    s.setFMUstate(restored)
    assert s.getRealStatus(fmi2LastSuccessfulTime) == pytest.approx(1.0)
    corrupt = bytearray(blob)
    corrupt[len(corrupt) // 2] ^= 0x10
    expect_status(ERROR, lambda: s.deSerializeFMUstate(bytes(corrupt)))
    expect_status(ERROR, lambda: s.deSerializeFMUstate(blob[:-3]))
    s.freeFMUstate(state)
    s.freeFMUstate(restored)
    s.close()


def test_too_long_step_is_discarded_at_a_consistent_time(fmu):
    # At the default tolerance 1e7 s now completes (the quiet run goes over to
    # the implicit pair, issue 12); at 1e-10 it still uses up the step budget.
    s = Slave(fmu)
    s.fmu.setupExperiment(tolerance=1e-10, startTime=0.0)
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()
    expect_status(DISCARD, lambda: s.doStep(0.0, 1e7))
    t = s.getRealStatus(fmi2LastSuccessfulTime)
    assert 0.0 < t < 1e7
    assert s.getBooleanStatus(fmi2Terminated) is False  # shorter steps would do
    assert any(c == "logStatusDiscard" and "fmi2LastSuccessfulTime" in m for _, c, m in s.messages)
    expect_status(ERROR, lambda: s.doStep(t, 0.1))  # StepFailed: restore a state first
    s.terminate()
    s.close()


def test_events_are_logged_only_with_debug_logging(fmu):
    for logging_on in (False, True):
        s = Slave(fmu, logging_on=logging_on)
        s.initialize()
        s.doStep(0.0, 0.5)
        s.setBoolean([s.vr["emergencyStop"]], [True])
        s.doStep(0.5, 1.0)
        events = [m for st, c, m in s.messages if c == "logEvents"]
        assert bool(events) == logging_on, s.messages
        if logging_on:
            assert any("emergency stop" in m for m in events)
        s.close()
    s = Slave(fmu)
    expect_status(ERROR, lambda: s.setDebugLogging(True, ["logNoSuchThing"]))
    s.setDebugLogging(True, ["logEvents"])
    s.close()


# A squirrel-cage motor stalled against the closed deck, where its torque
# rises with its speed more than the damping takes out, swings on its own
# (tests/physics/tolerance.rs, seed 39's case 2).
SELF_EXCITED = {"J1": 0.019484245225576954, "J2": 0.11263973297568335, "k": 24.768277560760236,
                "c": 0.6150521978402108, "M1": -18.166322340616777, "M2": 13.887610158928847,
                "wn": 2.5229145212349198, "motor.Mst": 1.4972237257015253, "motor.Mbd": 6.5281556882353975,
                "motor.sb": 0.34175834641389075, "motor.b0": 13.158214890092614,
                "motor.b1": -5.976525782333128}


def test_a_self_excited_swing_is_logged_once_where_it_is_recognised(fmu):
    """The run tells the engineer why it steps to a tighter target from
    some point on: one logEvents line, at the second swing that kept its
    size (0.48 s: this drive line forgets within 0.86 periods, so two tell
    the cycle), through the importer's logger."""
    s = Slave(fmu, logging_on=True)
    s.fmu.setInteger([s.vr["direction"], s.vr["drive"]], [2, 2])
    s.fmu.setBoolean([s.vr["preloaded"]], [False])
    s.set_real(**SELF_EXCITED)
    s.initialize()
    for i in range(40):
        s.doStep(0.05 * i, 0.05)
    lines = [m for st, c, m in s.messages if c == "logEvents"]
    swings = [m for m in lines if "shaft swings on its own" in m]
    assert len(swings) == 1, lines
    t = float(re.search(r"from t = (\S+) s", swings[0]).group(1))
    assert 0.45 < t < 0.5 and "hundredth of its error target" in swings[0], swings
    assert not any("deck" in m or "brake" in m for m in lines), "the swing is no mode change"
    w1, = s.real("w1")
    assert -2.5 < w1 < 5.0, w1
    s.close()


def test_a_motor_that_cannot_carry_its_load_logs_its_pull_out_and_its_turn_back(fmu):
    """At nominal speed under 25 N.m, above the breakdown torque of 19.11,
    the squirrel-cage motor slows through its breakdown speed and later
    through standstill: one logEvents line each, in the step that holds
    it, at the time an independent integration of docs/model.md's
    equations (scipy's DOP853) finds."""
    from scipy.integrate import solve_ivp
    s = Slave(fmu, logging_on=True)
    s.fmu.setInteger([s.vr["loadCase"], s.vr["drive"]], [2, 2])
    s.set_real(M2=25.0)
    s.initialize()
    h, seen = 0.05, []
    for i in range(100):
        before = len(s.messages)
        s.doStep(h * i, h)
        seen += [(h * i, m) for st, c, m in s.messages[before:] if c == "logEvents"]
    s.close()
    assert [m.split(" at t = ")[0] for _, m in seen] == ["motor pulls out", "motor driven backwards"], seen

    p = {"J1": 0.175, "J2": 0.117, "k": 2.5, "c": 0.054, "M2": 25.0, "wn": 102.1,
         "Mst": 11.76, "Mbd": 19.11, "sb": 0.40, "sn": 0.03}
    w_sync = p["wn"] / (1 - p["sn"])
    a1 = (p["Mst"] * (1 + p["sb"] ** 2) - 2 * p["Mbd"] * p["sb"]) / (p["Mbd"] - p["Mst"])
    b = p["Mst"] * (1 + a1 + p["sb"] ** 2)

    def rhs(_, y):
        theta, w1, w2 = y
        slip = 1 - w1 / w_sync
        ms = p["k"] * theta + p["c"] * (w1 - w2)
        md = b * slip / (slip ** 2 + a1 * slip + p["sb"] ** 2)
        return [w1 - w2, (md - ms) / p["J1"], (ms - p["M2"]) / p["J2"]]

    for (step_start, line), level in zip(seen, [(1 - p["sb"]) * w_sync, 0.0]):
        t = float(re.search(r"at t = (\S+) s", line).group(1))
        assert step_start < t <= step_start + h, seen
        if level:
            assert abs(float(re.search(r"\(w1 = (\S+) rad/s\)", line).group(1)) - level) < 1e-9 * level, line

        def crossing(_, y):
            return y[1] - level
        crossing.terminal, crossing.direction = True, -1
        ref = solve_ivp(rhs, (0, 5), [p["M2"] / p["k"], p["wn"], p["wn"]], method="DOP853", rtol=1e-12,
                        atol=1e-12, events=crossing)
        t_ref, = ref.t_events[0]
        slope = rhs(t_ref, ref.y_events[0][0])[1]
        # The speed error the default tolerance (1e-6) allows, in time.
        assert abs(t - t_ref) < 10 * 1e-6 * p["wn"] / abs(slope), (line, t_ref)


def test_an_emergency_stop_above_the_smoothed_pulse_says_the_brake_may_never_act(fmu):
    """Closing under the deck's weight at full speed, the default smoothed
    brake gives no torque (its pulse B(v) is negative from just below wn
    up, model.md §4) and nothing slows J1: the emergency stop's line says
    so, with the window's upper edge, where B(v) = 0 by the formula."""
    s = Slave(fmu, logging_on=True)
    s.fmu.setInteger([s.vr["loadCase"], s.vr["direction"]], [3, 2])
    s.initialize()
    for i in range(20):
        s.doStep(0.5 * i, 0.5)
        assert s.real("brakeTorque") == [0.0]
    w1, = s.real("w1")
    s.close()
    assert w1 < -102.1, w1
    line, = [m for st, c, m in s.messages if c == "logEvents"]
    assert line.startswith("emergency stop at t = 0 s: drive off, brake on, but J1 slides faster than "), line
    assert line.endswith("the brake acts only once the speed falls below that edge, and may never"), line
    edge = float(re.search(r"faster than (\S+) rad/s", line).group(1))
    c1 = c2 = 1.0
    pulse = lambda v: 2 / math.pi * (math.atan(c1 * v) - math.atan(c2 * (v - 102.1))) - 1
    assert abs(pulse(edge)) < 1e-12 and pulse(edge - 1e-3) > 0 > pulse(edge + 1e-3), edge


def test_log_lines_print_tiny_and_huge_numbers_in_exponent_form(fmu):
    """A slip-ring motor under 25 N.m turns back at once: its first branch
    change comes 3e-13 s into the run, which plain digits would print with
    29 of them; a refused c = -1e-300 would take 300."""
    s = Slave(fmu, logging_on=True)
    s.fmu.setInteger([s.vr["drive"]], [3])
    s.initialize(M2=25.0)
    s.doStep(0.0, 1.0)
    s.close()
    lines = [m for st, c, m in s.messages if c == "logEvents"]
    times = [float(t) for t in re.findall(r"at t = (\S+) s", " ".join(lines))]
    assert lines and 0 < times[0] < 1e-5 and "e-" in lines[0], lines
    s = Slave(fmu)
    s.setupExperiment(startTime=0)
    s.enterInitializationMode()
    s.set_real(c=-1e-300)
    expect_status(ERROR, s.fmu.exitInitializationMode)
    lines += s.error_messages()
    s.close()
    assert "c must be finite and >= 0 (got -1e-300)" in lines[-1], lines
    for line in lines:
        assert not re.search(r"\d{20}", line) and len(line) < 400, line


def test_instantiate_refuses_unknown_type_wrong_guid_and_missing_name(fmu):
    md = fmu[0]
    s = Slave(fmu)  # for its library and logger
    me = s.fmi2Instantiate(b"me", 0, md.guid.encode(), b"", byref(s.callbacks), 0, 0)
    assert me is not None, "one binary serves Model Exchange too"
    s.fmi2FreeInstance(me)
    cases = [(b"other", 2, md.guid, "neither fmi2ModelExchange nor fmi2CoSimulation"),
             (b"cs", 1, "{00000000-0000-0000-0000-000000000000}", "does not match"),
             (b"  ", 1, md.guid, "instanceName")]
    for name, fmu_type, guid, why in cases:
        component = s.fmi2Instantiate(name, fmu_type, guid.encode(), b"", byref(s.callbacks), 0, 0)
        assert component is None
        assert why in s.error_messages()[-1], s.messages
    assert s.fmi2Instantiate(b"x", 1, md.guid.encode(), b"", None, 0, 0) is None  # no callbacks
    s.close()


def test_instances_are_independent(fmu):
    a, b = Slave(fmu, name="a"), Slave(fmu, name="b")
    a.initialize(M2=5.0)
    b.initialize()
    a.doStep(0.0, 0.5)
    b.doStep(0.0, 0.5)
    assert a.real("springTorque") != b.real("springTorque")
    a.close()
    b.doStep(0.5, 0.5)
    b.close()


def test_simulate_load_case_1_completes():
    result = simulate_fmu(FMU, stop_time=3.0, output=["springTorque", "peakSpringTorque", "peakTime", "w1"])
    assert result["time"][-1] == pytest.approx(3.0)
    # Constant drive from rest, preloaded: the undamped peak M2 + 2 e (M1 - M2)
    # bounds the damped one, which lies above the static M2.
    e = 0.117 / (0.175 + 0.117)
    peak = result["peakSpringTorque"][-1]
    assert 7.35 < peak < 7.35 + 2 * e * (19.11 - 7.35)
    assert max(abs(result["springTorque"])) <= peak + 1e-9
    assert result["w1"][-1] > 0
