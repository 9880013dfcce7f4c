"""The FMI Cross-Check export (``sprayboom cross-check --out DIR``): the repository layout for all
eight FMUs, fmpy's validator of vendor repositories finding no problem, and the reference
results imported back, by our master and by fmpy, matching under fmpy's ``validate_result``."""

from __future__ import annotations

import shutil
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.cross_check.validate_vendor_repo import read_csv
from fmpy.util import read_ref_opt_file

from sprayboom.common.provenance import sprayboom_version
from sprayboom.models.cross_check import (MAX_CSV_BYTES, check_against_reference, export_cross_check, model_folder,
                                          simulate_from_inputs, validate_export)
from sprayboom import cli

MODELS = ("Track", "Tractor", "BoomPlant", "BoomController")
# fmpy.cross_check imports scipy.ndimage.filters, which SciPy deprecates
pytestmark = pytest.mark.filterwarnings("ignore:Please import .* from the `scipy.ndimage` namespace:DeprecationWarning")


@pytest.fixture(scope="module")
def export(fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("xc")
    return out, export_cross_check(out, fmu_dir)


def test_the_layout_holds_every_fmu_with_its_files(export):
    out, exported = export
    assert sorted((e.model, e.fmi_version) for e in exported) == sorted((m, v) for m in MODELS for v in (2, 3))
    for e in exported:
        assert e.folder == out / "fmus" / f"{e.fmi_version}.0" / "cs" / "linux64" / "sprayboom" / sprayboom_version() / e.model
        assert e.folder == model_folder(out, e.model, e.fmi_version)
        files = {p.name for p in e.folder.iterdir()}
        expected = {f"{e.model}.fmu", f"{e.model}_ref.csv", f"{e.model}_ref.opt", "ReadMe.md"}
        assert files == expected | ({f"{e.model}_in.csv"} if e.model != "Track" else set())
        md = fmpy.read_model_description(str(e.fmu))
        assert md.fmiVersion == f"{e.fmi_version}.0"
        inputs = [v.name for v in md.modelVariables if v.causality == "input"]
        outputs = [v.name for v in md.modelVariables if v.causality == "output"]
        if inputs:
            assert list(read_csv(str(e.inputs)).dtype.names) == ["time", *inputs]  # every input, in order
        ref = read_csv(str(e.reference))
        assert ref.dtype.names[0] == "time" and set(ref.dtype.names[1:]) <= set(outputs)
        assert 1 <= len(ref.dtype.names) - 1 <= 10  # the rules' advice: at most 10 variables
        assert e.reference.read_text().splitlines()[0].startswith('"time",')  # quoted names
        opts = read_ref_opt_file(str(e.options))
        assert (opts["StartTime"], opts["StopTime"], opts["StepSize"]) == (0.0, 10.0, 0.001) and "RelTol" in opts
        assert ref["time"][0] == opts["StartTime"] and ref["time"][-1] == pytest.approx(opts["StopTime"])
        for csv in e.folder.glob("*.csv"):
            assert csv.stat().st_size < MAX_CSV_BYTES
        assert f"# {e.model} (FMI {e.fmi_version}.0" in (e.folder / "ReadMe.md").read_text()


def test_fmpys_vendor_repository_validator_finds_no_problem(export, tmp_path):
    out, _ = export
    from fmpy.cross_check.validate_vendor_repo import validate_repo

    fmus, results, problems = validate_repo(str(out))
    assert (fmus, results, problems) == (8, 0, [])  # it counts the 3.0 folders but checks 1.0/2.0 only
    assert validate_export(out) == (8, [])  # ours adds its per-FMU check of the 3.0 folders
    # the validator is not blind: a reference naming a variable the FMU lacks is reported
    broken = tmp_path / "broken"
    shutil.copytree(out, broken)
    for version in ("2.0", "3.0"):
        ref = model_folder(broken, "Tractor", int(version[0])) / "Tractor_ref.csv"
        ref.write_text(ref.read_text().replace('"pitch"', '"pitch_rate"', 1))
    count, problems = validate_export(broken)
    assert count == 8 and len(problems) == 2 and all("pitch_rate" in p for p in problems)


def test_our_master_reimports_every_reference(export):
    _, exported = export
    for e in exported:
        result = simulate_from_inputs(e.folder)
        assert check_against_reference(e.folder, result) is None, e.folder
        ref = read_csv(str(e.reference))
        for name in ref.dtype.names[1:]:  # and exactly: the same master at the same step
            mine = np.interp(ref["time"], result["time"], result[name])
            np.testing.assert_allclose(mine, ref[name], rtol=0, atol=1e-12 * max(1.0, np.abs(ref[name]).max()))
    # The rules' band is generous (10 % of the signal's range around the reference, widened by a
    # running min/max over 2 % of the run): a tip 20 % too large still passes it (measured: 30 %
    # does not), hence the exact comparison above. It is not blind: a tip of the opposite sign fails it.
    plant = next(e for e in exported if e.model == "BoomPlant")
    result = simulate_from_inputs(plant.folder)
    result["tip_left"] *= 1.2
    assert check_against_reference(plant.folder, result) is None
    result["tip_left"] *= -1
    assert "tip_left" in check_against_reference(plant.folder, result)


#: Models whose reference an importer stepping coarser than the reference's step does not
#: reproduce: the controller samples every 1 ms on its grid, and a 16 ms step holds its inputs over
#: 16 samples; the plant, driven by the controller's output, then moves otherwise.
SAMPLED = ("BoomController", "BoomPlant")


def test_fmpy_as_importer_reproduces_the_references(export):
    """As fmpy's cross-check driver runs an FMU (its simulate_fmu with the input CSV, step and
    stop time of the _ref.opt; for co-simulation it then steps at its output interval, 16 ms
    here), and at the reference's step. At the reference's step every FMU reproduces it; at
    16 ms the track and the tractor do, and the sampled controller and the plant it drives do
    not (the ReadMe says to step at StepSize), as the check shows."""
    _, exported = export
    for e in exported:
        opts = read_ref_opt_file(str(e.options))
        ref = read_csv(str(e.reference))
        inputs = read_csv(str(e.inputs)) if e.inputs.is_file() else None
        for interval in (None, opts["StepSize"]):
            result = fmpy.simulate_fmu(str(e.fmu), validate=False, step_size=opts["StepSize"],
                                       stop_time=opts["StopTime"], input=inputs, output=list(ref.dtype.names[1:]),
                                       output_interval=interval)
            problem = check_against_reference(e.folder, result)
            if interval is None and e.model in SAMPLED:
                assert problem is not None and "outside epsilon band" in problem, (e.folder, interval)
            else:
                assert problem is None, (e.folder, interval)


def test_the_command_writes_and_checks_the_export(fmu_dir, tmp_path, capsys):
    out = tmp_path / "xc"
    assert cli.main(["cross-check", "--out", str(out), "--fmu-dir", str(fmu_dir)]) == 0
    printed = capsys.readouterr().out
    assert printed.count("| passed |") == 8 and "8 FMUs, 0 problems" in printed
    assert (model_folder(out, "BoomPlant", 3) / "BoomPlant.fmu").is_file()
