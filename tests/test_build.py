"""build_fmu.py: what goes into an FMU, and that bad input stops the build with a clear message."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from sprayboom.build_command import main as build_main
from sprayboom.fmubuild.variables import VariableTableError, fmu_src_dir, parse_model_table

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("version, platform", [(2, "linux64"), (3, "x86_64-linux")])
def test_fmu_holds_binary_sources_and_description(plant_fmu, version, platform):
    with zipfile.ZipFile(plant_fmu(version)) as z:
        names = set(z.namelist())
    assert "modelDescription.xml" in names
    assert f"binaries/{platform}/BoomPlant.so" in names
    for source in ("sources/fmu_core.c", "sources/model.c", "sources/model_variables.c",
                   f"sources/fmi{version}_api.c"):
        assert source in names
    assert f"sources/fmi{5 - version}_api.c" not in names
    assert ("sources/buildDescription.xml" in names) == (version == 3)


def test_only_fmi_functions_are_exported(plant_fmu, tmp_path):
    with zipfile.ZipFile(plant_fmu(2)) as z:
        z.extract("binaries/linux64/BoomPlant.so", tmp_path)
    out = subprocess.run(["nm", "-D", "--defined-only", str(tmp_path / "binaries/linux64/BoomPlant.so")],
                         capture_output=True, text=True, check=True).stdout
    exported = {line.split()[-1] for line in out.splitlines() if " T " in line}
    assert exported, out
    assert all(name.startswith("fmi2") for name in exported), sorted(exported)
    assert "fmi2DoStep" in exported and "fmi2GetDirectionalDerivative" in exported


def test_script_builds_into_out_dir(tmp_path):
    result = subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), "--out", str(tmp_path), "--model",
                             "BoomPlant", "--fmi-version", "3"], capture_output=True, text=True, cwd=ROOT)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "fmi3" / "BoomPlant.fmu").is_file()
    assert "built" in result.stdout


def test_c_error_stops_the_build_with_the_compiler_message(tmp_path, monkeypatch, capsys):
    src = tmp_path / "fmu_src"
    shutil.copytree(fmu_src_dir(), src)
    model = src / "BoomPlant" / "model.c"
    model.write_text(model.read_text() + "\nint broken(void) { return undeclared_symbol; }\n")
    monkeypatch.setenv("SPRAYBOOM_FMU_SRC", str(src))
    assert build_main(["--out", str(tmp_path / "out"), "--model", "BoomPlant", "--fmi-version", "2"]) == 1
    err = capsys.readouterr().err
    assert "undeclared_symbol" in err and "error" in err
    assert not (tmp_path / "out" / "fmi2" / "BoomPlant.fmu").exists()


def test_malformed_table_is_refused_naming_file_and_entry(tmp_path):
    path = tmp_path / "variables.toml"
    good = '[model]\nname = "M"\n[parameters.k]\nstart = 1.0\ndescription = "gain"\nsource = "test"\n'
    parse_model_table(good, path)
    cases = {
        '[model]\nname = "M"\n[parameters.k]\nstart = 1.0\ndescription = "gain"\n': "source",
        '[model]\nname = "M"\n[parameters.k]\nstart = 1.0\nunit = "furlong"\ndescription = "d"\nsource = "s"\n': "furlong",
        '[model]\nname = "M"\n[parameters.k]\nstart = 1.0\ncolour = 3\ndescription = "d"\nsource = "s"\n': "colour",
        '[model]\nname = "M"\n[outputs.y]\ndescription = "d"\ndepends_on = ["nothing"]\n': "nothing",
        '[model]\nname = "M"\n[parameters.k]\nstart = \n': "not valid TOML",
    }
    for text, word in cases.items():
        with pytest.raises(VariableTableError) as info:
            parse_model_table(text, path)
        assert str(path) in str(info.value) and word in str(info.value)


def test_docs_are_generated_from_the_table(tmp_path):
    assert build_main(["--docs", str(tmp_path)]) == 0
    text = (tmp_path / "BoomPlant.md").read_text()
    assert "| `F_coulomb` |" in text and "DESIGN: 150-400 N" in text


def test_committed_docs_match_the_tables(tmp_path):
    """docs/ is generated; this fails when a table changed without `python build_fmu.py --docs docs/`."""
    assert build_main(["--docs", str(tmp_path)]) == 0
    for generated in tmp_path.glob("*.md"):
        committed = ROOT / "docs" / generated.name
        assert committed.is_file(), f"{committed} missing: run python build_fmu.py --docs docs/"
        assert committed.read_text() == generated.read_text(), f"{committed} is stale"


_TABLE = """
[model]
name = "Limits"

[parameters.h]
start = {start}
{unit}
{limits}
description = "a step"
source = "test"
"""


@pytest.mark.parametrize("start, limits, words", [
    ("1e-3", "min = 1e-2", "start 0.001 is below min = 0.01"),
    ("1e-3", "max = 1e-4", "start 0.001 is above max = 0.0001"),
    ("1e-3", "min = 1.0\nmax = 0.5", "min = 1.0 is above max = 0.5"),
    ("1e-3", "positive = true\nmax = 0.0", "positive = true, but max = 0.0"),
    ("0.0", "positive = true", "start 0.0 must be > 0"),
    ("1e-3", "min = nan", "'min' = nan must be a finite number"),
    ('"x"', "min = 1", "'min' is only for Float64 and Int32 variables, not String"),
])
def test_limit_declarations_are_checked_against_each_other_and_the_start(tmp_path, start, limits, words):
    path = tmp_path / "variables.toml"
    text = _TABLE.format(start=start, limits=limits, unit="" if start.startswith('"') else 'unit = "s"')
    with pytest.raises(VariableTableError, match=re.escape(words)) as info:
        parse_model_table(text, path)
    assert str(path) in str(info.value) and "[parameters.h]" in str(info.value)


def test_steps_and_sample_periods_declare_their_limits():
    """The FMUs refuse a solver_step or Ts outside these (doStep's sub-step limit needs them)."""
    from sprayboom.fmubuild.build import model_inputs

    for model, name in (("BoomPlant", "solver_step"), ("Tractor", "solver_step"), ("BoomController", "Ts")):
        v = model_inputs(model).table.variable(name)
        assert v.min is not None and v.max is not None and 0 < v.min < v.start <= v.max, (model, name)


def test_a_design_sample_period_outside_the_declared_range_is_refused(tmp_path, capsys):
    import json

    doc = json.loads((fmu_src_dir() / "BoomController" / "default_design.json").read_text())
    doc["Ts"] = 1e-9
    path = tmp_path / "fast.json"
    path.write_text(json.dumps(doc))
    assert build_main(["--out", str(tmp_path / "out"), "--model", "BoomController", "--controller", str(path)]) == 1
    assert "start 1e-09 (from the design file) is below min = 1e-06" in capsys.readouterr().err
