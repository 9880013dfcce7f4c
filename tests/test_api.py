"""The Python API (``import sprayboom``): each function does what its command does, takes its
settings by name and refuses a wrong one naming it. The co-simulation example of the README
(build, simulate, dose) is run by tests/test_readme.py; here the rest."""

from __future__ import annotations

import inspect
import subprocess
import sys

import numpy as np
import pytest

import sprayboom
from sprayboom.common.errors import InputError, SprayboomError
from sprayboom.cosim.master import simulate_system
from sprayboom.cosim.ssp import read_ssp
from sprayboom.fmubuild.design_file import read_design_file
from sprayboom.studies.dose import DoseError, analyse_dose

TIPS = ["BoomPlant.tip_left", "BoomPlant.tip_right"]


def test_import_sprayboom_is_light_and_names_every_function():
    code = "import sys, sprayboom; print(sorted(m for m in sys.modules if m.startswith(('sprayboom', 'numpy'))))"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "['sprayboom']"
    assert set(sprayboom.__all__) <= set(dir(sprayboom))
    with pytest.raises(AttributeError, match="no attribute 'simulate_fmu'"):
        sprayboom.simulate_fmu


@pytest.mark.parametrize("name", [n for n in sprayboom.__all__ if n != "__version__"])
def test_each_function_is_documented_in_numpy_style_with_units(name):
    function = getattr(sprayboom, name)
    doc = inspect.getdoc(function)
    assert "Parameters\n----------" in doc and "Returns\n-------" in doc, name
    documented = doc.split("Parameters\n----------", 1)[1].split("\n\n", 1)[0].splitlines()
    for parameter in inspect.signature(function).parameters:
        lines = [line for line in documented if line.lstrip("*").startswith(parameter)
                 or f", {parameter} :" in line]
        assert lines, f"{name}: {parameter} is not documented"
        if parameter.endswith(("_s", "_m", "_deg", "_hz")):  # a quantity: its unit in brackets
            assert "[" in lines[0], f"{name}: {parameter} has no unit"


def test_simulate_takes_an_ssp_file_or_a_system_alike(ssp_files):
    by_path = sprayboom.simulate(ssp_files[3], 2.0, 1e-3, outputs=TIPS)
    by_system = sprayboom.simulate(read_ssp(ssp_files[3]), stop_time_s=2.0, step_size_s=1e-3, outputs=TIPS)
    direct = simulate_system(read_ssp(ssp_files[3]), 2.0, 1e-3, outputs=TIPS, progress=False)
    for tip in TIPS:
        np.testing.assert_array_equal(by_path[tip], direct[tip])
        np.testing.assert_array_equal(by_system[tip], direct[tip])
    assert np.abs(direct["BoomPlant.tip_left"]).max() > 1e-4  # the boom moved


def test_simulate_names_a_missing_system_file(tmp_path):
    with pytest.raises(SprayboomError, match="nothing.ssp does not exist"):
        sprayboom.simulate(tmp_path / "nothing.ssp", 1.0)


def test_dose_takes_a_result_or_its_file_and_writes_its_report(ssp_files, tmp_path):
    path = tmp_path / "run.csv"
    sprayboom.simulate(ssp_files[2], 12.0, 1e-3, output=path)
    analysis = sprayboom.dose(path, speed_m_s=1.3889, out_dir=tmp_path / "dose")
    from sprayboom.studies.dose import read_result

    same = analyse_dose(read_result(path), 1.3889)
    assert analysis.metrics.cv_longitudinal == same.metrics.cv_longitudinal > 0
    assert sorted(p.name for p in (tmp_path / "dose").iterdir()) == ["dose.json", "dose.png"]
    with pytest.raises(DoseError, match="has no column 'BoomPlant.x_frame'"):
        sprayboom.dose(read_result(path)[["time", "BoomPlant.tip_left"]], speed_m_s=1.3889)


def test_a_setting_that_does_not_exist_is_named(plant_fmu):
    with pytest.raises(InputError, match="the identification has no setting 'periods'"):
        sprayboom.identify(plant_fmu(2), periods=4)
    with pytest.raises(InputError, match="the design has no setting 'band'.*band_hz"):
        sprayboom.design(None, band=(0.3, 4.0))


def test_a_campaign_is_run_on_a_local_cluster_or_a_scheduler_not_both(tmp_path):
    with pytest.raises(InputError, match="not both"):
        sprayboom.run_campaign(tmp_path / "spec.toml", scheduler="tcp://127.0.0.1:1", workers=2)


def test_the_main_job_refuses_an_output_folder_that_is_a_file(tmp_path):
    (tmp_path / "results").write_text("")
    with pytest.raises(InputError, match="is a file, not a folder"):
        sprayboom.run(tmp_path / "results", quiet=True)


@pytest.mark.slow
def test_identify_and_design_as_the_pipeline_does(plant_fmu, quick_settings, quick_identification, tmp_path):
    """The API's identification at the quick settings is the pipeline's; its design file builds
    the controller FMU."""
    ident = sprayboom.identify(plant_fmu(2), period_s=quick_settings.period_s, n_periods=quick_settings.n_periods,
                               n_extra_periods=quick_settings.n_extra_periods, workers=2, out_dir=tmp_path / "ident")
    for name in ("translation", "rotation"):
        mine, theirs = ident.channel(name).fit, quick_identification.channel(name).fit
        np.testing.assert_array_equal(mine.numerator, theirs.numerator)
        np.testing.assert_array_equal(mine.denominator, theirs.denominator)
    assert (tmp_path / "ident" / "identified_model.json").is_file()
    controller = sprayboom.design(ident, beta_rtol=0.2, out_dir=tmp_path / "design")
    assert controller.loop_check.stable
    assert read_design_file(tmp_path / "design" / "design.json").Ts == controller.settings.Ts == 1e-3
    assert (tmp_path / "design" / "design.md").is_file()
    paths = sprayboom.build_fmus(tmp_path / "fmus", fmi_versions=(3,), platforms=["x86_64-linux"],
                                 controller_design=tmp_path / "design" / "design.json")
    assert sorted(p.name for p in paths) == ["BoomController.fmu", "BoomPlant.fmu", "BoomSuspension.ssp",
                                             "Track.fmu", "Tractor.fmu"]


@pytest.mark.slow
def test_a_campaign_from_its_toml_file(tmp_path):
    spec = tmp_path / "one.toml"
    spec.write_text('[campaign]\nsamples = 1\nseed = 7\nduration = 40.0\ntracks = ["smooth"]\n'
                    '[ranges]\n"BoomPlant.F_coulomb" = [200.0, 300.0]\n', encoding="utf-8")
    table = sprayboom.run_campaign(spec, tmp_path / "out", workers=1)
    assert len(table.rows) == 1 and table.failed_count == 0 and 200.0 <= table.rows[0]["BoomPlant.F_coulomb"] <= 300.0
    assert {"campaign.csv", "campaign.md", "campaign.png"} <= {p.name for p in (tmp_path / "out").iterdir()}
