"""The command line shows a user's mistake as one line on stderr with exit status 1, never a
traceback; a bug in our code keeps its traceback."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from sprayboom.common.errors import InputError, SprayboomError, one_line
from sprayboom import cli
from sprayboom.build_command import main as build_main

ROOT = Path(__file__).resolve().parents[1]


def one_error_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


def test_a_design_file_in_utf16_is_one_line_naming_the_file(tmp_path, capsys):
    from sprayboom.fmubuild.build import model_inputs

    path = tmp_path / "design.json"
    path.write_text(json.dumps(model_inputs("BoomController").design.to_document()), encoding="utf-16")
    assert cli.main(["build", "--out", str(tmp_path / "out"), "--model", "BoomController",
                     "--controller", str(path)]) == 1
    line = one_error_line(capsys.readouterr().err)
    assert line.startswith("sprayboom: error:") and str(path) in line and "not UTF-8" in line
    assert build_main(["--out", str(tmp_path / "out"), "--controller", str(path)]) == 1
    assert str(path) in one_error_line(capsys.readouterr().err)


def test_an_output_path_that_is_a_folder_is_one_line_before_anything_runs(ssp_files, tmp_path, capsys):
    folder = tmp_path / "results"
    folder.mkdir()
    assert cli.main(["simulate", str(ssp_files[2]), "--stop-time", "0.01", "--output", str(folder)]) == 1
    line = one_error_line(capsys.readouterr().err)
    assert f"--output {folder} is a folder" in line
    assert capsys.readouterr().out == ""  # refused before the simulation started
    (tmp_path / "a_file").write_text("")
    assert cli.main(["run", "--out", str(tmp_path / "a_file")]) == 1
    assert "is a file, not a folder" in one_error_line(capsys.readouterr().err)


def test_a_non_numeric_set_value_names_the_variable(ssp_files, tmp_path, capsys):
    out = tmp_path / "never.csv"
    assert cli.main(["simulate", str(ssp_files[2]), "--stop-time", "0.01", "--output", str(out),
                     "--set", "Track.speed=abc"]) == 1
    line = one_error_line(capsys.readouterr().err)
    assert "Track.speed = 'abc' is not a valid Float64 value" in line
    assert not out.exists()
    assert cli.main(["identify", "--out", str(tmp_path / "ident"), "--set", "F_coulomb=lots"]) == 1
    assert "BoomPlant.F_coulomb = 'lots'" in one_error_line(capsys.readouterr().err)


def test_an_fmu_error_with_its_log_is_one_line(ssp_files, tmp_path, capsys):
    assert cli.main(["simulate", str(ssp_files[2]), "--stop-time", "0.01", "--output", str(tmp_path / "x.csv"),
                     "--set", "BoomPlant.d_rod=0.05"]) == 1
    line = one_error_line(capsys.readouterr().err)
    assert "BoomPlant" in line and "d_rod = 0.05 m must be smaller than d_piston = 0.04 m" in line


def test_a_bug_keeps_its_traceback(monkeypatch):
    def broken(args):
        raise ZeroDivisionError("a bug, not a user error")

    monkeypatch.setattr(cli, "simulate_command", broken)
    with pytest.raises(ZeroDivisionError):
        cli.main(["simulate", "any.ssp", "--output", "x.csv"])


def test_every_layer_error_is_a_sprayboom_error():
    from sprayboom.common import errors
    from sprayboom.controller.linear_systems import PlantStructureError
    from sprayboom.fmubuild.design_file import DesignFileError
    from sprayboom.fmubuild.variables import VariableTableError
    from sprayboom.identification.excitation import ExcitationError
    from sprayboom.identification.rational import FitError, UnstableFitError
    from sprayboom.identification.periods import FRFError, NotSteadyError
    from sprayboom.models.profiles import ProfileError
    from sprayboom.plant.parameters import ParameterError

    layer_classes = [errors.InputError, errors.BuildError, errors.FMUError, errors.SystemDescriptionError,
                     errors.ModelError, errors.IdentificationError, errors.SynthesisError, errors.RobustnessError,
                     errors.StudyError]
    specific = [PlantStructureError, DesignFileError, VariableTableError, ExcitationError, FitError,
                UnstableFitError, FRFError, NotSteadyError, ProfileError, ParameterError]
    for cls in layer_classes + specific:
        assert issubclass(cls, SprayboomError), cls


def test_one_line_joins_continuation_lines():
    assert one_line(InputError("first\n  FMU log:\n    [Error] x")) == "first | FMU log: | [Error] x"


def test_the_build_script_shows_one_line_too(tmp_path):
    result = subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), "--out", str(tmp_path), "--model",
                             "BoomPlant", "--controller", str(tmp_path / "missing.json")],
                            capture_output=True, text=True, cwd=ROOT)
    assert result.returncode == 1
    assert "none of the models built (BoomPlant) takes a design file" in one_error_line(result.stderr)
