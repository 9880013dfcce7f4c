"""Numerical convergence of the BoomPlant FMU: internal step and communication step."""

from __future__ import annotations

import numpy as np

from sprayboom.plant.simulate import simulate_plant

QUIET = {"noise_rms": 0.0}
MOUNT_X = ((0.004, 0.7, 0.0), (0.003, 1.6, 1.0), (0.002, 3.1, 2.0))  # amplitude m, frequency Hz, phase
MOUNT_PSI = ((0.002, 0.5, 0.3), (0.001, 1.9, 1.3))


def _sines(t, terms):
    value = sum(a * np.sin(2 * np.pi * f * t + ph) for a, f, ph in terms)
    rate = sum(a * 2 * np.pi * f * np.cos(2 * np.pi * f * t + ph) for a, f, ph in terms)
    return value, rate


def mount_inputs(t):
    x, v = _sines(t, MOUNT_X)
    psi, r = _sines(t, MOUNT_PSI)
    return {"x_mount": x, "v_mount": v, "psi_mount": psi, "r_mount": r}


def rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def test_halving_the_internal_step_changes_tip_rms_by_less_than_one_percent(plant_fmu):
    t = np.arange(0.0, 20.0 + 1e-9, 1e-3)
    u = 0.01 * np.sin(2 * np.pi * 1.3 * t)
    inputs = {**mount_inputs(t), "u_left": u, "u_right": -u}
    runs = [simulate_plant(plant_fmu(2), t, inputs, {**QUIET, "solver_step": dt}) for dt in (1e-4, 5e-5)]
    for side in ("tip_left", "tip_right"):
        a, b = rms(runs[0][side]), rms(runs[1][side])
        assert a > 0.01
        assert abs(a - b) / b < 0.01


def test_communication_steps_agree_at_common_points(plant_fmu):
    """0.1, 1 and 10 ms steps, compared every 10 ms against the 0.1 ms run.

    Stated tolerances (RMS of the difference over RMS of the signal): tip and frame
    displacements 0.5 % at 1 ms and 2 % at 10 ms; accelerometers 5 % at 1 ms. The rods move
    little relative to the mount (the seals stick much of the time), so for them the bound is
    absolute: 10 micrometres at 1 ms, 0.1 mm at 10 ms. At 10 ms the accelerometers are not
    comparable: where the seals stick the frame carries the mount's acceleration, which the
    FMU can only reconstruct from mount velocities sampled every step.
    """
    runs = {}
    for h in (1e-4, 1e-3, 1e-2):
        t = np.round(np.arange(0.0, 20.0 + 1e-9, h) / h) * h
        runs[h] = simulate_plant(plant_fmu(2), t, mount_inputs(t), QUIET)[:: int(round(1e-2 / h))]
    reference = runs[1e-4]
    assert len(reference) == 2001
    for h, tolerance in ((1e-3, 5e-3), (1e-2, 2e-2)):
        for name in ("tip_left", "tip_right", "x_frame", "psi_frame"):
            error = rms(runs[h][name] - reference[name]) / rms(reference[name])
            assert error < tolerance, (h, name, error)
        for name in ("rod_left", "rod_right"):
            assert np.abs(runs[h][name] - reference[name]).max() < (1e-5 if h == 1e-3 else 1e-4), (h, name)
    for name in ("a_left", "a_right"):
        assert rms(runs[1e-3][name] - reference[name]) / rms(reference[name]) < 0.05


def test_accelerometers_on_the_tractor_converge_with_the_communication_step(fmu_dir):
    """The closed chain track - tractor - plant (controller off): the accelerometer signal, which
    the controller feeds back, at 1 ms and 0.25 ms steps. Stated tolerance: RMS within 2 %.

    Regression guard: outputs once used the mount inputs as set at the step's start with a state
    integrated against the mount extrapolated to its end; the one-step mismatch, through the
    stiff bristles of the stuck seals, cut the in-band accelerometer signal by half at 1 ms.
    """
    from sprayboom.cosim.master import simulate_system
    from sprayboom.models.suspension import boom_suspension

    values = {}
    for step in (1e-3, 2.5e-4):
        system = boom_suspension(fmu_dir, 2, track=2, controller_enabled=False,
                                 parameters={"BoomPlant.noise_rms": 0.0})
        result = simulate_system(system, 20.0, step, outputs=["BoomPlant.a_left", "BoomPlant.a_right"],
                                 progress=False)
        after = result["time"] >= 5.0
        values[step] = [float(np.std(result[f"BoomPlant.a_{s}"][after])) for s in ("left", "right")]
    for coarse, fine in zip(values[1e-3], values[2.5e-4]):
        assert fine > 0.1  # m/s2: the rough track shakes the boom
        assert abs(coarse - fine) / fine < 0.02, values
