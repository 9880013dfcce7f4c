"""The stability criterion (studies.stability) on constructed runs."""

from __future__ import annotations

import numpy as np
import pytest

from studies.stability import SETTLE_S, StabilityError, assess_stability, shortest_judged_run_s, third_rms, third_rms_ratio

T = np.arange(0.0, 60.0, 1e-3)
STROKE, STOP_ZONE, U_MAX = 0.297, 0.01, 0.12


def run(tip=None, rod=None, u=None, t=T):
    names = [f"BoomPlant.{q}_{s}" for q in ("tip", "rod") for s in ("left", "right")]
    names += [f"BoomController.u_{s}" for s in ("left", "right")]
    out = np.zeros(t.size, dtype=[("time", float)] + [(n, float) for n in names])
    out["time"] = t
    for side in ("left", "right"):
        out[f"BoomPlant.tip_{side}"] = tip if tip is not None else 0.0
        out[f"BoomPlant.rod_{side}"] = rod if rod is not None else 0.0
        out[f"BoomController.u_{side}"] = u if u is not None else 0.0
    return out


def sine(amplitude, f=1.5, t=T):
    return amplitude * np.sin(2 * np.pi * f * t)


def judge(off, on):
    return assess_stability(off, on, stroke_m=STROKE, stop_zone_m=STOP_ZONE, u_max_m=U_MAX)


def test_a_stationary_run_is_stable():
    off = run(tip=sine(0.03))
    on = run(tip=sine(0.01), rod=sine(0.004), u=sine(0.01))
    verdict = judge(off, on)
    assert verdict.stable and verdict.reason == "" and verdict.growth == pytest.approx(1.0, abs=0.01)


def test_an_exponentially_growing_oscillation_is_not():
    grow = np.exp((T - 5.0) / 20.0)  # x2.7 every 20 s
    verdict = judge(run(tip=sine(0.03)), run(tip=sine(0.01) * grow, rod=sine(0.004), u=sine(0.01)))
    assert not verdict.stable and "tip_left RMS grows" in verdict.reason and verdict.growth > 1.5
    middle, last = third_rms((sine(0.01) * grow)[T >= SETTLE_S])  # the reason gives the RMS themselves
    assert f"(limit 1.5; {middle * 1e3:.3g} to {last * 1e3:.3g} mm)" in verdict.reason
    assert 1.5 * middle < last < 3.0 * middle


def test_growth_that_the_track_shows_is_excused_and_a_calming_track_excuses_nothing():
    rougher = np.where(T > 42.0, 2.0, 1.0)
    assert judge(run(tip=sine(0.03) * rougher), run(tip=sine(0.01) * rougher, u=sine(0.01))).stable
    calmer = np.where(T > 42.0, 0.5, 1.0)  # the on run keeps its level while the track calms: no growth
    assert judge(run(tip=sine(0.03) * calmer), run(tip=sine(0.01), u=sine(0.01))).stable
    # but a controller that grows 1.6-fold while the track calms is growing
    grows = np.where(T > 42.0, 1.6, 1.0)
    verdict = judge(run(tip=sine(0.03) * calmer), run(tip=sine(0.01) * grows, u=sine(0.01)))
    assert not verdict.stable and verdict.growth == pytest.approx(1.6, rel=0.02)


def test_a_limit_cycle_at_the_clamp_is_not_stable():
    u = np.clip(sine(0.5, f=20.0), -U_MAX, U_MAX)  # held at the clamp most of every period
    verdict = judge(run(tip=sine(0.03)), run(tip=sine(0.01), u=u))
    assert not verdict.stable and "clamp" in verdict.reason and verdict.clamp_share > 0.5
    # a single short touch is allowed
    touch = sine(0.01)
    touch[30000:30050] = U_MAX
    assert judge(run(tip=sine(0.03)), run(tip=sine(0.01), u=touch)).stable


def test_the_end_stop_and_non_finite_signals():
    rod = sine(0.004)
    rod[40000] = 0.5 * STROKE - STOP_ZONE + 1e-4
    verdict = judge(run(tip=sine(0.03)), run(tip=sine(0.01), rod=rod, u=sine(0.01)))
    assert not verdict.stable and verdict.end_stop and "end stop" in verdict.reason
    tip = sine(0.01)
    tip[100] = np.nan
    assert judge(run(tip=sine(0.03)), run(tip=tip)).reason == "a signal is not finite"


def test_a_run_too_short_to_judge_is_refused():
    t = np.arange(0.0, shortest_judged_run_s() - 1.0, 1e-3)
    with pytest.raises(StabilityError, match="cannot be judged.*run at least 20 s"):
        judge(run(tip=sine(0.03, t=t), t=t), run(tip=sine(0.01, t=t), t=t))


def test_third_rms_ratio():
    x = np.concatenate([np.ones(10), sine(1.0, t=np.arange(10) * 0.1), 2 * sine(1.0, t=np.arange(10) * 0.1)])
    assert third_rms_ratio(x) == pytest.approx(2.0)
