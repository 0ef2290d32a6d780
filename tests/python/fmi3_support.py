"""What the FMI 3.0 tests share: where the FMUs are, an FMU3Slave driver that
sets and gets variables by name with the type the model description gives,
records every log message and steps the way a PLC-coupling master does
(early return, event mode), and the FMI 2.0 FMU as the reference of the
same core (its values and its logEvents times).

Nothing here knows a value reference or a type: both come from the FMU's
modelDescription.xml as FMPy reads it, so the same driver also runs the
Reference FMUs (tests/python/test_fmi3_drivers.py checks it on BouncingBall).
"""

import os
import re
from ctypes import byref

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Slave

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
FMU2_PATH = os.path.join(ROOT, "target", "fmu", "MovableBridgePowertrain.fmu")
FMU3_PATH = os.path.join(ROOT, "target", "fmu", "fmi3", "MovableBridgePowertrain.fmu")

OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4

# The FMU's outputs as the tests compare them (docs/interface.md names).
OUTPUTS_REAL = ["phi1", "phi2", "w1", "w2", "springTorque", "shaftTorque", "motorTorque",
                "brakeTorque", "peakSpringTorque", "peakTime"]
OUTPUTS_BOOL = ["brakeHeld", "onSupports"]
OUTPUTS = OUTPUTS_REAL + OUTPUTS_BOOL


def require(path):
    """The packed FMU at `path`; a missing FMU fails the test (never skips)."""
    if not os.path.isfile(path):
        pytest.fail(f"{path} is missing: pack the FMUs first with "
                    f"`cargo build --locked -p packaging --release` (scripts/test.sh does)", pytrace=False)
    return path


def clients_dir():
    """The third-party clients folder (fmusim, Reference FMUs): $FMI_CLIENTS,
    else ../shared/clients beside the repository; None when absent."""
    d = os.environ.get("FMI_CLIENTS") or os.path.join(ROOT, "..", "shared", "clients")
    return os.path.abspath(d) if os.path.isdir(d) else None


def reference_fmu3(name):
    """A Reference FMU (FMI 3.0) from the clients folder, or skip with the reason."""
    d = clients_dir()
    path = d and os.path.join(d, "reference-fmus", "fmi3", f"{name}.fmu")
    if not path or not os.path.isfile(path):
        pytest.skip(f"Reference FMU {name}.fmu not found: set FMI_CLIENTS or provide ../shared/clients")
    return path


class Unpacked:
    """An FMU read and extracted once (or a folder already unpacked, then
    `into` is unused): its model description, its folder and its variables
    by name."""

    def __init__(self, path, into):
        self.path = path
        if os.path.isdir(path):
            self.md = read_model_description(os.path.join(path, "modelDescription.xml"), validate=False)
            self.dir = path
        else:
            self.md = read_model_description(path, validate=False)
            self.dir = extract(path, unzipdir=into)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.outputs = [v.name for v in self.md.modelVariables if v.causality == "output"]


# FMI 3.0 accessors by variable type. Enumerations are Int64 in FMI 3.0
# (the standard's "Variable types" table: fmi3GetInt64/fmi3SetInt64).
_GET = {"Float64": "getFloat64", "Int32": "getInt32", "Int64": "getInt64", "Enumeration": "getInt64",
        "Boolean": "getBoolean"}
_SET = {"Float64": "setFloat64", "Int32": "setInt32", "Int64": "setInt64", "Enumeration": "setInt64",
        "Boolean": "setBoolean"}
_CAST = {"Float64": float, "Int32": int, "Int64": int, "Enumeration": int, "Boolean": bool}


class Slave3:
    """One FMI 3.0 Co-Simulation instance through fmpy.fmi3.FMU3Slave with a
    recording logger. `status(f, *args)` calls and returns the status instead
    of raising; `messages` holds (status, category, text) of every log call."""

    def __init__(self, fmu, early_return=False, event_mode=False, logging_on=False, token=None,
                 name="fmi3test", instantiate=True):
        self.fmu_ = fmu
        self.vars = fmu.vars
        self.messages = []
        self.t = None
        self.slave = FMU3Slave(guid=fmu.md.guid if token is None else token, unzipDirectory=fmu.dir,
                               modelIdentifier=fmu.md.coSimulation.modelIdentifier, instanceName=name)
        self.early_return, self.event_mode = early_return, event_mode
        self.logging_on = logging_on
        if instantiate:
            self.instantiate()

    def _log(self, env, status, category, message):
        self.messages.append((status, category.decode(errors="replace"), message.decode(errors="replace")))

    def instantiate(self):
        self.slave.instantiate(loggingOn=self.logging_on, eventModeUsed=self.event_mode,
                               earlyReturnAllowed=self.early_return, logMessage=self._log)

    def __getattr__(self, name):
        return getattr(self.slave, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.free()

    def free(self):
        if self.slave.component:
            self.slave.freeInstance()
            self.slave.component = None

    # -- values by name ----------------------------------------------------
    def type_of(self, name):
        return self.vars[name].type

    def set(self, name, value):
        v = self.vars[name]
        getattr(self.slave, _SET[v.type])([v.valueReference], [_CAST[v.type](value)])

    def get(self, name):
        v = self.vars[name]
        return getattr(self.slave, _GET[v.type])([v.valueReference])[0]

    def get_many(self, names):
        return {n: self.get(n) for n in names}

    def status(self, f, *args, **kwargs):
        """The status of a call that may fail (FMPy raises for Discard and worse)."""
        try:
            f(*args, **kwargs)
        except FMICallException as e:
            return e.status
        return OK

    def errors(self):
        return [m for m in self.messages if m[0] >= ERROR]

    # -- life cycle ----------------------------------------------------------
    def initialize(self, params=None, tol=None, start=0.0, stop=None, inputs=None):
        """Start values in Instantiated, tolerance and times with
        fmi3EnterInitializationMode, inputs in Initialization Mode; then Step
        Mode (through Event Mode and fmi3UpdateDiscreteStates when event mode
        is used, as the standard's state machine has it)."""
        for n, x in (params or {}).items():
            self.set(n, x)
        self.slave.enterInitializationMode(tolerance=tol, startTime=start, stopTime=stop)
        for n, x in (inputs or {}).items():
            self.set(n, x)
        self.slave.exitInitializationMode()
        if self.event_mode:
            self.update_discrete_states()
            self.slave.enterStepMode()
        self.t = start
        return self

    def update_discrete_states(self):
        """fmi3UpdateDiscreteStates until no further update is needed; the
        flags of the last call."""
        for _ in range(100):
            flags = self.slave.updateDiscreteStates()
            if not flags[0]:
                return flags
        raise AssertionError("fmi3UpdateDiscreteStates keeps asking for another update")

    def do_step(self, h):
        """One fmi3DoStep from self.t; advances self.t to lastSuccessfulTime
        (= t + h unless the FMU returned early). Returns (eventHandlingNeeded,
        terminateSimulation, earlyReturn, lastSuccessfulTime)."""
        r = self.slave.doStep(currentCommunicationPoint=self.t, communicationStepSize=h)
        event, terminate, early, last = r
        if early:
            assert self.early_return, "earlyReturn = true without earlyReturnAllowed"
            assert self.t <= last < self.t + h, (self.t, h, last)
            self.t = last
        else:
            self.t = self.t + h
        return r

    def set_inputs(self, values):
        """Inputs at a communication point; with event mode used, in Event
        Mode (the master plans a discrete change: fmi3EnterEventMode)."""
        if self.event_mode:
            self.slave.enterEventMode()
        for name, x in values.items():
            self.set(name, x)
        if self.event_mode:
            self.update_discrete_states()
            self.slave.enterStepMode()

    def run_grid(self, stop, h, on_early_return=None, on_event=None, inputs_at=None, max_returns=1000):
        """Steps to the grid points i*h after the current time up to stop, like a PLC-coupled
        master: after an early return it steps on to the same grid point;
        with event mode it enters Event Mode when the FMU asks, calls
        on_event(self) there (read discrete outputs, set inputs), updates the
        discrete states and goes back to Step Mode. inputs_at maps a grid
        time to {name: value} set there. Returns the samples at the grid
        points [(t, outputs)] and the early returns [(t, outputs)]."""
        samples, returns = [], []
        n = int(round(stop / h))
        inputs_at = {round(t, 9): x for t, x in (inputs_at or {}).items()}
        for i in range(int(round(self.t / h)) + 1, n + 1):  # from the current grid point on
            target = i * h
            if round(self.t, 9) in inputs_at:
                self.set_inputs(inputs_at.pop(round(self.t, 9)))
            while True:
                event, terminate, early, last = self.do_step(target - self.t)
                assert not terminate, f"terminateSimulation at t = {last}"
                if self.event_mode and event:
                    self.slave.enterEventMode()
                    if on_event:
                        on_event(self)
                    self.update_discrete_states()
                    self.slave.enterStepMode()
                elif event:
                    raise AssertionError("eventHandlingNeeded = true without eventModeUsed")
                if not early:
                    break
                returns.append((self.t, self.outputs()))
                assert len(returns) <= max_returns, "early returns do not end"
                if on_early_return:
                    on_early_return(self)
            samples.append((target, self.outputs()))
        return samples, returns

    def outputs(self, names=None):
        return self.get_many(names or self.fmu_.outputs)


# ---------------------------------------------------------------------------
# The FMI 2.0 FMU of the same core, as the reference.

EVENT_LINE = re.compile(r"(?:at|from) t = (\S+) s")  # "from" for a recognised cycle


def event_kind(message):
    """The kind of a logEvents line of the FMI 2.0 FMU."""
    for kind in ("emergency stop", "brake held", "brake slips", "lifts off", "lands", "drive law switches",
                 "stick-slip cycles", "swings on its own", "bounces on its supports", "pulls out", "overhauled",
                 "driven backwards"):
        if kind in message:
            return kind
    raise AssertionError(f"unknown logEvents line: {message}")


def fmi2_state(fmu2, params, t, tol):
    """A serialized FMU state of the FMI 2.0 FMU at time t (one step)."""
    from fmpy.fmi2 import FMU2Slave
    s = FMU2Slave(guid=fmu2.md.guid, unzipDirectory=fmu2.dir,
                  modelIdentifier=fmu2.md.coSimulation.modelIdentifier, instanceName="fmi2state")
    s.instantiate()
    for n, x in params.items():
        var = fmu2.vars[n]
        (s.setReal if var.type == "Real" else s.setInteger)([var.valueReference], [x])
    s.setupExperiment(tolerance=tol, startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    s.doStep(0.0, t)
    blob = s.serializeFMUstate(s.getFMUstate())
    s.freeInstance()
    return blob


def fmi2_run(fmu2, params, stop, h, tol, inputs_at=None):
    """The FMI 2.0 FMU stepped on the grid i*h with logEvents on: the samples
    at the grid points and the events [(t, kind, line)]; inputs_at maps a
    grid time to {name: value} set before the step that starts there."""
    from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, \
        fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE
    from fmpy.logging import addLoggerProxy
    messages = []

    def log(env, name, status, category, message):
        messages.append((status, category.decode(), message.decode()))

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(log)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(0)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(0)
    addLoggerProxy(byref(callbacks))
    s = FMU2Slave(guid=fmu2.md.guid, unzipDirectory=fmu2.dir,
                  modelIdentifier=fmu2.md.coSimulation.modelIdentifier, instanceName="fmi2reference")
    s.instantiate(callbacks=callbacks, loggingOn=True)
    s.setDebugLogging(True, ["logEvents"])
    v = fmu2.vars

    def set2(name, value):
        var = v[name]
        if var.type == "Real":
            s.setReal([var.valueReference], [float(value)])
        elif var.type == "Boolean":
            s.setBoolean([var.valueReference], [bool(value)])
        else:
            s.setInteger([var.valueReference], [int(value)])

    def get2(name):
        var = v[name]
        if var.type == "Real":
            return s.getReal([var.valueReference])[0]
        if var.type == "Boolean":
            return bool(s.getBoolean([var.valueReference])[0])
        return s.getInteger([var.valueReference])[0]

    for n, x in params.items():
        set2(n, x)
    s.setupExperiment(tolerance=tol, startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    samples, t = [], 0.0
    n = int(round(stop / h))
    for i in range(1, n + 1):
        for name, x in (inputs_at or {}).get(round(t, 12), {}).items():
            set2(name, x)
        s.doStep(t, i * h - t)
        t = i * h
        samples.append((t, {name: get2(name) for name in OUTPUTS}))
    s.terminate()
    s.freeInstance()
    events = []
    for status, category, line in messages:
        if category == "logEvents":
            m = EVENT_LINE.search(line)
            assert m, line
            events.append((float(m.group(1)), event_kind(line), line))
    return samples, events
