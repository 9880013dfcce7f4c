"""Physics of the BoomPlant FMU against what the hardware and the equations predict."""

from __future__ import annotations

import numpy as np
import pytest

from sprayboom.plant.linear_model import linearize, modes, position_loop_damping
from sprayboom.plant.parameters import default_parameters, linear_configuration
from sprayboom.plant.simulate import simulate_plant

QUIET = {"noise_rms": 0.0}
P = default_parameters()
AREA_BORE = np.pi / 4 * P["d_piston"] ** 2
AREA_ANNULUS = np.pi / 4 * (P["d_piston"] ** 2 - P["d_rod"] ** 2)


def times(duration, h=1e-3):
    return np.arange(0.0, duration + 0.5 * h, h)


def mount_motion(t, x=None, psi=None):
    """Mount inputs for position functions x(t), psi(t) given with their rates."""
    out = {}
    if x:
        out["x_mount"], out["v_mount"] = x[0](t), x[1](t)
    if psi:
        out["psi_mount"], out["r_mount"] = psi[0](t), psi[1](t)
    return out


def sine(amplitude, f_hz):
    w = 2 * np.pi * f_hz
    return (lambda t: amplitude * np.sin(w * t), lambda t: amplitude * w * np.cos(w * t))


def test_zero_inputs_keep_the_boom_at_rest(plant_fmu):
    for version in (2, 3):
        r = simulate_plant(plant_fmu(version), times(5.0), parameters=QUIET)
        for name in r.dtype.names[1:]:
            assert np.all(r[name] == 0.0), name


def stribeck_curve(v, level):
    """The declared steady friction without its viscous part: L (1 + (r - 1) exp(-(v/v_s)^2))."""
    return level * (1.0 + (P["static_ratio"] - 1.0) * np.exp(-(v / P["v_stribeck"]) ** 2))


def test_ramp_is_followed_with_a_lag_that_grows_with_coulomb_friction(plant_fmu):
    """At 30 mm/s, where the Stribeck curve has fallen to the Coulomb level and sliding is steady
    (more slowly the seals stick and slip), each cylinder lags its setpoint by its friction over
    the position loop's stiffness Kp A."""
    t = times(3.5)
    speed = 0.03  # m/s: 90 mm at the end
    ramp = np.clip((t - 0.5) * speed, 0.0, None)
    lags = []
    for coulomb in (0.0, 100.0, 200.0, 400.0):
        r = simulate_plant(plant_fmu(2), t, {"u_left": ramp, "u_right": ramp},
                           {**QUIET, "F_coulomb": coulomb, "mu_seal": 0.0})
        assert r["rod_left"][-1] > 0.07  # it follows
        lags.append(np.mean((ramp - r["rod_left"])[t > 2.5]))
    assert all(b > a for a, b in zip(lags, lags[1:])), lags
    # 100 N more Coulomb friction per cylinder costs F / (Kp A) more lag, F being the steady
    # friction that adds at the ramp speed after the dither factor
    extra_friction = stribeck_curve(speed, P["dither_factor"] * 100.0)
    assert lags[2] - lags[1] == pytest.approx(extra_friction / (P["Kp"] * AREA_BORE), rel=0.05)


@pytest.mark.parametrize("step_m", [-1e-3, 2e-3])
def test_seals_below_breakaway_hold_the_rods_still(plant_fmu, step_m):
    """A setpoint step whose position-loop force stays below breakaway: past the presliding
    displacement (bounded by the force over the seal's bristle stiffness) the rods do not creep."""
    t = times(60.0)
    u = np.full(t.size, step_m)
    r = simulate_plant(plant_fmu(2), t, {"u_left": u, "u_right": u}, QUIET)
    force = r["pA_left"] * AREA_BORE - r["pB_left"] * AREA_ANNULUS
    breakaway = P["dither_factor"] * P["static_ratio"] * P["F_coulomb"]
    assert np.abs(force).max() < breakaway  # the step stays below breakaway
    sigma0 = breakaway / P["x_presliding_seal"]
    settled = t >= 1.0
    assert np.abs(r["rod_left"][settled]).max() <= np.abs(force).max() / sigma0
    assert np.ptp(r["rod_left"][settled]) < 1e-6  # less than 1 um over the remaining 59 s
    assert np.ptp(r["rod_right"][settled]) < 1e-6


def test_seals_above_breakaway_let_the_rods_move(plant_fmu):
    t = times(5.0)
    u = np.full(t.size, -0.03)  # the position loop asks for 350 N, twice breakaway: the rods move
    r = simulate_plant(plant_fmu(2), t, {"u_left": u, "u_right": u}, QUIET)
    assert r["rod_left"][-1] < -0.01  # until the remaining force is the friction (the dead band)


def test_a_slow_force_ramp_breaks_away_at_the_static_level(plant_fmu):
    """Only the seals resist (sledge, joint and the pressure part off); a slow setpoint ramp
    loads them until they break away: the largest friction before the rods slide is
    dither_factor * static_ratio * F_coulomb, within 5 %."""
    t = times(8.0)
    ramp = 0.004 * t  # 4 mm/s of setpoint: the force rises by Kp A_B 4 mm/s = 47 N/s
    params = {**QUIET, "mu_seal": 0.0, "F_sledge": 0.0, "M_joint": 0.0}
    r = simulate_plant(plant_fmu(2), t, {"u_left": -ramp, "u_right": -ramp}, params)
    rate = np.gradient(r["rod_left"], t)
    slipping = np.flatnonzero(np.abs(rate) > 2e-3)[0]  # sliding: faster than 2 mm/s
    breakaway = -r["F_seal_left"][:slipping + 1].min()
    assert breakaway == pytest.approx(P["dither_factor"] * P["static_ratio"] * P["F_coulomb"], rel=0.05)


def test_steady_friction_follows_the_declared_stribeck_curve(plant_fmu):
    """Rods driven at constant speeds (a setpoint ramp; a large viscous part keeps the sliding
    stable on the Stribeck curve's falling branch): the steady seal friction less its viscous
    part is the declared curve within 2 %."""
    viscous = 2e4
    params = {**QUIET, "mu_seal": 0.0, "F_sledge": 0.0, "M_joint": 0.0, "c_viscous": viscous}
    level = P["dither_factor"] * P["F_coulomb"]
    for speed in (0.002, 0.005, 0.01, 0.02, 0.05):
        t = times(1.5 + 0.06 / speed)
        ramp = np.clip(speed * (t - 0.5), 0.0, None)
        r = simulate_plant(plant_fmu(2), t, {"u_left": ramp, "u_right": ramp}, params)
        steady = (t > t[-1] - 0.4 * 0.06 / speed)
        rate = np.gradient(r["rod_left"], t)[steady].mean()
        assert rate == pytest.approx(speed, rel=0.02)
        friction = r["F_seal_left"][steady].mean() - viscous * rate
        assert friction == pytest.approx(stribeck_curve(rate, level), rel=0.02), speed


def test_presliding_loop_is_bounded_by_the_presliding_range(plant_fmu):
    """LuGre's presliding: a small force oscillation below breakaway makes a hysteresis loop of
    friction against displacement whose width never exceeds F_s / sigma0 = x_presliding."""
    t = times(20.0)
    u = 1e-3 * np.sin(2 * np.pi * 1.0 * t)  # -12 N to +50 N: below breakaway (168 N)
    r = simulate_plant(plant_fmu(2), t, {"u_left": u, "u_right": u}, QUIET)
    steady = t > 2.0
    rod = r["rod_left"][steady]
    assert np.ptp(rod) <= P["x_presliding_seal"]  # the loop stays within F_s / sigma0
    assert np.ptp(rod) > 0.0  # the lips shear: it is not rigid
    # and it does not walk away: plain LuGre drifts under an oscillating force, this model not
    assert abs(rod[-1000:].mean() - rod[:1000].mean()) < 1e-6


def test_seal_friction_grows_with_chamber_pressure_as_stated(plant_fmu):
    """The same sliding speed with and without the pressure part: the difference is the Stribeck
    curve of the added level dither * mu_seal * pi * w_seal * (d_piston |pA - pB| + d_rod pB) at
    the measured pressures."""
    speed = 0.01
    t = times(12.0)
    ramp = np.clip(speed * (t - 0.5), 0.0, None)
    base = {**QUIET, "F_sledge": 0.0, "M_joint": 0.0, "c_viscous": 2e4}  # retracting against 200 N viscous
    with_p = simulate_plant(plant_fmu(2), t, {"u_left": -ramp, "u_right": -ramp}, base)
    without = simulate_plant(plant_fmu(2), t, {"u_left": -ramp, "u_right": -ramp}, {**base, "mu_seal": 0.0})
    steady = t > 10.5  # the position loop's time constant is c_viscous / (Kp A_B) = 1.7 s
    for r in (with_p, without):
        assert np.gradient(r["rod_left"], t)[steady].mean() == pytest.approx(-speed, rel=0.01)
    pa, pb = with_p["pA_left"][steady], with_p["pB_left"][steady]
    assert pb.mean() > 2e5  # the rod side is pressed: retracting against the friction
    added_level = P["dither_factor"] * P["mu_seal"] * np.pi * P["w_seal"] * \
        (P["d_piston"] * np.abs(pa - pb) + P["d_rod"] * pb)
    predicted = stribeck_curve(speed, added_level)
    measured = np.abs(with_p["F_seal_left"][steady]) - np.abs(without["F_seal_left"][steady])
    assert measured.mean() == pytest.approx(predicted.mean(), rel=0.02)


def test_same_command_pushes_4_27_times_harder_than_it_pulls_at_stall(plant_fmu):
    t = times(3.0)
    forces = []
    for sign in (1.0, -1.0):
        u = np.full(t.size, sign * 0.3)  # beyond the stroke: the rod stalls on its end stop
        r = simulate_plant(plant_fmu(2), t, {"u_left": u, "u_right": u}, QUIET)
        assert abs(r["rod_left"][-1]) > 0.14
        forces.append(r["pA_left"][-1] * AREA_BORE if sign > 0 else r["pB_left"][-1] * AREA_ANNULUS)
        # the same command magnitude: the same valve pressure
        assert max(r["pA_left"][-1], r["pB_left"][-1]) == pytest.approx(
            P["Kp"] * (0.3 - abs(r["rod_left"][-1])), rel=1e-3)
    assert forces[0] / forces[1] == pytest.approx(4.27, abs=0.02)


def test_rods_stay_in_the_stroke_and_pressures_in_range_under_any_input(plant_fmu):
    rng = np.random.default_rng(7)
    t = times(10.0)
    hold = np.repeat(rng.uniform(-1.0, 1.0, size=(t.size // 200 + 1, 2)), 200, axis=0)[: t.size]
    x_mount = 0.1 * np.sin(2 * np.pi * 3.0 * t) + 0.05 * np.sin(2 * np.pi * 11 * t)
    v_mount = np.gradient(x_mount, t)
    r = simulate_plant(plant_fmu(2), t, {"u_left": hold[:, 0], "u_right": hold[:, 1],
                                         "x_mount": x_mount, "v_mount": v_mount})
    half_stroke = P["stroke"] / 2
    for side in ("left", "right"):
        assert np.abs(r[f"rod_{side}"]).max() <= half_stroke
        assert np.abs(r[f"rod_{side}"]).max() > half_stroke - 2 * P["stop_zone"]  # the stops were hit
        for chamber in ("pA", "pB"):
            p = r[f"{chamber}_{side}"]
            assert p.min() >= 0.0 and p.max() <= P["p_supply"]
    assert max(r["pA_left"].max(), r["pB_right"].max()) > 0.9 * P["p_supply"]  # the limits were reached


def test_frame_follows_slow_mount_motion(plant_fmu):
    t = times(20.0)
    r = simulate_plant(plant_fmu(2), t, mount_motion(t, x=sine(0.02, 0.1), psi=sine(0.01, 0.1)), QUIET)
    assert np.abs(r["x_frame"] - 0.02 * np.sin(2 * np.pi * 0.1 * t)).max() < 1e-3
    assert np.abs(r["psi_frame"] - 0.01 * np.sin(2 * np.pi * 0.1 * t)).max() < 1e-3


def test_tips_move_more_than_the_mount_at_the_first_arm_mode(plant_fmu):
    arm = next(m for m in modes(linearize()) if m.kind == "arm 1 (translation)")
    t = times(20.0)
    amplitude = 0.005
    r = simulate_plant(plant_fmu(2), t, mount_motion(t, x=sine(amplitude, arm.frequency_hz)), QUIET)
    steady = t > 10.0
    assert np.abs(r["tip_left"][steady]).max() > 3 * amplitude
    assert np.abs(r["tip_right"][steady]).max() > 3 * amplitude
    # well below the arm mode the boom moves with the mount
    r = simulate_plant(plant_fmu(2), t, mount_motion(t, x=sine(amplitude, 0.2)), QUIET)
    assert np.abs(r["tip_left"][steady]).max() == pytest.approx(amplitude, rel=0.1)


def test_second_arm_mode_is_where_the_modal_model_puts_it():
    """The linearised second bending mode (both arms alike, seen in jolt) within 3 % of the
    cantilever's 6.27 times the first (sprayboom.plant.arm_modes), with the frame on its stuck seals."""
    from sprayboom.plant.linear_model import arm_modes_clamped

    second = next(m for m in modes(linearize()) if m.kind == "arm 2 (translation)")
    assert second.frequency_hz == pytest.approx(arm_modes_clamped(P)[1], rel=0.03)
    assert arm_modes_clamped(P)[1] / arm_modes_clamped(P)[0] == pytest.approx(6.267, rel=1e-3)


def _tip_over_frame(fmu, f_hz, amplitude=1e-3):
    t = times(20.0)
    r = simulate_plant(fmu, t, mount_motion(t, x=sine(amplitude, f_hz)), QUIET)
    steady = t >= 10.0
    tip, frame = r["tip_left"][steady], r["x_frame"][steady]
    return np.std(tip) / np.std(frame), r


@pytest.mark.slow
def test_tip_response_to_a_fore_aft_mount_shake_is_the_arms_bending(plant_fmu):
    """The tip's response to the frame under a 1 mm fore-aft mount shake, rods still (the seals
    stick), is that of the arms' two bending modes, as the linearisation with stuck contacts
    gives it (within 10 %): about 1.2 between the modes (a cantilever driven at its root, not
    the 0.5 of a rigid arm's centre of percussion, because the second mode adds), a resonance of
    the second mode near 9.4 Hz, and back to about 1.2 above it. Nothing here depends on the
    communication step or on friction breaking away."""
    lin = linearize()
    ratios = {}
    for f_hz in (3.0, 6.0, 9.4, 13.0):
        ratio, r = _tip_over_frame(plant_fmu(2), f_hz)
        ratios[f_hz] = ratio
        expected = abs(lin.frequency_response(np.array([f_hz]), "tip_left", "x_mount")[0]
                       / lin.frequency_response(np.array([f_hz]), "x_frame", "x_mount")[0])
        assert ratio == pytest.approx(expected, rel=0.10), (f_hz, ratio, expected)
        assert np.abs(r["rod_left"]).max() < 1e-3  # the rods stay (presliding only)
    assert ratios[9.4] > 4 * max(ratios[6.0], ratios[13.0])  # the second mode shows in the tip


def test_linear_configuration_matches_the_linearisation(plant_fmu):
    """Small sines on the linear configuration against sprayboom.plant.linear_model, within 1 %."""
    params = linear_configuration()
    plant = linearize(params, "mean")
    t = times(30.0)
    for f_hz in (0.5, 2.0, 6.0):
        u = 1e-3 * np.sin(2 * np.pi * f_hz * t)
        r = simulate_plant(plant_fmu(2), t, {"u_left": u, "u_right": u}, params)
        steady = t >= 10.0
        basis = np.exp(-2j * np.pi * f_hz * t[steady])
        measured = np.sum(r["a_left"][steady] * basis) / np.sum(u[steady] * basis)
        expected = plant.frequency_response(np.array([f_hz]), "a_left", "u_left")[0] + \
            plant.frequency_response(np.array([f_hz]), "a_left", "u_right")[0]
        wh = 2 * np.pi * f_hz * 1e-3
        expected *= (1 - np.exp(-1j * wh)) / (1j * wh)  # the setpoint is held over each 1 ms step
        assert abs(measured / expected - 1) < 0.01, (f_hz, measured, expected)


def test_default_position_gain_follows_its_stated_rule():
    """Kp's source: the largest gain in steps of 1e7 Pa/m with every loop mode damped >= 5 %."""
    assert position_loop_damping() >= 0.05
    assert position_loop_damping({"Kp": P["Kp"] + 1e7}) < 0.05
