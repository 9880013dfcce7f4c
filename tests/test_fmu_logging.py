"""FMI logging from the shared core: the categories defined once (sprayboom.fmubuild.log_categories) are
those of modelDescription.xml and of SetDebugLogging, and the FMUs log their events under
logEvents when a user turns logging on, and nothing of the kind otherwise."""

from __future__ import annotations

import math

import fmpy
import pytest

from sprayboom.common.errors import FMUError
from sprayboom.cosim.component import Component
from sprayboom.fmubuild.log_categories import LOG_CATEGORIES

VERSIONS = (2, 3)
MODELS = ("BoomPlant", "BoomController", "Track", "Tractor")


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("model", MODELS)
def test_model_description_declares_the_categories(fmu, model, version):
    md = fmpy.read_model_description(str(fmu(model, version)))
    assert [c.name for c in md.logCategories] == list(LOG_CATEGORIES)
    assert [c.description for c in md.logCategories] == list(LOG_CATEGORIES.values())


@pytest.mark.parametrize("version", VERSIONS)
def test_set_debug_logging_names_an_unknown_category(fmu, version):
    with Component(fmu("Track", version)) as c:
        with pytest.raises(FMUError, match=r"unknown log category 'logEverything' \(known: logEvents, "
                                           r"logStatusWarning, logStatusError\)"):
            c._call("setDebugLogging", c.fmu.setDebugLogging, True, ["logEvents", "logEverything"])
        c._call("setDebugLogging", c.fmu.setDebugLogging, True, list(LOG_CATEGORIES))  # all known


def _plant_events(fmu, version, logging_on: bool, categories=None, steps: int = 400) -> list[str]:
    """Drive the left rod into its end stop (setpoint beyond the stroke) and the valve command
    beyond p_valve_max; return the FMU's log."""
    with Component(fmu("BoomPlant", version), logging_on=logging_on) as c:
        if categories is not None:
            c._call("setDebugLogging", c.fmu.setDebugLogging, True, categories)
        c.set_values({"u_left": 0.5})
        c.initialize(0.0)
        for k in range(steps):
            c.do_step(k * 1e-3, 1e-3)
        return list(c.log)


@pytest.mark.parametrize("version", VERSIONS)
def test_plant_logs_mode_changes_end_stops_and_valve_saturation(fmu, version):
    log = _plant_events(fmu, version, logging_on=True)
    text = "\n".join(log)
    assert "mode: instantiated -> initialization mode" in text
    assert "mode: initialization mode -> step mode" in text
    assert "left valve command saturated at p_valve_max" in text
    assert "left rod on its end stop" in text
    assert "right rod on its end stop" not in text  # only the left one was driven
    stop = next(line for line in log if "left rod on its end stop" in line)
    assert stop.startswith("[OK]") and math.isfinite(float(stop.split("t = ")[1].split(" s")[0]))


@pytest.mark.parametrize("version", VERSIONS)
def test_without_logging_on_no_event_reaches_the_host(fmu, version):
    """The end-stop impact saturates an accelerometer: that warning reaches the host whatever the
    logging, the events only with logging on for logEvents."""
    for log in (_plant_events(fmu, version, logging_on=False),
                _plant_events(fmu, version, logging_on=True, categories=["logStatusError"])):
        assert log and all(line.startswith("[Warning]") for line in log), log
        assert "an accelerometer is saturated at a_range = 200 m/s2" in log[0]


@pytest.mark.parametrize("version", VERSIONS)
def test_controller_logs_its_clamp_and_switch(fmu, version):
    with Component(fmu("BoomController", version), logging_on=True) as c:
        c.set_values({"u_max": 1e-6})
        c.initialize(0.0)
        port = c.real_port(["a_left", "a_right"])
        port.values[:] = [50.0, -50.0]
        port.write()
        for k in range(5):
            c.do_step(k * 1e-3, 1e-3)
        c.set_values({"enabled": False})
        c.do_step(5e-3, 1e-3)
        text = "\n".join(c.log)
    assert "controller switched on" in text
    assert "output 1 held at the clamp" in text and "output 2 held at the clamp" in text
    assert "controller switched off" in text


@pytest.mark.parametrize("version", VERSIONS)
def test_track_logs_laps_and_warns_at_the_end_of_a_profile(fmu, version):
    with Component(fmu("Track", version), logging_on=True) as c:
        c.set_values({"speed": 35.0})  # the 35 m rough track in one second
        c.initialize(0.0)
        for k in range(12):
            c.do_step(k * 0.1, 0.1)
        assert any("starts lap 2" in line for line in c.log)
    with Component(fmu("Track", version)) as c:  # warnings reach the host without logging on
        c.set_values({"speed": 35.0, "repeat": False})
        c.initialize(0.0)
        for k in range(25):
            c.do_step(k * 0.1, 0.1)
        warnings = [line for line in c.log if line.startswith("[Warning]")]
    assert len(warnings) == 1 and "passed the end of the profile" in warnings[0]
