"""The C stepping kernel: the same bits as the Python loop, errors as informative, a cached build,
and a clear way out where no C compiler exists."""

from __future__ import annotations

import numpy as np
import pytest

from sprayboom.common.errors import FMUError
from sprayboom.cosim import kernel
from sprayboom.cosim.master import RunStats, simulate_system
from sprayboom.cosim.system import ComponentSpec, Connection, System
from sprayboom.models.suspension import boom_suspension


def assert_same_bits(a: np.ndarray, b: np.ndarray) -> None:
    assert a.dtype.names == b.dtype.names and a.shape == b.shape
    for name in a.dtype.names:
        np.testing.assert_array_equal(a[name].view(np.uint64), b[name].view(np.uint64), err_msg=name)


@pytest.mark.parametrize("version", (2, 3))
@pytest.mark.parametrize("scheme", ("gauss-seidel", "jacobi"))
def test_kernel_equals_the_python_loop_bit_for_bit_on_the_closed_loop(fmu_dir, version, scheme):
    system = boom_suspension(fmu_dir, version, controller_enabled=True)
    runs = {}
    for engine in ("python", "c"):
        stats = RunStats()
        runs[engine] = simulate_system(system, 4.0, 1e-3, scheme=scheme, engine=engine, progress=False, stats=stats)
        assert stats.engine == engine
    assert_same_bits(runs["python"], runs["c"])
    assert np.abs(runs["c"]["BoomController.u_left"]).max() > 1e-4  # the loop is closed and active


def test_kernel_equals_the_python_loop_with_conversions_inputs_and_an_interval(fmu):
    """Converted connections (gathered), external inputs (interpolated per chunk) and a recording interval."""
    system = System("open", (ComponentSpec("Track", fmu("Track", 3), {"track": 2}),
                             ComponentSpec("Tractor", fmu("Tractor", 3)),
                             ComponentSpec("BoomPlant", fmu("BoomPlant", 3))),
                    (*[Connection(f"Track.{w}", f"Tractor.{w}", 1.5 if w == "z_fl" else 1.0) for w in
                       ("z_fl", "z_fr", "z_rl", "z_rr")],
                     Connection("Tractor.x_mount", "BoomPlant.x_mount", 0.5, 1e-3),
                     *[Connection(f"Tractor.{m}", f"BoomPlant.{m}") for m in ("v_mount", "psi_mount", "r_mount")]))
    t = np.linspace(0.0, 3.0, 7)
    inputs = {"time": t, "BoomPlant.u_left": 0.01 * np.sin(t), "BoomPlant.u_right": 0.005 * np.cos(3 * t)}
    record = ["BoomPlant.u_left", "BoomPlant.x_mount", "Tractor.x_mount", "BoomPlant.tip_left", "BoomPlant.rod_left"]
    runs = [simulate_system(system, 3.0, 1e-3, engine=e, inputs=inputs, outputs=record, output_interval=0.01,
                            progress=False) for e in ("python", "c")]
    assert_same_bits(*runs)
    r = runs[1]
    assert len(r) == 301
    # a recorded input is the value applied during the step that ended at the row's time
    np.testing.assert_allclose(r["BoomPlant.u_left"][1:], np.interp(r["time"][1:] - 1e-3, t, 0.01 * np.sin(t)),
                               rtol=0, atol=1e-15)
    np.testing.assert_array_equal(r["BoomPlant.x_mount"], 0.5 * r["Tractor.x_mount"] + 1e-3)


def overflowing_setpoint(fmu_dir, version: int) -> System:
    """u_left = 1e308 x distance: finite until the tractor has travelled 1.8 m (t = 1.294 s), then inf."""
    s = boom_suspension(fmu_dir, version, controller_enabled=False)
    connections = tuple(c for c in s.connections if c.target != "BoomPlant.u_left")
    return System(s.name, s.components, connections + (Connection("Track.distance", "BoomPlant.u_left", 1e308),))


@pytest.mark.parametrize("version", (2, 3))
def test_an_error_inside_the_kernel_names_component_variable_time_and_carries_the_log(fmu_dir, version):
    messages = []
    for engine in ("c", "python"):
        with pytest.raises(FMUError) as error, np.errstate(over="ignore"):
            simulate_system(overflowing_setpoint(fmu_dir, version), 3.0, 1e-3, engine=engine, progress=False)
        messages.append(str(error.value))
    text = messages[0]
    assert text.startswith("BoomPlant: setting u_left, u_right = [inf, 0.0] at t = 1.294 s returned Error")
    assert "FMU log:" in text and f"fmi{version}Set{'Real' if version == 2 else 'Float64'}: u_left = inf is not " \
                                  "a finite number" in text
    assert messages[0] == messages[1]  # the two engines say the same


def test_a_failing_dostep_inside_the_kernel_is_named_with_the_log(fmu_dir):
    # BoomController samples inside any step, but one doStep takes at most 10^6 sample instants
    # (FMU_MAX_SUBSTEPS): a step of 1.5 s at Ts = 1 us is refused at once
    system = boom_suspension(fmu_dir, 3, parameters={"BoomController.Ts": 1e-6})
    with pytest.raises(FMUError, match=r"BoomController: doStep at t = 0 s returned Error(.|\n)*FMU log:(.|\n)*"
                                       r"communicationStepSize = 1.5 s spans 1.5e\+06 sample instants of Ts = 1e-06 s"):
        simulate_system(system, 3.0, 1.5, engine="c", progress=False)


def test_the_kernel_is_compiled_once_per_source_into_the_cache(tmp_path, monkeypatch):
    monkeypatch.setenv(kernel.CACHE_ENV, str(tmp_path))
    first = kernel.build_kernel()
    assert first.is_file() and first.is_relative_to(tmp_path / "kernel")
    built = first.stat().st_mtime_ns
    assert kernel.build_kernel() == first and first.stat().st_mtime_ns == built  # found, not rebuilt
    assert not list(first.parent.glob("*.part"))


def test_an_unwritable_cache_is_named(tmp_path, monkeypatch):
    (tmp_path / "file").write_text("")
    monkeypatch.setenv(kernel.CACHE_ENV, str(tmp_path / "file"))  # a file where the folder should be
    with pytest.raises(kernel.KernelUnavailable, match=f"cache folder {tmp_path / 'file'}/kernel/.* cannot be "
                                                       f"written .*set {kernel.CACHE_ENV} to a writable folder"):
        kernel.build_kernel()


def test_without_a_c_compiler_auto_falls_back_and_c_says_how(fmu_dir, tmp_path, monkeypatch):
    monkeypatch.setenv(kernel.CACHE_ENV, str(tmp_path))  # an empty cache: the kernel would need compiling
    monkeypatch.setattr(kernel, "find_c_compiler", lambda: None)
    system = boom_suspension(fmu_dir, 2)
    with pytest.raises(kernel.KernelUnavailable, match="no C compiler found: install gcc(.|\n)*engine='python'"):
        simulate_system(system, 0.1, 1e-3, engine="c", progress=False)
    stats = RunStats()
    with pytest.warns(RuntimeWarning, match="running the slower Python loop instead"):
        simulate_system(system, 0.1, 1e-3, progress=False, stats=stats)
    assert stats.engine == "python"


def test_the_profile_counts_every_call_of_the_step(fmu_dir):
    stats = RunStats(profile=True)
    simulate_system(boom_suspension(fmu_dir, 2), 0.5, 1e-3, engine="c", progress=False, stats=stats)
    kinds = [(owner, kind) for owner, kind, _ in stats.calls]
    assert [k for k in kinds if k[1] == "doStep"] == [(n, "doStep") for n in
                                                       ("Track", "Tractor", "BoomPlant", "BoomController")]
    assert stats.profile_ns.shape == (len(stats.calls),) and np.all(stats.profile_ns > 0)
    plant_step = stats.profile_ns[kinds.index(("BoomPlant", "doStep"))]
    assert plant_step == stats.profile_ns.max()  # the plant's doStep is the dearest call
    assert 0 < stats.timer_ns < 1000
