"""Tractor FMU: rest on a flat track, the signs of the response to one-sided and symmetric bumps,
consistent rates, natural frequencies, and the mount motion on the rough track."""

from __future__ import annotations

import numpy as np
import pytest

from sprayboom.cosim.master import simulate_system
from sprayboom.cosim.system import ComponentSpec, Connection, System
from sprayboom.models.tracks import ROUGH, SMOOTH
from sprayboom.models.tractor import default_tractor_parameters, tractor_modes

VERSIONS = (2, 3)
P = default_tractor_parameters()
OUT = [f"Tractor.{n}" for n in ("x_mount", "v_mount", "psi_mount", "r_mount", "a_mount", "bounce", "pitch", "roll")]


def bump(distance_m: np.ndarray, start_m: float = 5.0, length_m: float = 0.6, height_m: float = 0.05):
    """A cosine bump on the ground, as a function of distance."""
    x = (distance_m - start_m) / length_m
    return np.where((x > 0) & (x < 1), 0.5 * height_m * (1 - np.cos(2 * np.pi * x)), 0.0)


def run_bumps(path, left: bool, right: bool, duration=12.0, h=1e-3):
    t = np.arange(0.0, duration + h / 2, h)
    front, rear = P["speed"] * t, P["speed"] * t - P["wheelbase"]
    zero = np.zeros_like(t)
    inputs = {"time": t,
              "Tractor.z_fl": bump(front) if left else zero, "Tractor.z_rl": bump(rear) if left else zero,
              "Tractor.z_fr": bump(front) if right else zero, "Tractor.z_rr": bump(rear) if right else zero}
    system = System("tractor", (ComponentSpec("Tractor", path),), ())
    return simulate_system(system, duration, h, outputs=OUT, inputs=inputs, progress=False)


def first_extremum(x: np.ndarray, threshold: float) -> float:
    i = int(np.argmax(np.abs(x) > threshold))
    assert abs(x[i]) > threshold
    window = x[i: i + 400]
    return window[np.argmax(np.abs(window))]


@pytest.mark.parametrize("version", VERSIONS)
def test_flat_track_gives_rest(fmu, version):
    r = run_bumps(fmu("Tractor", version), left=False, right=False, duration=5.0)
    for name in OUT:
        assert np.all(r[name] == 0.0), name


@pytest.mark.parametrize("version", VERSIONS)
def test_left_bump_rolls_left_side_up_and_yaws_left(fmu, version):
    """Climbing a bump under the left wheels tilts the contact force back on the left: the
    tractor yaws counter-clockwise (positive) and rolls left side up (positive)."""
    r = run_bumps(fmu("Tractor", version), left=True, right=False)
    assert first_extremum(r["Tractor.psi_mount"], 1e-6) > 0
    assert first_extremum(r["Tractor.roll"], 1e-5) > 0


@pytest.mark.parametrize("version", VERSIONS)
def test_symmetric_bump_gives_pitch_and_jolt_but_no_yaw(fmu, version):
    r = run_bumps(fmu("Tractor", version), left=True, right=True)
    assert np.abs(r["Tractor.psi_mount"]).max() < 1e-12 and np.abs(r["Tractor.roll"]).max() < 1e-12
    assert first_extremum(r["Tractor.pitch"], 1e-5) < 0  # front wheels climb first: nose up
    assert first_extremum(r["Tractor.x_mount"], 1e-5) < 0  # the contact forces push back
    assert np.abs(r["Tractor.x_mount"]).max() > 1e-4


@pytest.mark.parametrize("version", VERSIONS)
def test_rates_are_the_derivatives_of_the_positions(fmu, version):
    r = run_bumps(fmu("Tractor", version), left=True, right=False)
    dt = np.diff(r["time"])[0]
    for position, rate in (("x_mount", "v_mount"), ("psi_mount", "r_mount"), ("v_mount", "a_mount")):
        numeric = np.gradient(r[f"Tractor.{position}"], dt)
        error = np.abs(numeric - r[f"Tractor.{rate}"]).max()
        assert error < 0.01 * np.abs(r[f"Tractor.{rate}"]).max(), (position, rate, error)


def test_natural_frequencies_lie_in_one_to_seven_hertz_and_show_in_the_fmu(fmu):
    modes = {m.dof: m for m in tractor_modes()}
    assert set(modes) == {"bounce", "pitch", "roll", "fore-aft", "yaw"}
    for m in modes.values():
        assert 1.0 <= m.frequency_hz <= 7.0, m
    assert 1.5 <= modes["roll"].frequency_hz <= 2.0  # DESIGN: roll about 1.5-2 Hz
    # after the one-sided bump has passed, the yaw rings at the yaw mode's damped frequency
    r = run_bumps(fmu("Tractor", 2), left=True, right=False, duration=14.0)
    after = r["time"] > (5.6 + P["wheelbase"]) / P["speed"] + 0.2
    psi, t = r["Tractor.psi_mount"][after], r["time"][after]
    crossings = t[1:][np.diff(np.sign(psi)) != 0]
    measured = 1.0 / (2 * np.mean(np.diff(crossings[:6])))
    yaw = modes["yaw"]
    assert measured == pytest.approx(yaw.frequency_hz * np.sqrt(1 - yaw.damping ** 2), rel=0.05)


@pytest.mark.parametrize("spec, track", [(ROUGH, 2), (SMOOTH, 1)])
def test_mount_motion_on_the_built_in_tracks_is_plausible(fmu, spec, track):
    """Printed for the closing note. Compared with: fore-aft accelerations of tractors on
    ISO 5008 tracks of a few tenths of m/s2 RMS, and boom-mount yaw of tenths of a
    milliradian to a few milliradians."""
    system = System("track+tractor", (
        ComponentSpec("Track", fmu("Track", 2), {"track": track, "speed": spec.speed_m_s}),
        ComponentSpec("Tractor", fmu("Tractor", 2), {"speed": spec.speed_m_s})),
        tuple(Connection(f"Track.{w}", f"Tractor.{w}") for w in ("z_fl", "z_fr", "z_rl", "z_rr")))
    r = simulate_system(system, 60.0, 1e-3, outputs=OUT, progress=False)
    steady = r["time"] > 5.0
    rms = {n.split(".")[1]: float(np.sqrt(np.mean(r[n][steady] ** 2))) for n in OUT}
    print(f"\n{spec.name} track at {spec.speed_m_s * 3.6:.0f} km/h: x_mount RMS {rms['x_mount'] * 1e3:.2f} mm, "
          f"psi_mount RMS {rms['psi_mount'] * 1e3:.3f} mrad, a_mount RMS {rms['a_mount']:.3f} m/s2, "
          f"pitch RMS {rms['pitch'] * 1e3:.2f} mrad, roll RMS {rms['roll'] * 1e3:.2f} mrad")
    assert 2e-4 < rms["x_mount"] < 3e-2
    assert 2e-5 < rms["psi_mount"] < 5e-3
    assert 0.02 < rms["a_mount"] < 2.0
