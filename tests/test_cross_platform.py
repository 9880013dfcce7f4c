"""The Windows (x86_64-windows, FMI 2 win64) and aarch64-linux binaries, tested where they run:
the C harness and the abuse checker (fmubuild/c_tools/), cross-compiled, load them under wine64
and qemu-user. The closed loop must give the Linux build's results within 1e-9 relative; the
abuse subset (NULL arguments, bad steps, wrong communication points, crafted states) must be
refused with the messages the native abuse matrix expects.

The compilers and emulators come from Debian (`make tools` installs them); where one is
missing, its tests are skipped with the command that installs it.
"""

from __future__ import annotations

import math
import re
import shutil
import subprocess
import zipfile

import pytest
from fmpy.util import fmu_info

from sprayboom.common.errors import BuildError
from sprayboom.fmubuild.foreign import Runner, runner_for
from sprayboom.fmubuild.harness import FmuBinary, compile_tool, hex_double, run_abuse
from sprayboom.fmubuild.platforms import PLATFORMS, compiler_for, native_platform
from sprayboom.build_command import main as build_main
from sprayboom.models.platform_runs import closed_loop, relative_differences
from tests.fmi_raw import SerializedState
from tests.test_fmu_abuse import AMPLITUDE, BAD_STEPS, MODELS
from tests.test_fmu_abuse_states import _crafted

#: the agreement asked of a foreign build (different libm builds may explain the last digits)
TOLERANCE = 1e-9
#: the DLLs a Windows binary may import: Windows' own (the C runtime: msvcrt, or the UCRT's parts)
WINDOWS_DLLS = re.compile(r"(kernel32|msvcrt|ucrtbase|api-ms-win-[a-z0-9-]+)\.dll", re.IGNORECASE)


def _tool(*names: str) -> str:
    for name in names:
        if shutil.which(name):
            return shutil.which(name)
    pytest.skip(f"none of {names} is installed (Debian: apt-get install binutils-mingw-w64-x86-64 binutils)")


#: the (platform, FMI version) pairs with a binary (FMI 2 has none for aarch64)
TARGETS = [("x86_64-windows", 2), ("x86_64-windows", 3), ("aarch64-linux", 3)]


@pytest.fixture(scope="session")
def platform_runs(tmp_path_factory):
    """platform_runs(name) -> (platform, runner, {tool: executable}), made once per session, or a
    skip saying how to install what is missing. Wine's prefix lives in the session's temporary
    folder; its server is stopped at the end."""
    made, runners = {}, []

    def get(name: str):
        if name not in made:
            target = PLATFORMS[name]
            try:
                compiler_for(target)
                runner = runner_for(target, tmp_path_factory.mktemp(f"run_{name}"))
            except BuildError as exc:
                made[name] = str(exc)
            else:
                runners.append(runner)
                out = tmp_path_factory.mktemp(f"tools_{name}")
                made[name] = (target, runner, {tool: compile_tool(tool, out, target=target)
                                               for tool in ("fmu_harness", "fmu_abuse")})
        if isinstance(made[name], str):
            pytest.skip(made[name])
        return made[name]

    yield get
    for runner in runners:
        runner.close()


@pytest.fixture(scope="session")
def native_harness(c_tools):
    return c_tools["fmu_harness"]


def _names(fmu) -> set[str]:
    with zipfile.ZipFile(fmu) as z:
        return set(z.namelist())


def _built(target_name: str) -> None:
    try:
        compiler_for(PLATFORMS[target_name])
    except BuildError as exc:
        pytest.skip(str(exc))


@pytest.mark.parametrize("model", MODELS)
def test_each_platform_has_its_folder_and_fmi2_leaves_out_aarch64(fmu, model):
    _built("x86_64-windows")
    _built("aarch64-linux")
    fmi2, fmi3 = _names(fmu(model, 2)), _names(fmu(model, 3))
    assert {f"binaries/linux64/{model}.so", f"binaries/win64/{model}.dll"} <= fmi2
    assert not any("aarch64" in n for n in fmi2)  # FMI 2 has no name for it
    assert {f"binaries/x86_64-linux/{model}.so", f"binaries/x86_64-windows/{model}.dll",
            f"binaries/aarch64-linux/{model}.so"} <= fmi3
    assert {n.split("/")[1] for n in fmi3 if n.startswith("binaries/")} == {
        "x86_64-linux", "x86_64-windows", "aarch64-linux"}


@pytest.mark.parametrize("version", (2, 3))
def test_fmpy_info_lists_the_windows_and_linux_platforms(fmu, version):
    """fmpy's platform list knows no aarch64 (fmpy.supported_platforms checks x86 names only)."""
    _built("x86_64-windows")
    text = fmu_info(str(fmu("BoomPlant", version)))  # what `fmpy info` prints
    line = next(x for x in text.splitlines() if x.strip().startswith("Platforms"))
    assert {"c-code", "linux64", "win64"} <= {p.strip() for p in line.split(None, 1)[1].split(",")}, line


def _objdump_p(library) -> str:
    objdump = _tool("x86_64-w64-mingw32-objdump", "objdump")
    return subprocess.run([objdump, "-p", str(library)], capture_output=True, text=True, check=True).stdout


@pytest.mark.parametrize("version", (2, 3))
@pytest.mark.parametrize("model", MODELS)
def test_the_dll_imports_only_windows_dlls_and_exports_only_fmi_functions(fmu, model, version, tmp_path):
    _built("x86_64-windows")
    folder = "win64" if version == 2 else "x86_64-windows"
    with zipfile.ZipFile(fmu(model, version)) as z:
        dll = z.extract(f"binaries/{folder}/{model}.dll", tmp_path)
    text = _objdump_p(dll)
    imports = re.findall(r"DLL Name: (\S+)", text)
    assert imports, text[:3000]
    assert all(WINDOWS_DLLS.fullmatch(name) for name in imports), imports
    table = text.split("[Ordinal/Name Pointer] Table", 1)[1]
    exported = re.findall(r"^\s*\[\s*\d+\]\s+(\S+)\s*$", table, re.MULTILINE)
    assert f"fmi{version}DoStep" in exported and f"fmi{version}GetDirectionalDerivative" in exported
    assert all(name.startswith(f"fmi{version}") for name in exported), sorted(exported)


def test_the_aarch64_library_is_arm_and_needs_only_the_c_library(fmu, tmp_path):
    _built("aarch64-linux")
    readelf = _tool("aarch64-linux-gnu-readelf", "readelf")
    with zipfile.ZipFile(fmu("BoomPlant", 3)) as z:
        library = z.extract("binaries/aarch64-linux/BoomPlant.so", tmp_path)
    header = subprocess.run([readelf, "-h", "-d", "--dyn-syms", "-W", library], capture_output=True, text=True,
                            check=True).stdout
    assert re.search(r"Machine:\s+AArch64", header), header[:2000]
    needed = set(re.findall(r"\(NEEDED\)\s+Shared library: \[(\S+)\]", header))
    assert needed <= {"libm.so.6", "libc.so.6"}, needed
    defined = {line.split()[-1] for line in header.splitlines()
               if " FUNC " in line and " GLOBAL " in line and " UND " not in line}
    assert defined and all(name.startswith("fmi3") for name in defined), sorted(defined)


@pytest.mark.slow
@pytest.mark.parametrize("name, version", TARGETS)
def test_the_closed_loop_on_the_platform_equals_the_linux_build(platform_runs, native_harness, fmu_dir, name,
                                                                  version, tmp_path):
    """20 s on the rough track, controller on, every FMU's state serialized and set again every
    5 s; the samples (every 20 ms) of ten signals across the four FMUs."""
    target, runner, tools = platform_runs(name)
    reference = closed_loop(fmu_dir, version, native_harness, tmp_path / "native")
    run = closed_loop(fmu_dir, version, tools["fmu_harness"], tmp_path / target.name, runner)
    assert run[-1, 0] == 20000 and len(run) == 1000
    differences = relative_differences(run, reference)
    worst = max(differences.values())
    print(f"{target.name} FMI {version}: largest relative difference {worst:.3g} "
          f"({max(differences, key=differences.get)})")
    assert worst <= TOLERANCE, differences


def _cases(binary: FmuBinary, model: str, state_files: dict[str, tuple[str, str]]) -> str:
    """fmu_abuse.c's cases: the inputs and outputs of the native abuse matrix's drive(), NULL
    arguments, its bad steps and wrong communication points, and the crafted states."""
    lines = []
    inputs = [v for v in binary.variables.values() if v.causality == "input" and v.kind == "real"]
    lines += [f"input {v.vr} {hex_double(AMPLITUDE[model])}" for v in inputs]
    lines += [f"output {v.vr}" for v in binary.variables.values() if v.causality == "output" and v.kind == "real"]
    lines.append("null")
    lines += [f"step {hex_double(h)} {words}" for h, words in BAD_STEPS]
    if model != "Track":  # nothing to integrate or sample in the Track: any step is one evaluation
        lines.append(f"step {hex_double(1e7)} one doStep takes at most 1000000")
    lines += [f"point {hex_double(t)} does not match the FMU time" for t in (0.0, 3e-3 + 1e-6, math.nan, -math.inf)]
    lines += [f"state {path} {word}" for path, word in state_files.values()]
    return "\n".join(lines) + "\n"


def _abuse(target_run, raw_fmu, fmu, model, version, folder):
    """Run the abuse subset of one FMU through ``target_run`` = (platform, runner, fmu_abuse)."""
    target, runner, exe = target_run
    binary = FmuBinary.unpack(fmu(model, version), folder / "fmu", runner)
    dump = folder / "state.bin"
    first = run_abuse(exe, binary, f"dump {runner.path(dump)}\n", runner, timeout=300)
    assert first.returncode == 0 and dump.is_file(), first.stdout + first.stderr
    crafted = _crafted(raw_fmu(model, version), SerializedState(bytearray(dump.read_bytes())))
    files = {}
    for k, (name, (blob, word)) in enumerate(crafted.items()):
        path = folder / f"crafted_{k}.bin"
        path.write_bytes(blob)
        files[name] = (runner.path(path), word)
    return run_abuse(exe, binary, _cases(binary, model, files), runner, timeout=600), len(crafted)


@pytest.mark.slow
@pytest.mark.parametrize("name, version", TARGETS)
@pytest.mark.parametrize("model", MODELS)
def test_the_abuse_subset_passes_on_the_platform(platform_runs, raw_fmu, fmu, model, name, version, tmp_path):
    target, runner, tools = platform_runs(name)
    result, n_crafted = _abuse((target, runner, tools["fmu_abuse"]), raw_fmu, fmu, model, version, tmp_path)
    assert result.returncode == 0 and result.report["failures"] == 0, result.stdout[-4000:] + result.stderr[-2000:]
    # every case was checked: the NULL arguments (16 or 20 calls), 2 per bad step and point, the crafted states
    minimum = (16 if version == 2 else 18) + 2 * (len(BAD_STEPS) + 4) + n_crafted
    assert result.report["checked"] >= minimum, result.stdout


def test_the_abuse_checker_runs_natively_and_reports_a_wrong_expectation(c_tools, raw_fmu, fmu, tmp_path):
    """The same checker on this machine's build passes, and fails when told to expect a refusal
    the FMU does not give (so its passes elsewhere mean something)."""
    native = (native_platform(), runner_for(native_platform(), tmp_path), c_tools["fmu_abuse"])
    result, _ = _abuse(native, raw_fmu, fmu, "BoomPlant", 3, tmp_path / "good")
    assert result.returncode == 0 and result.report["failures"] == 0, result.stdout[-4000:]
    binary = FmuBinary.unpack(fmu("BoomPlant", 3), tmp_path / "bad")
    wrong = run_abuse(c_tools["fmu_abuse"], binary, f"step {hex_double(1e-3)} must be a finite number > 0\n"
                                                    f"step {hex_double(0.0)} a message it never gives\n")
    # the good step is no refusal, and the instance (a step ahead) no longer runs as a fresh one;
    # the zero step is refused, but with another message
    assert wrong.returncode == 1 and wrong.report["failures"] == 3, wrong.stdout
    assert "status 0, not Error" in wrong.stdout and "does not say \"a message it never gives\"" in wrong.stdout


# ---------------------------------------------------------------------------------------------
# choosing the platforms
# ---------------------------------------------------------------------------------------------


def test_the_default_build_skips_a_platform_without_its_compiler_and_says_why(tmp_path, monkeypatch, capsys):
    which = shutil.which
    cross = {t.cross_compiler for t in PLATFORMS.values()}  # none of them to be found
    monkeypatch.setattr(shutil, "which", lambda name: None if name in cross else which(name))
    assert build_main(["--out", str(tmp_path / "out"), "--model", "Tractor", "--fmi-version", "2"]) == 0
    out = capsys.readouterr().out
    assert "platforms: x86_64-linux\n" in out
    assert ("skipped x86_64-windows: its compiler x86_64-w64-mingw32-gcc is not installed "
            "(Debian: apt-get install gcc-mingw-w64-x86-64") in out
    assert "skipped aarch64-linux: its compiler aarch64-linux-gnu-gcc is not installed" in out
    assert "skipped x86_64-darwin: no cross compiler for macOS is packaged here" in out
    assert {n for n in _names(tmp_path / "out" / "fmi2" / "Tractor.fmu") if n.startswith("binaries/")} == {
        "binaries/linux64/Tractor.so"}
    # named explicitly, a platform without its compiler stops the build
    assert build_main(["--out", str(tmp_path / "x"), "--model", "Tractor", "--platforms",
                       "x86_64-linux,x86_64-windows"]) == 1
    assert "x86_64-windows: its compiler x86_64-w64-mingw32-gcc is not installed" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("platforms, versions, words", [
    ("x86_64-nonsense", ["2", "3"], "unknown platform 'x86_64-nonsense' (platforms: x86_64-linux, x86_64-windows"),
    ("aarch64-darwin", ["3"], "no cross compiler for macOS is packaged here; on a Mac, `python build_fmu.py"),
    ("aarch64-linux", ["2"], "FMI 2: none of the platforms aarch64-linux has an FMI 2 binaries folder"),
])
def test_platforms_that_cannot_be_built_are_refused_by_name(tmp_path, capsys, platforms, versions, words):
    if platforms == "aarch64-linux":
        _built(platforms)
    args = ["--out", str(tmp_path), "--model", "Track", "--platforms", platforms]
    for v in versions:
        args += ["--fmi-version", v]
    assert build_main(args) == 1
    assert words in capsys.readouterr().err
    assert not list(tmp_path.rglob("*.fmu"))


def test_a_compiler_for_another_platform_is_not_taken_for_this_one(tmp_path, monkeypatch, capsys):
    """The issue's first attempt: CC=x86_64-w64-mingw32-gcc packed a DLL as binaries/linux64/*.so."""
    _built("x86_64-windows")
    monkeypatch.setenv("CC", shutil.which("x86_64-w64-mingw32-gcc"))
    assert build_main(["--out", str(tmp_path), "--model", "Track", "--platforms", "x86_64-linux"]) == 1
    assert "builds for x86_64-w64-mingw32, not for x86_64-linux" in capsys.readouterr().err


def test_only_the_platforms_named_are_built(tmp_path, capsys):
    _built("aarch64-linux")
    assert build_main(["--out", str(tmp_path), "--model", "Track", "--platforms", "aarch64-linux,x86_64-linux"]) == 0
    out = capsys.readouterr().out
    assert "platforms: aarch64-linux, x86_64-linux" in out
    assert "aarch64-linux: in the FMI 3 FMUs only (FMI 2.0 defines no platform name for 64-bit ARM" in out
    fmi2, fmi3 = (_names(tmp_path / f"fmi{v}" / "Track.fmu") for v in (2, 3))
    assert {n for n in fmi2 if n.startswith("binaries/")} == {"binaries/linux64/Track.so"}
    assert {n for n in fmi3 if n.startswith("binaries/")} == {"binaries/aarch64-linux/Track.so",
                                                              "binaries/x86_64-linux/Track.so"}


@pytest.mark.slow
@pytest.mark.parametrize("model, version", [("BoomPlant", 2), ("Track", 3)])
def test_the_abuse_checker_under_memcheck_has_no_error_and_no_leak(c_tools, raw_fmu, fmu, model, version, tmp_path):
    """The checker and the FMU natively under valgrind: its NULL arguments, bad steps and crafted
    states (the Track's carry its profile) leave no memory error and no leak."""
    from sprayboom.fmubuild.harness import VALGRIND_MEMCHECK, valgrind

    memcheck = Runner(native_platform(), (valgrind(), *VALGRIND_MEMCHECK))
    result, _ = _abuse((native_platform(), memcheck, c_tools["fmu_abuse"]), raw_fmu, fmu, model, version, tmp_path)
    assert result.returncode == 0 and result.report["failures"] == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert "ERROR SUMMARY: 0 errors from 0 contexts" in result.stderr, result.stderr[-3000:]
    assert "All heap blocks were freed -- no leaks are possible" in result.stderr, result.stderr[-3000:]


def test_without_wine_or_qemu_the_runner_says_how_to_install_them(tmp_path, monkeypatch):
    """What the foreign tests skip with where the emulators are missing."""
    from sprayboom.fmubuild import foreign

    hidden = {*foreign.WINE_LOADERS, "qemu-aarch64", "qemu-aarch64-static"}
    which = shutil.which
    monkeypatch.setattr(shutil, "which", lambda name: None if name in hidden else which(name))
    with pytest.raises(BuildError, match=re.escape("wine64 is not installed (Debian: apt-get install wine64; "
                                                   "`make tools` installs it)")):
        runner_for(PLATFORMS["x86_64-windows"], tmp_path)
    with pytest.raises(BuildError, match=re.escape("qemu-user is not installed (Debian: apt-get install qemu-user")):
        runner_for(PLATFORMS["aarch64-linux"], tmp_path)
    assert runner_for(native_platform(), tmp_path).prefix == ()


def test_the_controller_rebuilt_from_a_design_file_carries_every_platform(tmp_path):
    from sprayboom.fmubuild.variables import fmu_src_dir

    _built("x86_64-windows")
    _built("aarch64-linux")
    design = fmu_src_dir() / "BoomController" / "default_design.json"
    assert build_main(["--out", str(tmp_path), "--model", "BoomController", "--controller", str(design)]) == 0
    assert {"binaries/linux64/BoomController.so", "binaries/win64/BoomController.dll"} <= _names(
        tmp_path / "fmi2" / "BoomController.fmu")
    assert {"binaries/x86_64-linux/BoomController.so", "binaries/x86_64-windows/BoomController.dll",
            "binaries/aarch64-linux/BoomController.so"} <= _names(tmp_path / "fmi3" / "BoomController.fmu")
