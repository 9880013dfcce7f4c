"""Long runs in the C harness with a host clock that multiplies (t = k h) and one that
accumulates (t += h). The accumulated clock drifts from k h by about 1e-10 s after 10^5 steps of
1 ms and by 5e-5 s after a day (the FMUs used to fail after 13.55 h, issue 10 item 5); the FMUs
follow the host's communication points and index what they sample on their own clock, so that
the two clocks give the same samples. benchmarks/host_clocks.py prints the differences.
benchmarks/fmu_24h.py runs the full day. Also: the harness sets an Enumeration parameter."""

from __future__ import annotations

import numpy as np
import pytest

from sprayboom.cosim.master import simulate_system
from sprayboom.fmubuild.harness import FmuBinary, harness_config, host_clock_runs, run_harness
from sprayboom.models.suspension import boom_suspension

MODELS = ("Track", "Tractor", "BoomPlant", "BoomController")
TARGETS = [(m, v) for m in MODELS for v in (2, 3)]
STEPS = 100_000
RECORD_EVERY = 5


@pytest.mark.parametrize("model, version", TARGETS, ids=[f"{m}-fmi{v}" for m, v in TARGETS])
def test_both_host_clocks_give_the_same_outputs(fmu, c_tools, tmp_path, model, version):
    """10^5 steps of 1 ms, the same inputs (from the step count), every output every 5 steps. The
    FMUs index what they sample (BoomPlant's noise, Track's profile, BoomController's instants) on
    their own clock, the host's step sizes summed exactly, so that only the mechanics, whose
    sub-steps start at the host's time, see the clocks' 1e-10 s: Track and BoomController give the
    same bits, Tractor and BoomPlant agree to round-off, 4e-12 of an output's range at most (before, BoomPlant drew other noise samples
    from step 11620 on: 0.1 m/s2 on the accelerometers)."""
    runs = host_clock_runs(c_tools["fmu_harness"], FmuBinary.unpack(fmu(model, version), tmp_path / "fmu"), model,
                           STEPS, RECORD_EVERY)
    assert runs["multiply"].shape == (STEPS // RECORD_EVERY, runs["outputs"].size + 1)
    scale = np.abs(runs["multiply"][:, 1:]).max(axis=0)
    difference = np.abs(runs["multiply"][:, 1:] - runs["accumulate"][:, 1:]).max(axis=0)
    if model in ("Track", "BoomController"):
        assert difference.max() == 0.0, dict(zip(runs["outputs"], difference))
    else:
        assert (difference <= 1e-10 * scale).all(), dict(zip(runs["outputs"], difference / scale))


@pytest.mark.parametrize("version", (2, 3))
def test_the_harness_sets_an_enumeration_by_value_or_item_name(fmu, c_tools, tmp_path, version):
    """Track.track through the harness (FMI 2 Integer, FMI 3 Int64 access): an item's name is its
    value; a value outside the items stops the run with the FMU's message naming the variable."""
    binary = FmuBinary.unpack(fmu("Track", version), tmp_path / "fmu")

    def run(track):
        config = harness_config({"Track": binary}, {"Track": {"track": track}}, [], [], ["Track.z_fl", "Track.z_rr"],
                                1e-3, 2000)
        return run_harness(c_tools["fmu_harness"], config, timeout=60)

    smooth, by_name, rough, outside = run(1), run("smooth"), run(2), run(3)
    assert smooth.returncode == by_name.returncode == rough.returncode == 0, smooth.stderr + rough.stderr
    assert smooth.report["output"] == by_name.report["output"] != rough.report["output"]
    assert outside.returncode == 2
    setter = "fmi2SetInteger" if version == 2 else "fmi3SetInt64"
    assert f"set parameter returned 3: {setter}: track = 3 is outside its range [0, 2]" in outside.stderr


CLOSED_LOOP = ["Track.z_fl", "Tractor.x_mount", "BoomPlant.a_left", "BoomPlant.a_right", "BoomPlant.tip_left",
               "BoomPlant.tip_right", "BoomPlant.rod_left", "BoomController.u_left", "BoomController.u_right"]


@pytest.mark.parametrize("version", (2, 3))
def test_the_closed_loop_in_our_master_is_the_same_on_both_clocks(fmu_dir, version):
    """10^5 steps of 1 ms, controller on: the master's communication points t = k h against t += h
    (1e-10 s apart at the end). Before, the accelerometers drew other noise samples from 11.6 s on
    and the tips parted by 3e-5 m (cofmupy adds up its time); now every signal agrees to round-off.
    The Python loop adds up its time as the C kernel does (bit for bit)."""
    system = boom_suspension(fmu_dir, version)
    runs = {clock: simulate_system(system, 100.0, 1e-3, outputs=CLOSED_LOOP, output_interval=0.01, clock=clock,
                                   progress=False) for clock in ("multiply", "accumulate")}
    for name in CLOSED_LOOP:
        scale = np.abs(runs["multiply"][name]).max()
        assert scale > 0, name
        assert np.abs(runs["accumulate"][name] - runs["multiply"][name]).max() <= 1e-9 * scale, name
    short = simulate_system(system, 0.5, 1e-3, outputs=CLOSED_LOOP, clock="accumulate", engine="python",
                            progress=False)
    kernel = simulate_system(system, 0.5, 1e-3, outputs=CLOSED_LOOP, clock="accumulate", engine="c", progress=False)
    for name in CLOSED_LOOP:
        np.testing.assert_array_equal(short[name], kernel[name], err_msg=name)
