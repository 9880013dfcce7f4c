"""Our Tractor FMU inside a foreign one, with the inputs and outputs in other units: the same
tractor in m or in mm (``units.json`` beside the script, read when the FMU is built and when it
runs), for the tests of SSP unit conversion. The inner FMU (``Tractor.fmu``, a project file of
the build) runs through fmpy in the foreign FMU's Python; each do_step passes the host's
communication point on, so the inner FMU sees the host's clock as it is."""

import json
import shutil
import tempfile
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

#: foreign name -> (our Tractor's name, quantity)
INPUTS = {"groundFL": ("z_fl", "length"), "groundFR": ("z_fr", "length"), "groundRL": ("z_rl", "length"),
          "groundRR": ("z_rr", "length")}
OUTPUTS = {"surge": ("x_mount", "length"), "surgeRate": ("v_mount", "speed"), "yaw": ("psi_mount", "angle"),
           "yawRate": ("r_mount", "angular_rate")}


def units(resources: str) -> dict:
    """quantity -> [unit name, factor into SI, {base unit: exponent}] from units.json."""
    return json.loads((Path(resources) / "units.json").read_text())


class InnerTractor:
    """Our Tractor FMU, driven in SI units, its values crossing in the foreign units."""

    def __init__(self, resources: str, instance_name: str):
        self.units = units(resources)
        self.folder = tempfile.mkdtemp(prefix="inner_tractor_")
        fmu = str(Path(resources) / "Tractor.fmu")
        md = read_model_description(fmu)
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.fmi3 = md.fmiVersion.startswith("3")
        slave = FMU3Slave if self.fmi3 else FMU2Slave
        self.fmu = slave(guid=md.guid, unzipDirectory=extract(fmu, self.folder),
                         modelIdentifier=md.coSimulation.modelIdentifier, instanceName=instance_name)
        self.fmu.instantiate()

    def factor(self, quantity: str) -> float:
        return self.units[quantity][1]

    def start(self, start_time: float) -> None:
        if self.fmi3:
            self.fmu.enterInitializationMode(startTime=start_time)
        else:
            self.fmu.setupExperiment(startTime=start_time)
            self.fmu.enterInitializationMode()

    def set_inputs(self, values: dict) -> None:
        """values: foreign name -> value in the foreign unit."""
        names = [n for n in INPUTS if n in values]
        si = [values[n] * self.factor(INPUTS[n][1]) for n in names]
        vrs = [self.vr[INPUTS[n][0]] for n in names]
        (self.fmu.setFloat64 if self.fmi3 else self.fmu.setReal)(vrs, si)

    def outputs(self) -> dict:
        """foreign name -> value in the foreign unit."""
        vrs = [self.vr[OUTPUTS[n][0]] for n in OUTPUTS]
        si = (self.fmu.getFloat64 if self.fmi3 else self.fmu.getReal)(vrs)
        return {n: v / self.factor(OUTPUTS[n][1]) for n, v in zip(OUTPUTS, si)}

    def exit_initialization(self) -> None:
        self.fmu.exitInitializationMode()

    def step(self, t: float, h: float) -> None:
        self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self.folder, ignore_errors=True)


class WrapsInnerTractor:
    """The life cycle both foreign slaves share (put before the pythonfmu slave class): the inner
    Tractor made at initialization, its outputs following the inputs at once (as our Tractor's
    do: ``_refresh`` after each set), stepped at the host's communication points."""

    def enter_initialization_mode(self):
        self.inner = InnerTractor(self.resources, self.instance_name)
        self.inner.start(self.start_time)  # outputs once the host has set the inputs

    def _refresh(self):
        self.inner.set_inputs({n: getattr(self, n) for n in INPUTS})
        for name, value in self.inner.outputs().items():
            setattr(self, name, value)

    def exit_initialization_mode(self):
        self.inner.exit_initialization()
        self._refresh()

    def do_step(self, current_time, step_size):
        self.inner.set_inputs({n: getattr(self, n) for n in INPUTS})
        self.inner.step(current_time, step_size)
        for name, value in self.inner.outputs().items():
            setattr(self, name, value)
        return True

    def terminate(self):
        if self.inner is not None:
            self.inner.close()
            self.inner = None
