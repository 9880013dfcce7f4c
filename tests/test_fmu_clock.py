"""Long runs in the C harness with a host clock that multiplies (t = k h) and one that
accumulates (t += h). The accumulated clock drifts from k h by about 1e-10 s after 10^5 steps of
1 ms and by 5e-5 s after a day (the FMUs used to fail after 13.55 h, issue 10 item 5); the FMUs
follow the host's clock, and a sampled model keeps one sample per step of Ts on either.
benchmarks/fmu_24h.py runs the full day. Also: the harness sets an Enumeration parameter."""

from __future__ import annotations

import numpy as np
import pytest

from sprayboom.fmubuild.harness import FmuBinary, harness_config, run_harness, sine_inputs

MODELS = ("Track", "Tractor", "BoomPlant", "BoomController")
TARGETS = [(m, v) for m in MODELS for v in (2, 3)]
STEPS = 200_000


def finals(run) -> np.ndarray:
    out = run.report["output"]
    return np.array([float(x.split()[2]) for x in (out if isinstance(out, list) else [out])])


@pytest.mark.parametrize("model, version", TARGETS, ids=[f"{m}-fmi{v}" for m, v in TARGETS])
def test_both_host_clocks_run_and_agree(fmu, c_tools, tmp_path, model, version):
    binary = FmuBinary.unpack(fmu(model, version), tmp_path / "fmu")
    outputs = [f"{model}.{n}" for n, v in binary.variables.items() if v.causality == "output" and v.kind == "real"]
    runs = {}
    for clock in ("multiply", "accumulate"):
        config = harness_config({model: binary}, {}, [], sine_inputs(model, binary), outputs, 1e-3, STEPS,
                                clock=clock)
        runs[clock] = run_harness(c_tools["fmu_harness"], config, timeout=300)
        assert runs[clock].returncode == 0, runs[clock].stderr
    t_mul, t_acc = runs["multiply"].report["time_s"], runs["accumulate"].report["time_s"]
    assert t_mul == 200.0 and t_acc != t_mul  # the host clocks did part
    # the sine inputs, and what depends on absolute time, see the clocks' difference (1e-10 s),
    # no more: a sampled model that lost one step on one clock would differ by about 1e-2
    np.testing.assert_allclose(finals(runs["multiply"]), finals(runs["accumulate"]), rtol=1e-6, atol=1e-10)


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
