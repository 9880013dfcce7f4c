"""The README's examples run as written: every ```sh and ```python block, in the README's order,
in one folder where ``results/`` holds what the examples use of a main job's output (the FMUs,
the system file, the shipped design). The quick start's ``make`` lines are what CI itself runs,
so they are left out; ```text blocks are synopses, not commands."""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from sprayboom.models.suspension import write_system_files

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
BLOCK = re.compile(r"^```(sh|python)\n(.*?)^```", re.S | re.M)


def examples() -> list[tuple[str, str]]:
    """(kind, code) of the README's runnable blocks; a shell block becomes one entry per command
    (continuation lines joined, comments and the quick start's make lines left out)."""
    out = []
    for kind, code in BLOCK.findall((ROOT / "README.md").read_text(encoding="utf-8")):
        if kind == "python":
            out.append((kind, code))
            continue
        for command in code.replace("\\\n", " ").splitlines():
            command = command.split(" #")[0].strip()
            if command and not command.startswith("#") and not command.startswith("make "):
                out.append((kind, command))
    return out


def test_the_readme_has_examples_of_every_command():
    commands = {shlex.split(code)[1] for kind, code in examples() if kind == "sh" and code.startswith("sprayboom")}
    assert {"simulate", "identify", "campaign", "dose", "cross-check"} <= commands
    assert sum(kind == "python" for kind, _ in examples()) >= 3


def test_the_readme_examples_run_as_written(fmu_dir, tmp_path):
    results = tmp_path / "results"
    shutil.copytree(fmu_dir, results / "fmus")
    write_system_files(results / "fmus", (2, 3))
    shutil.copy(results / "fmus" / "fmi2" / "BoomSuspension.ssp", results / "BoomSuspension.ssp")
    shutil.copy(ROOT / "fmu_src" / "BoomController" / "default_design.json", results / "design.json")
    shutil.copytree(ROOT / "examples", tmp_path / "examples")
    # the installed package only: nothing on the path points into the tree, where a folder's bare
    # name (``common``) would import
    env = {**{k: v for k, v in os.environ.items() if k != "PYTHONPATH"},
           "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    for kind, code in examples():
        argv = [sys.executable, "-c", code] if kind == "python" else ["bash", "-c", code]
        done = subprocess.run(argv, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, f"README example failed:\n{code}\n{done.stdout[-2000:]}\n{done.stderr[-3000:]}"
