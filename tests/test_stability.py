"""The stability criterion (sprayboom.studies.stability) on constructed runs of 600 s, judged as gate (c) judges."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from sprayboom.studies.stability import (JUDGED, RULE, Limits, StabilityError, StabilityMonitor, assess_stability,
                                         off_reference, shortest_judged_run_s, window_rms)

DT = 1e-3
T = np.arange(0.0, 600.0 + DT / 2, DT)
STROKE, STOP_ZONE, U_MAX = 0.297, 0.01, 0.12
LIMITS = Limits(STROKE, STOP_ZONE, U_MAX)
RNG = np.random.default_rng(2026)


def run(tip=None, rod=None, u=None, t=T, tip_right=None):
    names = list(JUDGED)
    out = np.zeros(t.size, dtype=[("time", float)] + [(n, float) for n in names])
    out["time"] = t
    out["BoomPlant.tip_left"] = tip if tip is not None else 0.0
    out["BoomPlant.tip_right"] = tip_right if tip_right is not None else (tip if tip is not None else 0.0)
    for side in ("left", "right"):
        out[f"BoomPlant.rod_{side}"] = rod if rod is not None else 0.0
        out[f"BoomController.u_{side}"] = u if u is not None else 0.0
    return out


@lru_cache(maxsize=None)
def _unit_noise(seed: int, n: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    f, phase = rng.uniform(0.3, 4.0, 16), rng.uniform(0, 2 * np.pi, 16)
    t = np.arange(n) * DT
    x = sum(np.sin(2 * np.pi * fk * t + pk) for fk, pk in zip(f, phase))
    x /= np.std(x)
    x.flags.writeable = False
    return x


def noise(rms, t=T, seed=1):
    """Band-limited noise of RMS ``rms``: random tones over the boom's 0.3-4 Hz band."""
    return rms * _unit_noise(seed, t.size)


def judge(off, on, **kw):
    return assess_stability(off, on, stroke_m=STROKE, stop_zone_m=STOP_ZONE, u_max_m=U_MAX, **kw)


def monitored(off, on, duration_s=600.0, chunk_s=5.0):
    """Feed ``on`` to a StabilityMonitor chunk by chunk, as the master does; the rows it let run."""
    monitor = StabilityMonitor(off_reference(off), LIMITS, duration_s, DT)
    rows = np.column_stack([on[n] for n in JUDGED])
    step = int(round(chunk_s / DT))
    end = on.size
    if monitor(on["time"][:1], rows[:1]):
        end = 1
    else:
        for k in range(1, on.size, step):
            if monitor(on["time"][k:k + step], rows[k:k + step]):
                end = min(on.size, k + step)
                break
    return monitor, on[:end]


def test_stationary_noise_on_a_track_that_gets_rougher_and_calmer_is_stable():
    """The track's roughness changes along its length (x3 rougher from 150 s, then calmer than at
    the start from 400 s); the controller halves the motion throughout: stable, growth near 1."""
    level = np.select([T < 150, T < 400], [1.0, 3.0], 0.5)
    off = run(tip=noise(0.02) * level, tip_right=noise(0.02, seed=2) * level)
    on = run(tip=noise(0.01, seed=3) * level, tip_right=noise(0.01, seed=4) * level, rod=noise(0.003, seed=5) * level,
             u=noise(0.004, seed=6) * level)
    verdict = judge(off, on)
    assert verdict.stable, verdict.reason
    assert verdict.judged_on == "a, b, c, d" and verdict.windows == 19
    assert verdict.growth == pytest.approx(1.0, abs=0.15) and verdict.harm < 0.5


def test_an_oscillation_growing_exponentially_from_200_s_is_unstable():
    off = run(tip=noise(0.02), tip_right=noise(0.02, seed=2))
    grow = np.where(T < 200.0, 1.0, np.exp((T - 200.0) / 120.0))  # x28 by 600 s
    tip = noise(0.005, seed=3) + 0.002 * np.sin(2 * np.pi * 1.5 * T) * grow
    verdict = judge(off, run(tip=tip, tip_right=noise(0.005, seed=4), u=noise(0.003, seed=6)))
    assert not verdict.stable
    assert "tip_left" in verdict.reason and ("grows" in verdict.reason or "exceeds" in verdict.reason)


def test_growth_alone_is_caught_where_no_window_harms():
    """Growth from 0.3x to 0.9x the off motion never exceeds 2 x off + 2 mm in a window (no harm),
    but the late ratio is 3x the early one: the growth test flags it."""
    off = run(tip=noise(0.02), tip_right=noise(0.02, seed=2))
    ramp = np.interp(T, [0, 200, 600], [0.3, 0.3, 0.9])
    verdict = judge(off, run(tip=noise(0.02, seed=3) * ramp, tip_right=noise(0.006, seed=4)))
    assert not verdict.stable and verdict.harm < 1.0
    assert "tip_left on/off RMS ratio grows" in verdict.reason and verdict.growth > 2.5


def test_growth_of_motion_below_2_mm_is_not_instability():
    """Tiny motion (a stuck boom, 0.1 to 0.9 mm RMS) growing 9-fold is below the 2 mm floor."""
    off = run(tip=noise(0.002), tip_right=noise(0.002, seed=2))
    ramp = np.interp(T, [0, 200, 600], [0.05, 0.05, 0.45])
    verdict = judge(off, run(tip=noise(0.002, seed=3) * ramp, tip_right=noise(0.0001, seed=4)))
    assert verdict.stable, verdict.reason
    assert verdict.growth > 5.0


def test_a_limit_cycle_held_at_the_clamp_is_unstable():
    off = run(tip=noise(0.02), tip_right=noise(0.02, seed=2))
    u = np.clip(0.5 * np.sin(2 * np.pi * 2.0 * T), -U_MAX, U_MAX)  # held at the clamp most of every period
    # a limit cycle of constant amplitude: no growth, and a tip motion under the harm bound
    verdict = judge(off, run(tip=noise(0.02, seed=3), tip_right=noise(0.02, seed=4), u=u))
    assert not verdict.stable and "clamp" in verdict.reason and verdict.clamp_share > 0.5
    assert verdict.harm < 1.0
    touch = noise(0.01, seed=6)  # a single short touch is allowed
    touch[300000:300050] = U_MAX
    assert judge(off, run(tip=noise(0.01, seed=3), u=touch)).stable


def test_a_stuck_rod_that_slips_now_and_then_is_stable():
    """The rods stand still but for a slip of a fraction of a millimetre every 40-90 s; the tips
    move with the mount (the controller-off run does the same)."""
    rod = np.zeros(T.size)
    for start in RNG.uniform(20, 580, 9):
        rod[T >= start] += RNG.uniform(-4e-4, 4e-4)
    tips = noise(0.015), noise(0.015, seed=2)
    off = run(tip=tips[0], tip_right=tips[1], rod=rod)
    on = run(tip=tips[0] * 0.7, tip_right=tips[1] * 0.7, rod=rod * 1.5, u=noise(0.001, seed=6))
    assert judge(off, off).stable  # the off run judged as the on run: the negative control
    verdict = judge(off, on)
    assert verdict.stable, verdict.reason


def test_harm_in_one_window_is_unstable_and_names_the_window():
    off = run(tip=noise(0.01), tip_right=noise(0.01, seed=2))
    tip = noise(0.01, seed=3)
    burst = (T >= 250) & (T < 280)
    tip[burst] *= 3.5  # 35 mm RMS against 2 x 10 mm + 2 mm = 22 mm
    verdict = judge(off, run(tip=tip, tip_right=noise(0.01, seed=4)))
    assert not verdict.stable and verdict.harm > 1.4
    assert "tip_left RMS" in verdict.reason and "window 9 (250-280 s)" in verdict.reason


def test_the_end_stop_and_non_finite_signals():
    off = run(tip=noise(0.02))
    rod = noise(0.004, seed=5)
    rod[40000] = 0.5 * STROKE - STOP_ZONE + 1e-4
    verdict = judge(off, run(tip=noise(0.01, seed=3), rod=rod))
    assert not verdict.stable and verdict.end_stop and "end stop" in verdict.reason
    tip = noise(0.01, seed=3)
    tip[100] = np.nan
    assert judge(off, run(tip=tip)).reason == "a signal is not finite"


def test_a_run_under_ten_windows_is_judged_without_the_growth_test_and_says_so():
    t = np.arange(0.0, 60.0 + DT / 2, DT)
    off = run(tip=noise(0.02, t=t), t=t)
    grow = np.exp(t / 20.0)  # x20 over the run, but one window: only harm can see it
    verdict = judge(off, run(tip=noise(0.004, t=t, seed=3) * grow, t=t))
    assert verdict.judged_on == "a, b, d" and verdict.windows == 1 and np.isnan(verdict.growth)
    assert verdict.stable == (verdict.harm <= 1.0)


def test_a_run_without_a_whole_window_is_refused():
    t = np.arange(0.0, shortest_judged_run_s() - 1.0, DT)
    with pytest.raises(StabilityError, match="cannot be judged.*run at least 40 s"):
        judge(run(tip=noise(0.02, t=t), t=t), run(tip=noise(0.01, t=t), t=t))


def test_window_rms_is_the_rms_about_each_windows_mean():
    x = np.where(T < 40, 1.0, 0.0) + np.where((T >= 40) & (T < 70), np.sin(2 * np.pi * T), 0.0)
    rms = window_rms(T, x, 3)
    assert rms[0] == pytest.approx(0.0, abs=1e-12)  # a constant about its own mean
    assert rms[1] == pytest.approx(np.sqrt(0.5), rel=1e-6)
    assert rms[2] == 0.0


def kinds(reason: str) -> set[str]:
    """Which tests a verdict's reason names."""
    marks = {"harm": "off + ", "growth": "ratio grows", "clamp": "at its clamp", "end stop": "end stop",
             "bounds": "m >= ", "finite": "not finite"}
    return {k for k, mark in marks.items() if mark in reason}


@pytest.mark.parametrize("case", ["harm", "clamp", "end stop", "growth only", "stable"])
def test_early_stop_gives_the_full_runs_verdict(case):
    """A monitored run stops once (a), (b) or (d) holds; judging what ran gives the full run's
    verdict. A run that is only growing (test (c)) or stable runs to its end."""
    off = run(tip=noise(0.01), tip_right=noise(0.01, seed=2))
    tip, u, rod = noise(0.008, seed=3), noise(0.002, seed=6), noise(0.002, seed=5)
    if case == "harm":
        tip = tip * np.where(T < 130, 1.0, 4.0)
    elif case == "clamp":
        u = np.where((T > 300) & (T < 300.5), U_MAX, u)
    elif case == "end stop":
        rod = np.where(T > 450, 0.2, rod)
    elif case == "growth only":
        tip = noise(0.01, seed=3) * np.interp(T, [0, 200, 600], [0.3, 0.3, 0.9])
    on = run(tip=tip, tip_right=noise(0.008, seed=4), u=u, rod=rod)
    full = judge(off, on)
    monitor, ran = monitored(off, on)
    early = judge(off_reference(off), ran, duration_s=600.0)
    assert early.stable == full.stable
    if case in ("harm", "clamp", "end stop"):
        assert not full.stable and monitor.stopped_at is not None and monitor.stopped_at < 600.0
        assert early.judged_until_s == monitor.stopped_at
        assert kinds(early.reason) and kinds(early.reason) <= kinds(full.reason)
    else:
        assert monitor.stopped_at is None and ran.size == on.size and early == full
    assert full.stable == (case == "stable")


def test_the_rule_is_the_decision():
    """The numbers of the decision of 2026-12-21 (DESIGN.md)."""
    assert (RULE.settle_s, RULE.window_s, RULE.harm_factor, RULE.harm_offset_m) == (10.0, 30.0, 2.0, 0.002)
    assert (RULE.growth_limit, RULE.growth_windows, RULE.growth_min_rms_m) == (1.5, 5, 0.002)
    assert (RULE.clamp_share, RULE.clamp_episode_s, RULE.tip_limit_m) == (0.01, 0.2, 0.5)
    assert RULE.windows(600.0) == 19 and RULE.windows(60.0) == 1 and RULE.windows(39.0) == 0
