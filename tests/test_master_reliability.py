"""Issue 10, items 9-14: the master and the command line under bad input and long runs.

9 memory bounded (rows streamed in chunks), 10 the output location (checked first, no partial
file on any failure), 11 typed values (one parser for CLI and SSP, SSP units), 12 self-loops
treated like other loops, 13 malformed parameter and input files named by line and column,
14 SSD sources kept inside the system file unless allowed."""

from __future__ import annotations

import resource
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from sprayboom.common.errors import FMUError, InputError, SystemDescriptionError
from sprayboom.cosim import master
from sprayboom.cosim.master import simulate_system
from sprayboom.cosim.plan import initialize_plan, plan_run, stepping_order
from sprayboom.cosim.results import ArrayRecorder
from sprayboom.cosim.ssp import read_ssp, write_ssp
from sprayboom.cosim.system import ComponentSpec, Connection, System
from sprayboom.models.suspension import boom_suspension
from sprayboom.cli import main as cli_main
from tests.interrupts import popen_interruptible

ROOT = Path(__file__).resolve().parents[1]
TIPS = ["BoomPlant.tip_left", "BoomPlant.tip_right"]


def one_line(err: str) -> str:
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


# ---------------------------------------------------------------- 9: memory bounded


class CountingRecorder(ArrayRecorder):
    def __init__(self, names):
        super().__init__(names)
        self.sizes = []

    def write(self, times, rows):
        self.sizes.append(len(times))
        super().write(times, rows)


def test_rows_reach_the_recorder_chunk_by_chunk_and_a_streamed_csv_holds_the_same_values(fmu_dir, tmp_path):
    system = boom_suspension(fmu_dir, 2)
    variables = master.check_system(system)
    order = stepping_order(system, variables)
    plan = plan_run(system, variables, order, "gauss-seidel", TIPS, master.input_table(None, {}), 0.0, 1e-3)
    recorder = CountingRecorder(TIPS)
    try:
        initialize_plan(plan, system, 0.0, 20.0)
        master.run_plan(plan, 20_000, 10, recorder, progress=False)
    finally:
        for c in plan.components.values():
            c.close()
    # the initial row, then chunks of at most 4x the previous one starting at 1000 steps: never the whole run
    assert recorder.sizes[0] == 1 and recorder.sizes[1] == 100 and len(recorder.sizes) >= 3
    assert max(recorder.sizes) < 2001 and sum(recorder.sizes) == 2001
    in_memory = recorder.finish()
    streamed = simulate_system(system, 20.0, 1e-3, outputs=TIPS, output_interval=1e-2, output=tmp_path / "r.csv",
                               progress=False)
    assert streamed.rows == 2001 and streamed.columns == ("time", *TIPS)
    text = (tmp_path / "r.csv").read_text().splitlines()
    assert text[0] == '"time","BoomPlant.tip_left","BoomPlant.tip_right"'
    values = np.array([[float(x) for x in line.split(",")] for line in text[1:]])
    # shortest round-trip decimals: the file gives back the very numbers of the in-memory run
    np.testing.assert_array_equal(values[:, 0], in_memory["time"])
    np.testing.assert_array_equal(values[:, 1], in_memory["BoomPlant.tip_left"])


def test_bad_output_intervals_are_refused(fmu_dir):
    system = boom_suspension(fmu_dir, 2)
    for bad in (0.0, -1e-3, float("nan"), 1.5e-3):
        with pytest.raises(InputError, match="output_interval"):
            simulate_system(system, 1.0, 1e-3, output_interval=bad, progress=False)


# ---------------------------------------------------------------- 10: output location


def test_an_output_that_is_a_folder_or_in_no_folder_is_refused_before_any_fmu_loads(fmu_dir, tmp_path,
                                                                                        monkeypatch):
    loaded = []
    monkeypatch.setattr(master, "plan_run", lambda *a, **k: loaded.append(1))
    system = boom_suspension(fmu_dir, 2)
    with pytest.raises(InputError, match=f"output {tmp_path} is a folder"):
        simulate_system(system, 1.0, 1e-3, output=tmp_path, progress=False)
    with pytest.raises(InputError, match="the folder .*missing does not exist"):
        simulate_system(system, 1.0, 1e-3, output=tmp_path / "missing" / "r.csv", progress=False)
    assert not loaded


def test_a_run_that_fails_midway_leaves_no_partial_file_and_the_old_result_untouched(fmu_dir, tmp_path):
    s = boom_suspension(fmu_dir, 2, controller_enabled=False)
    broken = System(s.name, s.components, tuple(c for c in s.connections if c.target != "BoomPlant.u_left")
                    + (Connection("Track.distance", "BoomPlant.u_left", 1e308),))
    out = tmp_path / "r.csv"
    out.write_text("the previous result\n")
    with pytest.raises(FMUError, match="u_left = inf is not a finite number"):
        simulate_system(broken, 3.0, 1e-3, output=out, engine="c", progress=False)
    assert out.read_text() == "the previous result\n" and not (tmp_path / "r.csv.part").exists()


def test_ctrl_c_during_a_run_leaves_no_partial_file(fmu_dir, tmp_path, monkeypatch):
    run = master.KernelLoop.run
    calls = []

    def interrupted(self, *args):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return run(self, *args)

    monkeypatch.setattr(master.KernelLoop, "run", interrupted)
    with pytest.raises(KeyboardInterrupt):
        simulate_system(boom_suspension(fmu_dir, 2), 10.0, 1e-3, output=tmp_path / "r.csv", engine="c",
                        progress=False)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_a_real_ctrl_c_stops_the_c_kernel_between_chunks_and_leaves_no_file(ssp_files, tmp_path):
    out = tmp_path / "r.csv"
    process = popen_interruptible([sys.executable, "-m", "sprayboom.cli", "simulate", str(ssp_files[2]), "--stop-time",
                                "3600", "--output", str(out), "--engine", "c"], cwd=ROOT, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    partial = tmp_path / "r.csv.part"
    for _ in range(600):  # until the first chunk is in the file: the kernel is running
        if partial.is_file() and partial.stat().st_size > 10_000:
            break
        time.sleep(0.05)
    else:
        process.kill()
        pytest.fail("the run did not start writing within 30 s")
    process.send_signal(signal.SIGINT)
    try:
        _, err = process.communicate(timeout=10)  # a chunk lasts about 0.25 s
    except subprocess.TimeoutExpired:
        process.kill()
        pytest.fail("Ctrl-C did not stop the run within 10 s")
    assert process.returncode == 130 and "sprayboom: interrupted" in err
    assert list(tmp_path.iterdir()) == []


def _small_file_limit() -> None:
    # a write past 2 MB fails with EFBIG, as on a full disk (the signal would kill the process)
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (2_000_000, 2_000_000))


def test_a_full_disk_is_one_line_naming_the_file_and_leaves_no_partial_file(ssp_files, tmp_path):
    out = tmp_path / "r.csv"
    result = subprocess.run([sys.executable, "-m", "sprayboom.cli", "simulate", str(ssp_files[2]), "--stop-time", "10",
                             "--output", str(out)], capture_output=True, text=True, cwd=ROOT,
                            preexec_fn=_small_file_limit)
    assert result.returncode == 1
    line = one_line(result.stderr)
    assert f"writing {out} failed: File too large (no partial file is left)" in line
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------- 11: typed values


def _hand_written(folder: Path, fmu, parameters: str, units: str = "", extra_files: dict | None = None) -> Path:
    (folder / "fmus").mkdir(parents=True, exist_ok=True)
    for m in ("Track", "BoomController"):
        (folder / "fmus" / f"{m}.fmu").write_bytes(fmu(m, 2).read_bytes())
    for name, text in (extra_files or {}).items():
        (folder / name).write_text(text)
    (folder / "SystemStructure.ssd").write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
        'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
        'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="hand">'
        '<ssd:System name="hand"><ssd:Elements>'
        f'<ssd:Component name="Track" source="fmus/Track.fmu">{parameters}</ssd:Component>'
        '<ssd:Component name="BoomController" source="fmus/BoomController.fmu"/>'
        f'</ssd:Elements></ssd:System>{units}</ssd:SystemStructureDescription>\n')
    return folder


def _inline(*values: str) -> str:
    body = "".join(values)
    return ('<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues><ssv:ParameterSet version="1.0" '
            f'name="p"><ssv:Parameters>{body}</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues>'
            '</ssd:ParameterBinding></ssd:ParameterBindings>')


def _p(name: str, kind: str, value: str, unit: str | None = None) -> str:
    u = f' unit="{unit}"' if unit else ""
    return f'<ssv:Parameter name="{name}"><ssv:{kind} value="{value}"{u}/></ssv:Parameter>'


KMH = ('<ssd:Units><ssc:Unit name="km/h"><ssc:BaseUnit m="1" s="-1" factor="0.2777777777777778"/></ssc:Unit>'
       '<ssc:Unit name="kg"><ssc:BaseUnit kg="1"/></ssc:Unit></ssd:Units>')


def test_ssp_values_are_typed_by_their_variable_and_converted_by_their_unit(fmu, tmp_path):
    folder = _hand_written(tmp_path / "a", fmu, _inline(_p("track", "Real", "1.0"), _p("speed", "Real", "18", "km/h"),
                                                        _p("repeat", "String", "false")), KMH)
    track = read_ssp(folder, validate=False).component("Track").parameters
    assert track == {"track": 1, "speed": pytest.approx(5.0, rel=1e-15), "repeat": False}
    assert type(track["track"]) is int and track["repeat"] is False
    folder = _hand_written(tmp_path / "b", fmu, _inline(_p("track", "Real", "1.5")))
    with pytest.raises(SystemDescriptionError, match=r"Track.track = '1.5' is not a valid Int32 value"):
        read_ssp(folder, validate=False)
    folder = _hand_written(tmp_path / "c", fmu, _inline(_p("speed", "Real", "5", "mph")), KMH)
    with pytest.raises(SystemDescriptionError, match="parameter Track.speed: unit 'mph' has no definition"):
        read_ssp(folder, validate=False)
    folder = _hand_written(tmp_path / "d", fmu, _inline(_p("speed", "Real", "5", "kg")), KMH)
    with pytest.raises(SystemDescriptionError, match=r"unit 'kg' \(kg\) cannot be converted to 'm/s' \(m s-1\): different base units"):
        read_ssp(folder, validate=False)
    folder = _hand_written(tmp_path / "e", fmu, _inline(_p("repeat", "Boolean", "maybe")))
    with pytest.raises(SystemDescriptionError, match="Track.repeat = 'maybe' is not a valid Boolean value: give true "
                                                     "or false"):
        read_ssp(folder, validate=False)


def test_set_values_on_the_command_line_go_through_the_same_parser(ssp_files, tmp_path, capsys):
    base = ["simulate", str(ssp_files[2]), "--stop-time", "0.05", "--output", str(tmp_path / "r.csv")]
    assert cli_main(base + ["--set", "Track.track=1.5"]) == 1
    assert "Track.track = '1.5' is not a valid Int32 value" in one_line(capsys.readouterr().err)
    for word in ("off", "no"):
        assert cli_main(base + ["--set", f"BoomController.enabled={word}"]) == 1
        assert (f"BoomController.enabled = '{word}' is not a valid Boolean value: give true or false (any case), "
                "or 1 or 0") in one_line(capsys.readouterr().err)
    for word, active in (("False", False), ("TRUE", True), ("0", False)):
        assert cli_main(base + ["--set", f"BoomController.enabled={word}", "--record", "BoomController.u_left"]) == 0
        capsys.readouterr()
        u = np.array([float(x.split(",")[1]) for x in (tmp_path / "r.csv").read_text().splitlines()[1:]])
        assert (np.abs(u).max() > 0) == active, word


# ---------------------------------------------------------------- 12: self-loops


def test_a_feedthrough_self_loop_is_refused_like_a_loop_between_components(fmu_dir):
    s = boom_suspension(fmu_dir, 2)
    loop = System(s.name, s.components, tuple(c for c in s.connections if c.target != "BoomController.a_right")
                  + (Connection("BoomController.u_left", "BoomController.a_right", 10.0,
                                              suppress_unit_conversion=True),))
    with pytest.raises(SystemDescriptionError, match=r"algebraic loop between BoomController(.|\n)*"
                                                     r"BoomController.u_left -> BoomController.a_right"):
        simulate_system(loop, 0.1, 1e-3, progress=False)
    # the loop through the plant, whose accelerations do not feed through from u, is broken there
    assert stepping_order(s, master.check_system(s))[-2:] == ["BoomPlant", "BoomController"]


def test_a_self_loop_without_feedthrough_runs_with_a_one_step_delay(fmu_dir):
    s = boom_suspension(fmu_dir, 2)
    plant_loop = System("self", tuple(c for c in s.components if c.name != "BoomController"),
                        tuple(c for c in s.connections if "BoomController" not in (c.source_component,
                                                                                      c.target_component))
                        + (Connection("BoomPlant.rod_left", "BoomPlant.u_left", -0.5),))
    r = simulate_system(plant_loop, 2.0, 1e-3, outputs=["BoomPlant.rod_left", "BoomPlant.u_left"], progress=False)
    np.testing.assert_array_equal(r["BoomPlant.u_left"][1:], -0.5 * r["BoomPlant.rod_left"][:-1])
    assert np.abs(r["BoomPlant.rod_left"]).max() > 1e-4


# ---------------------------------------------------------------- 13: malformed files


def test_a_malformed_parameter_file_is_named_with_line_and_column(fmu, tmp_path):
    binding = '<ssd:ParameterBindings><ssd:ParameterBinding source="p.ssv"/></ssd:ParameterBindings>'
    folder = _hand_written(tmp_path / "s", fmu, binding, extra_files={
        "p.ssv": '<?xml version="1.0"?>\n<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/'
                 'SystemStructureParameterValues" version="1.0" name="p">\n  <ssv:Parameters>\n'
                 '    <ssv:Parameter name="speed"><ssv:Real value="2"></ssv:Parameter>\n'})
    with pytest.raises(SystemDescriptionError, match=rf"parameter file {folder / 'p.ssv'}, line 4, column \d+: not "
                                                     "well-formed XML \\(mismatched tag\\)"):
        read_ssp(folder, validate=False)


@pytest.mark.parametrize("body, where", [
    ("0,0\nnan,0.01\n", "line 3, column 1 (time): 'nan' is not a finite number"),
    ("0,0\n1,abc\n", "line 3, column 2 (BoomPlant.u_left): 'abc' is not a finite number"),
    ("0,0\n1,0.01,7\n", "line 3: 3 cells, the header has 2"),
    ("0,0\n2,0\n1,0\n", "line 4, column 1 (time): time 1.0 s is before the previous 2.0 s (times must not decrease)"),
])
def test_a_bad_input_csv_cell_is_named_by_file_line_and_column(fmu, tmp_path, body, where):
    path = tmp_path / "u.csv"
    path.write_text('"time","BoomPlant.u_left"\n' + body)
    plant = System("plant", (ComponentSpec("BoomPlant", fmu("BoomPlant", 2)),), ())
    with pytest.raises(InputError) as error:
        simulate_system(plant, 1.0, 1e-3, inputs=path, progress=False)
    assert str(error.value) == f"input file {path}, {where}"


def test_non_finite_times_in_an_input_array_are_refused(fmu):
    plant = System("plant", (ComponentSpec("BoomPlant", fmu("BoomPlant", 2)),), ())
    with pytest.raises(InputError, match="row 1 of 'time': time nan is not a finite number"):
        simulate_system(plant, 1.0, 1e-3, inputs={"time": [0.0, np.nan], "BoomPlant.u_left": [0.0, 1.0]},
                        progress=False)


# ---------------------------------------------------------------- 14: sources inside the system file


def test_fmus_from_outside_the_system_file_need_an_explicit_option(fmu, tmp_path, capsys):
    outside = tmp_path / "elsewhere" / "Track.fmu"
    outside.parent.mkdir()
    outside.write_bytes(fmu("Track", 2).read_bytes())
    for source in ("../elsewhere/Track.fmu", str(outside)):
        folder = tmp_path / "system"
        _hand_written(folder, fmu, "")
        ssd = folder / "SystemStructure.ssd"
        ssd.write_text(ssd.read_text().replace('source="fmus/Track.fmu"', f'source="{source}"'))
        with pytest.raises(SystemDescriptionError, match=f"component Track: source '{source}' resolves to {outside}, "
                                                         "outside the system's own folder or archive"):
            read_ssp(folder, validate=False)
        assert read_ssp(folder, validate=False, allow_outside=True).component("Track").fmu == outside
    archive = tmp_path / "outside.ssp"
    with zipfile.ZipFile(archive, "w") as z:
        z.write(folder / "SystemStructure.ssd", "SystemStructure.ssd")
        z.write(folder / "fmus" / "BoomController.fmu", "fmus/BoomController.fmu")
    out = tmp_path / "r.csv"
    assert cli_main(["simulate", str(archive), "--stop-time", "0.01", "--step-size", "0.001", "--output", str(out)]) == 1
    assert "outside the system's own folder or archive" in one_line(capsys.readouterr().err)
    assert cli_main(["simulate", str(archive), "--stop-time", "0.01", "--step-size", "0.001", "--output", str(out),
                     "--allow-outside-sources"]) == 0
    assert out.is_file()


def test_our_own_ssp_files_still_load_and_run(ssp_files):
    system = read_ssp(ssp_files[3])
    assert simulate_system(write_and_read(system, ssp_files[3].parent / "again.ssp"), 0.01, 1e-3,
                           progress=False).shape == (11,)


def write_and_read(system: System, path: Path) -> System:
    return read_ssp(write_ssp(system, path))
