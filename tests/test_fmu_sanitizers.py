"""The FMU sources rebuilt with AddressSanitizer and UndefinedBehaviorSanitizer (gcc; with
float-cast-overflow, which gcc's "undefined" leaves out), then (1) the abuse matrix and the
profile corpus run on them (co-simulation and Model Exchange) in a Python subprocess with the sanitizer runtime preloaded, and
(2) the fuzzer, itself instrumented, runs on them with leak checking. No finding."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from sprayboom.fmubuild.build import build_all
from sprayboom.fmubuild.compiler import EXTRA_CFLAGS_ENV, compiler
from sprayboom.fmubuild.harness import SANITIZE_FLAGS, TOOLS, FmuBinary, compile_tool, run_fuzzer
from tests.conftest import PREBUILT_FMUS_ENV
from tests.sanitizers import ROOT, findings, runtime

pytestmark = pytest.mark.slow
MODELS = ("Track", "Tractor", "BoomPlant", "BoomController")


@pytest.fixture(scope="module")
def sanitized(tmp_path_factory) -> tuple[Path, dict[str, Path]]:
    out = tmp_path_factory.mktemp("sanitized")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(EXTRA_CFLAGS_ENV, " ".join(SANITIZE_FLAGS))
        build_all(out / "fmus")
    return out / "fmus", {t: compile_tool(t, out / "tools", SANITIZE_FLAGS) for t in TOOLS}


def test_the_rebuilt_fmus_are_instrumented(sanitized):
    fmus, _ = sanitized
    for version in (2, 3):
        binary = FmuBinary.unpack(fmus / f"fmi{version}" / "BoomPlant.fmu", fmus.parent / f"check{version}")
        data = binary.library.read_bytes()
        assert b"__asan_report" in data and b"__ubsan_handle" in data and b"float_cast_overflow" in data


def test_the_abuse_matrix_on_sanitized_fmus_finds_nothing(sanitized, tmp_path):
    fmus, _ = sanitized
    # libstdc++ first too: matplotlib's C++ (imported by the test fixtures) throws through ASan's interceptor
    env = dict(os.environ, LD_PRELOAD=f"{runtime(compiler(), 'libasan.so')} {runtime(compiler(), 'libstdc++.so')}",
               ASAN_OPTIONS="detect_leaks=0:halt_on_error=1",  # the interpreter itself leaks at exit
               UBSAN_OPTIONS="print_stacktrace=1", **{PREBUILT_FMUS_ENV: str(fmus)})
    env.pop(EXTRA_CFLAGS_ENV, None)
    # --capture=no: a sanitizer writes to the process's stderr, which pytest would drop for a passing test
    result = subprocess.run([sys.executable, "-m", "pytest", "-q", "--capture=no", "-p", "no:cacheprovider",
                             f"--basetemp={tmp_path}",
                             "tests/test_fmu_abuse.py", "tests/test_fmu_abuse_states.py", "tests/test_fmu_abuse_me.py",
                             "tests/test_profile_grammar.py"],
                            cwd=ROOT, env=env, capture_output=True, text=True, timeout=1800)
    output = result.stdout + result.stderr
    found = findings(output)
    assert not found, "sanitizer findings:\n" + "\n".join(found[:40]) + "\n" + output[-6000:]
    summary = [line for line in result.stdout.splitlines() if line.startswith(("FAILED", "ERROR"))]
    assert result.returncode == 0, "abuse matrix failures on the sanitized FMUs:\n" + "\n".join(summary) + \
        "\n" + result.stdout[-3000:]


@pytest.mark.parametrize("version", (2, 3))
@pytest.mark.parametrize("model", MODELS)
def test_the_fuzzer_on_sanitized_fmus_finds_nothing_and_no_leak(sanitized, model, version, tmp_path):
    fmus, tools = sanitized
    binary = FmuBinary.unpack(fmus / f"fmi{version}" / f"{model}.fmu", tmp_path / "fmu")
    env = dict(os.environ, ASAN_OPTIONS="detect_leaks=1", UBSAN_OPTIONS="print_stacktrace=1")
    run = run_fuzzer(tools["fmu_fuzz"], binary, 424242, 2000, env=env, timeout=900)
    found = findings(run.stderr)
    assert not found, "\n".join(found[:20]) + "\n" + run.stderr[-6000:]
    assert run.returncode == 0 and run.report["violations"] == 0, run.stderr[-4000:]


@pytest.mark.parametrize("model, version", [("BoomPlant", 3), ("Track", 2)])
def test_the_abuse_checker_on_sanitized_fmus_finds_nothing_and_no_leak(sanitized, raw_fmu, model, version, tmp_path):
    """fmu_abuse.c, the abuse subset that runs on the Windows and aarch64 builds, instrumented itself."""
    from sprayboom.fmubuild.foreign import Runner
    from sprayboom.fmubuild.platforms import native_platform
    from tests.test_cross_platform import _abuse

    fmus, tools = sanitized
    runner = Runner(native_platform(), env={"ASAN_OPTIONS": "detect_leaks=1", "UBSAN_OPTIONS": "print_stacktrace=1"})
    result, _ = _abuse((native_platform(), runner, tools["fmu_abuse"]), raw_fmu,
                       lambda m, v: fmus / f"fmi{v}" / f"{m}.fmu", model, version, tmp_path)
    found = findings(result.stderr)
    assert not found, "\n".join(found[:20]) + "\n" + result.stderr[-6000:]
    assert result.returncode == 0 and result.report["failures"] == 0, result.stdout[-3000:] + result.stderr[-3000:]
