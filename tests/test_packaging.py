"""sprayboom as a package: ``python -m build`` makes an sdist and, from it, a wheel; installed
non-editable into a fresh virtual environment, it builds the FMUs and simulates from a folder
outside the source tree, and installs nothing but ``sprayboom``.

The fresh environment has no pip packages of its own: the test environment's site-packages is
appended to its path by a ``.pth`` file after the wheel is installed (so pip sees an empty
environment), which gives it numpy, fmpy and the rest without a download. Its own
site-packages comes first, so ``import sprayboom`` is the wheel's; the test checks that.
Measured here: 28 s for the module on a quiet machine (the sdist and the wheel: 2 s).
"""

from __future__ import annotations

import csv
import os
import shutil
import site
import subprocess
import sys
import sysconfig
import tarfile
import tomllib
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
VERSION = PYPROJECT["project"]["version"]
#: What never goes into a distribution: environments, results and build leftovers of the tree.
UNTRACKED = shutil.ignore_patterns(".git", ".venv", "results", "build", "dist", "*.egg-info", "__pycache__",
                                   ".pytest_cache")


def run(argv: list[str | Path], cwd: Path, env: dict[str, str] | None = None, ok: bool = True):
    done = subprocess.run([str(a) for a in argv], cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    if ok:
        assert done.returncode == 0, f"{argv}:\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
    return done


def mapped_files() -> dict[str, Path]:
    """Where each file of the packages' folders goes in the wheel -> the file (Python and data:
    everything in them but caches)."""
    out = {}
    for package, folder in PYPROJECT["tool"]["setuptools"]["package-dir"].items():
        for path in (ROOT / folder).rglob("*"):
            if path.is_file() and "__pycache__" not in path.parts:
                out["/".join([*package.split("."), *path.relative_to(ROOT / folder).parts])] = path
    return out


@pytest.fixture(scope="module")
def dists(tmp_path_factory) -> dict[str, Path]:
    """The sdist and the wheel, built from a copy of the tree (a build writes into its source)."""
    base = tmp_path_factory.mktemp("dist")
    source = base / "source"
    shutil.copytree(ROOT, source, ignore=UNTRACKED)
    # --no-isolation: the build backend of the test extra, nothing downloaded
    run([sys.executable, "-m", "build", "--no-isolation", "--outdir", base / "dist", source], cwd=base)
    found = {"sdist": list((base / "dist").glob("*.tar.gz")), "wheel": list((base / "dist").glob("*.whl"))}
    assert all(len(v) == 1 for v in found.values()), found
    return {kind: paths[0] for kind, paths in found.items()}


@pytest.fixture(scope="module")
def installed(dists, tmp_path_factory) -> dict[str, Path]:
    """A fresh virtual environment with the wheel installed, not editable."""
    venv = tmp_path_factory.mktemp("venv") / "env"
    run([sys.executable, "-m", "venv", "--without-pip", venv], cwd=venv.parent)
    python = venv / "bin" / "python"
    run([sys.executable, "-m", "pip", "--python", python, "install", "--quiet", "--no-deps", "--no-index",
         dists["wheel"]], cwd=venv.parent)
    purelib = Path(run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                       cwd=venv.parent).stdout.strip())
    before = sorted(p.name for p in purelib.iterdir())
    ours = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"], *site.getsitepackages()}
    (purelib / "test_environment.pth").write_text("\n".join(sorted(ours)) + "\n", encoding="utf-8")
    work = tmp_path_factory.mktemp("outside")  # a folder outside the source tree
    assert ROOT not in work.parents
    return {"venv": venv, "python": python, "purelib": purelib, "work": work, "installed": before}


def environment(installed, **extra: str) -> dict[str, str]:
    """The fresh environment's: its bin first, nothing pointing into the source tree."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "SPRAYBOOM_FMU_SRC", "SPRAYBOOM_TEST_FMU_DIR", "VIRTUAL_ENV")}
    env["PATH"] = f"{installed['venv'] / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    env["SPRAYBOOM_CACHE"] = str(installed["work"] / "kernel-cache")  # the kernel compiled from the wheel's C
    env.update(extra)
    return env


def test_the_sdist_and_the_wheel_pass_twine_check(dists, tmp_path):
    done = run([sys.executable, "-m", "twine", "check", "--strict", dists["sdist"], dists["wheel"]], cwd=tmp_path)
    assert done.stdout.count("PASSED") == 2, done.stdout
    assert dists["wheel"].name == f"sprayboom-{VERSION}-py3-none-any.whl"


def test_the_wheel_holds_sprayboom_only_with_every_file_of_its_folders(dists):
    with zipfile.ZipFile(dists["wheel"]) as z:
        names = set(z.namelist())
    tops = {name.split("/")[0] for name in names}
    assert tops == {"sprayboom", f"sprayboom-{VERSION}.dist-info"}, tops
    missing = sorted(set(mapped_files()) - names)
    assert not missing, f"files of the packages' folders not in the wheel: {missing}"
    assert {"sprayboom/fmu_src/BoomController/default_design.json", "sprayboom/fmu_src/common/fmu_core.c",
            "sprayboom/cosim/kernel/step_loop.c", "sprayboom/fmubuild/c_tools/fmu_fuzz.c",
            f"sprayboom-{VERSION}.dist-info/licenses/LICENSE"} <= names
    with tarfile.open(dists["sdist"]) as t:
        in_sdist = {"/".join(name.split("/")[1:]) for name in t.getnames()}
    assert {"pyproject.toml", "README.md", "LICENSE", "fmu_src/BoomPlant/variables.toml",
            "studies/calibration_data/full_deadband_compensation_design.json"} <= in_sdist


def test_the_installed_files_hold_no_other_top_level_name(installed):
    assert installed["installed"] == ["sprayboom", f"sprayboom-{VERSION}.dist-info"]
    record = (installed["purelib"] / f"sprayboom-{VERSION}.dist-info" / "RECORD").read_text(encoding="utf-8")
    paths = [row[0] for row in csv.reader(record.splitlines()) if row]
    outside = [p for p in paths if p.split("/")[0] not in ("sprayboom", f"sprayboom-{VERSION}.dist-info")]
    assert outside == ["../../../bin/sprayboom"], outside  # the console script, in the environment's bin/


def test_installed_it_imports_from_the_environment_and_states_one_version(installed):
    code = ("import sprayboom, sprayboom.fmubuild.variables as v; "
            "print(sprayboom.__file__); print(v.fmu_src_dir()); print(sprayboom.__version__)")
    lines = run([installed["python"], "-c", code], cwd=installed["work"], env=environment(installed)).stdout.split()
    assert all(Path(line).is_relative_to(installed["purelib"]) for line in lines[:2]), lines
    assert lines[2] == VERSION
    done = run([installed["venv"] / "bin" / "sprayboom", "--version"], cwd=installed["work"],
               env=environment(installed))
    assert done.stdout.strip() == f"sprayboom {VERSION}"


@pytest.fixture(scope="module")
def built(installed) -> Path:
    """``sprayboom build --out fmus`` run by the installed package, in the folder outside the tree."""
    # this machine's binaries only: the other platforms' builds are the same code, with other compilers
    run([installed["venv"] / "bin" / "sprayboom", "build", "--out", "fmus", "--platforms", "x86_64-linux"],
        cwd=installed["work"], env=environment(installed))
    return installed["work"] / "fmus"


def test_installed_it_builds_fmus_that_fmpy_validates(built):
    fmus = sorted(built.glob("fmi*/*.fmu"))
    assert len(fmus) == 8
    for fmu in fmus:
        assert validate_fmu(str(fmu)) == [], fmu
        md = read_model_description(str(fmu))
        assert (md.version, md.generationTool) == (VERSION, f"sprayboom {VERSION}"), fmu
    with zipfile.ZipFile(built / "fmi3" / "BoomPlant.fmu") as z:
        licence = z.read("documentation/licenses/license.txt").decode()
    assert licence == (ROOT / "LICENSE").read_text(encoding="utf-8")
    for version in (2, 3):
        ET.fromstring(zipfile.ZipFile(built / f"fmi{version}" / "BoomSuspension.ssp").read("SystemStructure.ssd"))


def test_installed_it_simulates_5_s_of_the_closed_loop(installed, built):
    done = run([installed["venv"] / "bin" / "sprayboom", "simulate", built / "fmi3" / "BoomSuspension.ssp",
                "--stop-time", "5", "--output", "result.csv"], cwd=installed["work"], env=environment(installed))
    assert "engine c" in done.stdout  # the C kernel, compiled from the wheel's step_loop.c
    with open(installed["work"] / "result.csv", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    assert rows[0][0] == "time" and "BoomPlant.tip_left" in rows[0]
    assert len(rows) == 1 + 5001 and float(rows[-1][0]) == pytest.approx(5.0)
    tips = [abs(float(row[rows[0].index("BoomPlant.tip_left")])) for row in rows[1:]]
    assert 1e-4 < max(tips) < 0.5  # the boom moved, and stayed on the tractor


def test_without_a_c_compiler_it_says_so(installed, built):
    """The one need outside Python: the build stops naming it; the master falls back to its
    Python loop and says why."""
    work = installed["work"]
    env = environment(installed, PATH=str(installed["venv"] / "bin"), SPRAYBOOM_CACHE=str(work / "empty-cache"))
    env.pop("CC", None)
    sprayboom = installed["venv"] / "bin" / "sprayboom"
    done = run([sprayboom, "build", "--out", "never", "--platforms", "x86_64-linux"], cwd=work, env=env, ok=False)
    assert done.returncode == 1 and "Traceback" not in done.stderr
    assert "no C compiler found: install gcc" in done.stderr
    assert not list((work / "never").glob("fmi*/*.fmu"))
    done = run([sprayboom, "simulate", built / "fmi2" / "BoomSuspension.ssp", "--stop-time", "1",
                "--output", "python_loop.csv"], cwd=work, env=env)
    assert "engine python" in done.stdout
    assert "no C compiler found" in done.stderr and "Python loop" in done.stderr
