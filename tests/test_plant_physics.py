"""Physics of the BoomPlant FMU against what the hardware and the equations predict."""

from __future__ import annotations

import numpy as np
import pytest

from plant.linear_model import linearize, modes, position_loop_damping
from plant.parameters import default_parameters, linear_configuration
from plant.simulate import simulate_plant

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


def test_slow_ramp_is_followed_with_a_lag_that_grows_with_coulomb_friction(plant_fmu):
    t = times(12.0)
    speed = 0.005  # m/s: 55 mm at the end
    ramp = np.clip((t - 1.0) * speed, 0.0, None)
    lags = []
    for coulomb in (0.0, 100.0, 200.0, 400.0):
        r = simulate_plant(plant_fmu(2), t, {"u_left": ramp, "u_right": ramp},
                           {**QUIET, "F_coulomb": coulomb, "F_static": 1.4 * coulomb})
        assert r["rod_left"][-1] > 0.04  # it follows
        lags.append(np.mean((ramp - r["rod_left"])[t > 9.0]))  # mean: 400 N sticks and slips
    assert all(b > a for a, b in zip(lags, lags[1:])), lags
    # 100 N more Coulomb (140 N more breakaway) friction per cylinder costs F / (Kp A) more lag,
    # F being that friction at the ramp speed after the dither factor
    extra_friction = P["dither_factor"] * (100.0 + 40.0 * np.exp(-(speed / P["v_stribeck"]) ** 2)) \
        * np.tanh(speed / P["v_smooth"])
    assert lags[2] - lags[1] == pytest.approx(extra_friction / (P["Kp"] * AREA_BORE), rel=0.05)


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


def test_tips_move_more_than_the_mount_at_the_arm_mode(plant_fmu):
    arm = next(m for m in modes(linearize()) if m.kind == "arm (translation)")
    t = times(20.0)
    amplitude = 0.005
    r = simulate_plant(plant_fmu(2), t, mount_motion(t, x=sine(amplitude, arm.frequency_hz)), QUIET)
    steady = t > 10.0
    assert np.abs(r["tip_left"][steady]).max() > 3 * amplitude
    assert np.abs(r["tip_right"][steady]).max() > 3 * amplitude
    # well below the arm mode the boom moves with the mount
    r = simulate_plant(plant_fmu(2), t, mount_motion(t, x=sine(amplitude, 0.2)), QUIET)
    assert np.abs(r["tip_left"][steady]).max() == pytest.approx(amplitude, rel=0.1)


def test_linear_configuration_matches_the_linearisation(plant_fmu):
    """Small sines on the linear configuration against plant.linear_model, within 1 %."""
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
