"""Reliability of the packed FMU through FMPy (issue 5, item 1): every
parameter domain rule of docs/model.md at both sides of its boundary.

A value that is invalid on its own (not finite, not an item of its
enumeration) is refused by fmi2SetReal/fmi2SetInteger; the others by
fmi2ExitInitializationMode, where the set is checked as a whole. Either way
the call returns fmi2Error and the FMU writes exactly one line to the
importer's logger that names the variable, gives its value and states the
rule; the instance can then be freed. Values just inside the domain are
accepted and the model steps.

The logger is FMPy's own proxy (it formats the FMU's printf-style message)
in front of a Python function that records each call.
"""

import math
from ctypes import byref

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy import calloc, free
from fmpy.logging import addLoggerProxy

ERROR = 3
MBD = 19.11  # motor.Mbd default


def mst_pole(sb, mbd=MBD):
    """|a1| < 2 sb  <=>  Mst < 4 Mbd sb / (1 + sb)^2: where the curve gets a pole."""
    return 4 * mbd * sb / (1 + sb) ** 2


def rust_display(x):
    """A number as the FMU's messages print it (README, Reliability): the
    shortest round-trip digits, in exponent form (Rust's `1e-300`) for
    magnitudes below 1e-5 or from 1e16 up."""
    if isinstance(x, int):
        return str(x)
    if math.isnan(x):
        return "NaN"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    if x != 0 and not 1e-5 <= abs(x) < 1e16:
        return np.format_float_scientific(x, unique=True, trim="-", exp_digits=1).replace("e+", "e")
    return np.format_float_positional(x, unique=True, trim="-")


class Instance:
    """One FMU2Slave instance with a recording logger; a context manager
    that frees the instance (and unloads the library) on exit."""

    def __init__(self, md, unzipdir):
        self.md = md
        self.vars = {v.name: v for v in md.modelVariables}
        self.messages = []

        def log(env, name, status, category, message):
            self.messages.append((status, category.decode(), message.decode()))

        # Keep references to the ctypes callbacks for the life of the instance.
        self._log = fmi2CallbackLoggerTYPE(log)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._log
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(self.callbacks))
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName="reliability")
        self.fmu.instantiate(callbacks=self.callbacks)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.fmu.freeInstance()

    def set(self, name, value):
        """fmi2SetReal or fmi2SetInteger by the variable's type; the status."""
        v = self.vars[name]
        try:
            if v.type == "Real":
                self.fmu.setReal([v.valueReference], [float(value)])
            else:
                self.fmu.setInteger([v.valueReference], [int(value)])
        except FMICallException as e:
            return e.status
        return 0

    def call(self, f, *args):
        try:
            f(*args)
        except FMICallException as e:
            return e.status
        return 0

    def errors(self):
        return [m for m in self.messages if m[0] >= ERROR]


SET, EXIT = "set", "exit"


def domain_cases():
    """(extra settings, variable, value, refused at: None / SET / EXIT)."""
    cases = []
    for name in ["J1", "J2", "k", "wn", "brake.c1", "brake.c2", "motor.b0"]:
        cases += [([], name, 0.0, EXIT), ([], name, -1.0, EXIT), ([], name, 1e-9, None)]
    for name in ["c", "brake.Mmax", "brake.Mhold"]:
        cases += [([], name, -1e-300, EXIT), ([], name, 0.0, None)]
    cases += [([], "motor.b1", 1e-300, EXIT), ([], "motor.b1", 0.0, None)]
    cases += [([], "motor.sn", -1e-300, EXIT), ([], "motor.sn", 1.0, EXIT),
              ([], "motor.sn", 0.0, None), ([], "motor.sn", 0.999, None)]
    sb_lo, sb_hi = 1e-9, np.nextafter(1.0, 0.0)
    cases += [([], "motor.sb", 0.0, EXIT), ([], "motor.sb", 1.0, EXIT),
              ([("motor.Mst", 0.5 * mst_pole(sb_lo))], "motor.sb", sb_lo, None),
              ([("motor.Mst", 0.5 * mst_pole(sb_hi))], "motor.sb", float(sb_hi), None)]
    cases += [([], "motor.Mst", 0.0, EXIT), ([], "motor.Mst", MBD, EXIT),
              ([], "motor.Mst", mst_pole(0.4) * (1 + 1e-9), EXIT),
              ([], "motor.Mst", mst_pole(0.4) * (1 - 1e-9), None), ([], "motor.Mst", 1e-9, None),
              ([], "motor.Mbd", 0.0, EXIT)]
    for name in ["J1", "k", "c", "M1", "M2", "w0", "wn", "motor.sb", "brake.Mmax", "brake.c2"]:
        cases += [([], name, x, SET) for x in (math.nan, math.inf, -math.inf)]
    cases += [([], name, -1e6, None) for name in ["M1", "M2", "w0"]]
    for name, n in [("loadCase", 3), ("direction", 2), ("drive", 4), ("brake.law", 2)]:
        cases += [([], name, 0, SET), ([], name, n + 1, SET), ([], name, -2**31, SET)]
        cases += [([], name, i, None) for i in range(1, n + 1)]
    return cases


CASES = domain_cases()


@pytest.mark.parametrize("extra,name,value,refused", CASES,
                         ids=[f"{c[1]}={c[2]!r}" + ("+" if c[0] else "") for c in CASES])
def test_every_domain_rule_at_both_sides_through_the_fmu(model_description, unzipdir, extra, name, value, refused):
    with Instance(model_description, unzipdir) as inst:
        for n, x in extra:
            assert inst.set(n, x) == 0, (n, x, inst.messages)
        assert inst.call(inst.fmu.setupExperiment) == 0
        assert inst.call(inst.fmu.enterInitializationMode) == 0
        at_set = inst.set(name, value)
        at_exit = inst.call(inst.fmu.exitInitializationMode) if at_set == 0 else 0
        errors = inst.errors()
        if refused is None:
            assert (at_set, at_exit) == (0, 0), errors
            assert errors == []
            assert inst.call(inst.fmu.doStep, 0.0, 0.01) == 0, inst.messages
            return
        status = at_set if refused == SET else at_exit
        assert status == ERROR, f"refused at {refused}: {inst.messages}"
        if refused == EXIT:
            assert at_set == 0, "alone the value is fine; the set is checked at exit"
        assert len(errors) == 1, errors
        _, category, line = errors[0]
        assert category == "logStatusError"
        assert name in line, line
        assert rust_display(value) in line, line
        assert any(r in line for r in ("must be", "need", "not an item", "must be finite")), line


def test_refused_parameters_leave_an_instance_that_resets_and_runs(model_description, unzipdir):
    with Instance(model_description, unzipdir) as inst:
        assert inst.set("k", -1.0) == 0
        inst.fmu.setupExperiment()
        inst.fmu.enterInitializationMode()
        assert inst.call(inst.fmu.exitInitializationMode) == ERROR
        assert inst.call(inst.fmu.doStep, 0.0, 0.1) == ERROR, "no step in Error"
        inst.fmu.reset()
        inst.fmu.setupExperiment()
        inst.fmu.enterInitializationMode()
        assert inst.fmu.getReal([inst.vars["k"].valueReference]) == [2.5]
        inst.fmu.exitInitializationMode()
        inst.fmu.doStep(0.0, 0.1)


def test_non_finite_inputs_are_refused_and_change_nothing(model_description, unzipdir):
    with Instance(model_description, unzipdir) as inst:
        inst.fmu.setupExperiment()
        inst.fmu.enterInitializationMode()
        inst.fmu.exitInitializationMode()
        inst.fmu.doStep(0.0, 0.5)
        outputs = [v.valueReference for v in model_description.modelVariables
                   if v.causality == "output" and v.type == "Real"]
        before = inst.fmu.getReal(outputs)
        for name in ["loadTorque", "driveTorque"]:
            for x in (math.nan, math.inf, -math.inf):
                inst.messages.clear()
                assert inst.set(name, x) == ERROR
                assert len(inst.errors()) == 1 and name in inst.errors()[0][2], inst.messages
        assert inst.fmu.getReal(outputs) == before
        inst.fmu.doStep(0.5, 0.5)


def initialised(md, unzipdir, **params):
    inst = Instance(md, unzipdir)
    for name, value in params.items():
        assert inst.set(name, value) == 0
    inst.fmu.setupExperiment()
    inst.fmu.enterInitializationMode()
    inst.fmu.exitInitializationMode()
    inst.fmu.doStep(0.0, 0.5)
    return inst


def test_a_state_from_another_parameter_set_is_refused_once_initialised(model_description, unzipdir):
    with initialised(model_description, unzipdir, k=3.0) as other, initialised(model_description, unzipdir) as inst:
        foreign = other.fmu.serializeFMUstate(other.fmu.getFMUstate())
        own = inst.fmu.serializeFMUstate(inst.fmu.getFMUstate())
        before = inst.fmu.getReal([inst.vars["springTorque"].valueReference])
        assert inst.call(inst.fmu.deSerializeFMUstate, foreign) == ERROR
        (status, category, text), = inst.errors()
        assert "k = 3" in text and "k = 2.5" in text, text
        assert inst.fmu.getReal([inst.vars["springTorque"].valueReference]) == before, "nothing changed"
        # Its own state still restores, and the run goes on.
        inst.fmu.setFMUstate(inst.fmu.deSerializeFMUstate(own))
        inst.fmu.doStep(0.5, 0.5)
