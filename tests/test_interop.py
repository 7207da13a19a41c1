"""Our FMUs in other hosts: fmpy with default settings (DefaultExperiment, whole-period communication steps)."""
from __future__ import annotations

import ctypes
import zipfile
from xml.etree import ElementTree as ET

import fmpy
import pytest
from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                       fmi2CallbackLoggerTYPE)
from fmpy.logging import addLoggerProxy

from pendubot_fmu.fmi.build import fmu_path
from pendubot_fmu.registry import BLOCKS


class Instance:
    """One FMU instance through fmpy, with its log messages kept."""

    def __init__(self, path, **params):
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.messages = []
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=extract(str(path)),
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="x")
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(lambda *a: self.messages.append(a[-1].decode()))
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(ctypes.byref(self.callbacks))
        self.fmu.instantiate(callbacks=self.callbacks, loggingOn=True)
        for name, value in params.items():
            self.fmu.setReal([self.vr[name]], [value])
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def get(self, *names):
        return self.fmu.getReal([self.vr[n] for n in names])

    def close(self):
        self.fmu.freeInstance()


@pytest.mark.parametrize("type_name", sorted(BLOCKS))
def test_simulate_fmu_with_default_settings(fmu_dir, type_name):
    """fmpy.simulate_fmu(fmu) with no arguments: the DefaultExperiment's 10 s, fmpy's output interval
    (the step size doubled until at most 1000 steps: 10 ms, two periods of 5 ms per doStep)."""
    path = fmu_path(fmu_dir, type_name)
    with zipfile.ZipFile(path) as z:
        experiment = ET.fromstring(z.read("modelDescription.xml")).find("DefaultExperiment")
    period = next(v for v in BLOCKS[type_name].all_parameters() if v.name == "period").default
    assert float(experiment.get("stepSize")) == period
    result = fmpy.simulate_fmu(str(path))
    assert len(result) == 1001 and result["time"][-1] == pytest.approx(10.0)


def test_a_communication_step_of_k_periods_is_k_steps_with_held_inputs(fmu_dir):
    path = fmu_path(fmu_dir, "plant")
    one, many = Instance(path, phi0=0.1, psi0=0.2), Instance(path, phi0=0.1, psi0=0.2)
    try:
        for f in (one, many):
            f.fmu.setReal([f.vr["u"]], [0.3])
        one.fmu.doStep(0.0, 0.02)
        for k in range(4):
            many.fmu.doStep(k * 0.005, 0.005)
        names = ("phi", "phid", "psi", "psid")
        assert one.get(*names) == many.get(*names) and one.get("phi") != [0.1]
    finally:
        one.close()
        many.close()


@pytest.mark.parametrize("period, step", [(0.005, 0.0075), (0.025, 0.005), (0.025, 0.03)])
def test_other_communication_steps_are_refused_naming_both(fmu_dir, period, step):
    f = Instance(fmu_path(fmu_dir, "nlc"), period=period)
    try:
        with pytest.raises(Exception, match="fmi2DoStep"):
            f.fmu.doStep(0.0, step)
        assert any(f"communication step {step!r} s is not a whole number of its period {period:g} s" in m
                   for m in f.messages), f.messages
    finally:
        f.close()
