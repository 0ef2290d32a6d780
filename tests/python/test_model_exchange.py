"""Model Exchange of the packed FMI 2.0 FMU, against the Co-Simulation of the
same FMU and the closed forms: FMPy's CVode at rtol 1e-10, and (when they are
present) Reference-FMUs' fmusim with CVODE and the FMU Compliance Checker.

One binary serves both interfaces; the importer's solver integrates the four
mechanical states and locates the nine event indicators, the FMU switches the
modes at the events exactly as its own Co-Simulation engine does.
"""

import math
import os
import re
import subprocess

import numpy as np
import pytest
from ctypes import POINTER, byref, c_double, c_int, c_void_p

from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Model, FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                       fmi2CallbackLoggerTYPE)
from fmpy.logging import addLoggerProxy

from third_party import client_or_skip, read_csv

OUTPUTS = ["peakSpringTorque", "peakTime", "phi1", "phi2", "w1", "w2", "brakeHeld", "onSupports"]
# Variants that meet every switching function: brake stop and hold, brake
# slip, lift-off, the slip-ring steps, the pulse edges of the smoothed brake.
CASES = {
    "opening": {},
    "accelerating": {"loadCase": 2},
    "braking": {"loadCase": 3},
    "braking, weak brake slips": {"loadCase": 3, "brake.Mhold": 6.0},
    "braking, constant brake": {"loadCase": 3, "brake.law": 1},
    "opening from the supports": {"preloaded": False},
    "opening, slip ring": {"drive": 3},
    "closing, squirrel cage": {"direction": 2, "drive": 2},
}
EVENT = re.compile(r"^(.*) at t = ([-+0-9.eE]+) s")


def simulate(unzipdir, fmi_type, start_values, stop_time=10.0, **kw):
    messages = []

    def logger(*args):
        messages.append(args[-1].decode() if isinstance(args[-1], bytes) else str(args[-1]))

    result = simulate_fmu(unzipdir, fmi_type=fmi_type, solver="CVode", relative_tolerance=1e-10, stop_time=stop_time,
                          output_interval=0.01, start_values=start_values, output=OUTPUTS, debug_logging=True,
                          logger=logger, **kw)
    return result, messages


def events(messages):
    """(kind, time) of every logEvents line: 'brake held', 'deck lifts off ...'."""
    out = []
    for m in messages:
        hit = EVENT.match(m)
        if hit:
            out.append((hit.group(1), float(hit.group(2))))
    return out


def test_one_binary_declares_both_interfaces(model_description):
    md = model_description
    assert md.modelExchange is not None and md.coSimulation is not None
    assert md.modelExchange.modelIdentifier == md.coSimulation.modelIdentifier == "MovableBridgePowertrain"
    assert md.numberOfEventIndicators == 9
    states = [d.variable.derivative.name for d in md.derivatives]
    assert states == ["twist", "phi2", "twistRate", "w2"]
    assert [d.variable.name for d in md.derivatives] == ["der(twist)", "der(phi2)", "der(twistRate)", "der(w2)"]
    assert [d.variable.derivative.causality for d in md.derivatives] == ["local", "output", "local", "output"]


def test_the_nominals_in_the_xml_are_the_binarys_for_the_default_parameters(unzipdir, model_description):
    """Each state's `nominal` (written by hand in the one description, and
    carried into FMI 3.0 by its declared type) is what
    fmi2GetNominalsOfContinuousStates gives for the default parameters, to
    the digits written."""
    m = Model(unzipdir, model_description)
    nominals = m.array(m.fmu.getNominalsOfContinuousStates, 4)
    m.close()
    for d, binary in zip(model_description.derivatives, nominals):
        written = d.variable.derivative.nominal
        assert written is not None, f"{d.variable.derivative.name} has no nominal in the XML"
        # Half a unit in the last digit written (and rounding's worth).
        decimals = len(written.split(".")[1]) if "." in written else 0
        assert abs(float(written) - binary) <= 0.5 * 10.0 ** -decimals * (1 + 1e-9), (d.variable.derivative.name, written, binary)


@pytest.mark.parametrize("case", list(CASES))
def test_model_exchange_equals_co_simulation(unzipdir, case):
    """Peaks, peak times, final states and every mode switch time of the
    importer's CVode run equal the FMU's own Co-Simulation run."""
    me, me_log = simulate(unzipdir, "ModelExchange", CASES[case])
    cs, cs_log = simulate(unzipdir, "CoSimulation", CASES[case])
    peak = cs["peakSpringTorque"][-1]
    assert abs(me["peakSpringTorque"][-1] - peak) <= 1e-7 * peak, (me["peakSpringTorque"][-1], peak)
    assert abs(me["peakTime"][-1] - cs["peakTime"][-1]) <= 1e-6
    for name in ("phi1", "phi2", "w1", "w2"):
        a, b = me[name][-1], cs[name][-1]
        assert abs(a - b) <= 1e-6 * max(1.0, abs(b)), (name, a, b)
    assert me["brakeHeld"][-1] == cs["brakeHeld"][-1] and me["onSupports"][-1] == cs["onSupports"][-1]
    # The modes' constraints hold exactly in the outputs of both: a held J1
    # is at rest, the deck on its supports is at rest at phi2 = 0.
    for r in (me, cs):
        held, on = r["brakeHeld"].astype(bool), r["onSupports"].astype(bool)
        assert np.all(r["w1"][held] == 0.0) and np.all(r["w2"][on] == 0.0) and np.all(r["phi2"][on] == 0.0)
    me_events, cs_events = events(me_log), events(cs_log)
    assert [k for k, _ in me_events] == [k for k, _ in cs_events], (me_events, cs_events)
    for (kind, a), (_, b) in zip(me_events, cs_events):
        assert abs(a - b) <= 1e-6, (kind, a, b)


def test_undamped_opening_peaks_at_eq_12(unzipdir):
    p = {"c": 0.0, "w0": 3.0}
    j1, j2, k, m1, m2, w0 = 0.175, 0.117, 2.5, 19.11, 7.35, 3.0
    omega = math.sqrt(k / j1 + k / j2)
    e = j2 / (j1 + j2)
    exact = m2 + e * (m1 - m2) + math.hypot(e * (m1 - m2), k * w0 / omega)
    me, _ = simulate(unzipdir, "ModelExchange", p)
    assert abs(me["peakSpringTorque"][-1] - exact) <= 1e-7 * exact, (me["peakSpringTorque"][-1], exact)


def test_emergency_stop_input_acts_at_the_next_event(unzipdir):
    """emergencyStop from an input signal switched at 3 s: FMPy makes the
    switch a time event; the stop, the hold and the peaks as in CS."""
    signal = np.array([(0.0, False), (3.0, False), (3.0, True), (10.0, True)],
                      dtype=[("time", np.float64), ("emergencyStop", np.bool_)])
    me, me_log = simulate(unzipdir, "ModelExchange", {}, input=signal)
    cs, cs_log = simulate(unzipdir, "CoSimulation", {}, input=signal)
    me_events, cs_events = events(me_log), events(cs_log)
    assert me_events[0][0].startswith("emergency stop") and abs(me_events[0][1] - 3.0) < 1e-9, me_events
    assert [k for k, _ in me_events] == [k for k, _ in cs_events], (me_events, cs_events)
    for (_, a), (_, b) in zip(me_events, cs_events):
        assert abs(a - b) <= 1e-6
    assert abs(me["peakSpringTorque"][-1] - cs["peakSpringTorque"][-1]) <= 1e-7 * cs["peakSpringTorque"][-1]


class Model:
    """The FMU instantiated for Model Exchange through FMPy's low-level API."""

    def __init__(self, unzipdir, model_description, integers=None):
        self.messages = []

        def logger(env, instance, status, category, message):
            self.messages.append(message.decode())

        # Kept on self: ctypes callbacks must outlive the instance.
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(0)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(0)
        addLoggerProxy(byref(self.callbacks))
        self.fmu = FMU2Model(guid=model_description.guid, unzipDirectory=unzipdir,
                             modelIdentifier=model_description.modelExchange.modelIdentifier, instanceName="me")
        self.fmu.instantiate(callbacks=self.callbacks, loggingOn=True)
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        vr = {v.name: v.valueReference for v in model_description.modelVariables}
        for name, value in (integers or {}).items():
            self.fmu.setInteger([vr[name]], [value])
        self.fmu.exitInitializationMode()
        info = self.fmu.newDiscreteStates()
        assert not info[0]
        self.fmu.enterContinuousTimeMode()

    def array(self, call, n):
        """`call` (getContinuousStates, getDerivatives, ...) into n values."""
        out = np.zeros(n)
        call(out.ctypes.data_as(POINTER(c_double)), n)
        return out

    def states(self):
        return self.array(self.fmu.getContinuousStates, 4)

    def set_states(self, x):
        x = np.ascontiguousarray(x, dtype=np.float64)
        self.fmu.setContinuousStates(x.ctypes.data_as(POINTER(c_double)), len(x))

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


def test_nan_states_and_wrong_lengths_are_refused_by_name(unzipdir, model_description):
    m = Model(unzipdir, model_description)
    x = m.states()
    with pytest.raises(FMICallException):
        m.set_states([x[0], float("nan"), x[2], x[3]])
    assert any("phi2 = NaN" in s for s in m.messages), m.messages
    assert list(m.states()) == list(x), "nothing taken from a refused vector"
    with pytest.raises(FMICallException):
        m.array(m.fmu.getDerivatives, 3)
    assert any("the number of derivatives = 3, but the model has 4" in s for s in m.messages), m.messages
    # A Co-Simulation call on a Model Exchange instance (FMPy's FMU2Model has no doStep).
    do_step = m.fmu.dll.fmi2DoStep
    do_step.argtypes, do_step.restype = [c_void_p, c_double, c_double, c_int], c_int
    assert do_step(m.fmu.component, 0.0, 0.1, 1) == 3  # fmi2Error
    assert any("fmi2DoStep" in s and "ContinuousTimeMode" in s for s in m.messages), m.messages
    z = m.array(m.fmu.getEventIndicators, 9)
    assert all(v != 0.0 for v in z) and list(z).count(1.0) == 8, z  # all inactive but the twist rate
    m.close()


def test_fmu_state_get_and_set_in_model_exchange(unzipdir, model_description):
    m = Model(unzipdir, model_description)
    state = m.fmu.getFMUState()
    x0 = list(m.states())
    m.fmu.setTime(0.5)
    m.set_states([1.0, 2.0, 3.0, 4.0])
    assert list(m.states()) == [1.0, 2.0, 3.0, 4.0]
    m.fmu.setFMUState(state)
    assert list(m.states()) == x0
    m.fmu.freeFMUState(state)
    m.close()


def test_a_serialized_model_exchange_state_goes_on_in_another_instance(unzipdir, model_description):
    """A master's rollback across instances: the state of one Model Exchange
    instance, serialized 1 s into the braking run (the brake sliding since
    the pulse's edge), restored into a second instance, gives the same states,
    derivatives, event indicators and outputs there, and both go on alike
    through the brake's stop and hold. A Co-Simulation state and a corrupt
    one are refused with the reason."""
    braking = {"loadCase": 3}
    a, b = Model(unzipdir, model_description, braking), Model(unzipdir, model_description, braking)
    vr = {v.name: v.valueReference for v in model_description.modelVariables}
    reals = [vr[n] for n in ("peakSpringTorque", "peakTime", "w1", "phi2", "brakeTorque")]

    def euler(m, t0, steps, h=1e-3):
        """Explicit Euler with an event iteration at every indicator sign
        change: the time reached and the mode changes met (brake slots)."""
        t, x, z = t0, m.states(), m.array(m.fmu.getEventIndicators, 9)
        modes = 0
        for _ in range(steps):
            d = m.array(m.fmu.getDerivatives, 4)
            t, x = t + h, x + h * d
            m.fmu.setTime(t)
            m.set_states(x)
            z1 = m.array(m.fmu.getEventIndicators, 9)
            if np.any(np.sign(z[:8]) != np.sign(z1[:8])):
                modes += 1
            if np.any(np.sign(z) != np.sign(z1)):
                m.fmu.enterEventMode()
                while m.fmu.newDiscreteStates()[0]:
                    pass
                m.fmu.enterContinuousTimeMode()
                x = m.states()
                z1 = m.array(m.fmu.getEventIndicators, 9)
            m.fmu.completedIntegratorStep()
            z = z1
        return t, modes

    t, before = euler(a, 0.0, 1000)
    assert before >= 1, "test premise: the pulse's edge is passed before the state is taken"
    blob = a.fmu.serializeFMUState(a.fmu.getFMUState())
    b.fmu.setFMUState(b.fmu.deserializeFMUState(blob))
    for name, n in (("getContinuousStates", 4), ("getDerivatives", 4), ("getEventIndicators", 9)):
        assert list(b.array(getattr(b.fmu, name), n)) == list(a.array(getattr(a.fmu, name), n)), name
    assert b.fmu.getReal(reals) == a.fmu.getReal(reals)
    (ta, after), (tb, _) = euler(a, t, 800), euler(b, t, 800)
    assert after >= 1 and a.fmu.getBoolean([vr["brakeHeld"]]) == [True], "test premise: the brake stops and holds after it"
    assert ta == tb and list(a.states()) == list(b.states())
    assert b.fmu.getReal(reals) == a.fmu.getReal(reals)
    # A corrupt state: one byte changed.
    bad = bytearray(blob)
    bad[len(bad) // 2] ^= 0x10
    with pytest.raises(FMICallException):
        b.fmu.deserializeFMUState(bytes(bad))
    assert any("checksum mismatch" in s for s in b.messages), b.messages
    # A Co-Simulation state of the same FMU: not a Model Exchange run.
    cs = FMU2Slave(guid=model_description.guid, unzipDirectory=unzipdir,
                   modelIdentifier=model_description.coSimulation.modelIdentifier, instanceName="cs")
    cs.instantiate()
    cs.setupExperiment(startTime=0.0)
    cs.enterInitializationMode()
    cs.exitInitializationMode()
    cs.doStep(0.0, 0.1)
    cs_blob = cs.serializeFMUState(cs.getFMUState())
    cs.terminate()
    cs.freeInstance()
    with pytest.raises(FMICallException):
        b.fmu.deserializeFMUState(cs_blob)
    assert any("holds a Co-Simulation run, this instance was instantiated for Model Exchange" in s for s in b.messages), b.messages
    a.close()
    b.close()


# -- Third-party importers (skipped with one line when absent) ---------------

@pytest.mark.parametrize("case", ["opening", "braking", "opening from the supports"])
def test_fmusim_cvode_model_exchange_equals_co_simulation(fmu_path, unzipdir, tmp_path, case):
    fmusim = client_or_skip("fmi2/fmusim")
    cmd = [fmusim, "--interface-type", "me", "--solver", "cvode", "--tolerance", "1e-10", "--stop-time", "10",
           "--output-interval", "0.01", "--output-file", str(tmp_path / "out.csv")]
    for name, value in CASES[case].items():
        cmd += ["--start-value", name, str(value).lower()]
    done = subprocess.run(cmd + [fmu_path], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and "ERROR" not in done.stdout + done.stderr, done.stdout + done.stderr
    me = read_csv(tmp_path / "out.csv")
    cs, _ = simulate(unzipdir, "CoSimulation", CASES[case])
    peak = cs["peakSpringTorque"][-1]
    assert abs(me["peakSpringTorque"][-1] - peak) <= 1e-7 * peak, (me["peakSpringTorque"][-1], peak)
    for name in ("phi2", "w1", "w2"):
        assert abs(me[name][-1] - cs[name][-1]) <= 1e-5 * max(1.0, abs(cs[name][-1])), name


def test_fmucheck_model_exchange_reports_nothing(fmu_path, tmp_path):
    check = client_or_skip("fmuchecker/fmuCheck.linux64")
    # fmuCheck integrates with fixed-step Euler (no event location): at
    # h = 1e-4 s its peak is 2e-4 from the exact one.
    done = subprocess.run([check, "-k", "me", "-s", "10", "-h", "1e-4", "-l", "3", "-t", str(tmp_path), "-o", str(tmp_path / "out.csv"),
                           fmu_path], capture_output=True, text=True, timeout=120)
    out = done.stdout + done.stderr
    assert done.returncode == 0, out
    assert re.search(r"0 Warning\(s\)\s+0 Error\(s\)", out), out
    result = read_csv(tmp_path / "out.csv")
    assert abs(result["peakSpringTorque"][-1] - 15.9083451) < 1e-3 * 15.9083451, result["peakSpringTorque"][-1]


def test_the_readme_model_exchange_snippet_prints_what_it_says():
    import sys
    root = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
    readme = open(os.path.join(root, "README.md")).read()
    start = readme.index("## Model Exchange: the powertrain inside your own solver")
    part = readme[start:readme.index("\n## ", start)]
    code = re.search(r"```python\n(.*?)```", part, re.S).group(1)
    out = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    claimed = re.search(r"This prints `([^`]*)`", part).group(1)
    assert claimed in out.stdout, (claimed, out.stdout)
