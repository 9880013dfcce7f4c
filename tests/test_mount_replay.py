"""Replaying measured mount motion: ``sprayboom simulate SSP --mount-motion FILE.csv`` and
``sprayboom.models.mount_replay.replay``.

The recording here is the Tractor's x_mount and psi_mount from a run of the full system (rough
track, 5 km/h), sampled at 200 Hz as a field logger would; the rates are left out, so the replay
derives them. Tolerance: with the controller off, the replayed tips differ from the full
system's by at most 2 % of the tip RMS (RMS of the difference) and 2 % of the largest tip
displacement (largest difference). Measured over 20 s, FMI 2 and 3 alike: 0.8 % RMS, 0.8 %
largest; the difference comes from the derived rates (the plant extrapolates the mount with
v_mount within a step) and from the one step by which the full system's Gauss-Seidel order lets
the plant see the Tractor ahead.

With the shipped controller on, the replayed tips differ by 3.6-4.8 % of their RMS (measured
over 20 s): the controller feeds back the boom's accelerations, which carry the mount's
acceleration while the seals stick, and the derived rates give that acceleration less exactly
than the recorded position. That is the closed loop's sensitivity to its input, not the
replay's error, and is not held to a tolerance here (until the controller acted, the runs with
it on differed by the 0.8 % of the runs with it off).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sprayboom.common.errors import InputError
from sprayboom.cosim.master import simulate_system
from sprayboom.cosim.results import write_result_csv
from sprayboom.cosim.ssp import read_ssp, write_ssp
from sprayboom.cosim.system import Connection
from sprayboom.models.mount_replay import CUTOFF_HZ, derive_rate, read_mount_motion, replay, replay_system
from sprayboom.models.suspension import boom_suspension
from sprayboom import cli

DURATION, STEP, EVERY = 20.0, 1e-3, 5
TIPS = ["BoomPlant.tip_left", "BoomPlant.tip_right"]


def write_csv(path, columns: dict) -> str:
    names = list(columns)
    table = np.empty(len(columns[names[0]]), dtype=[(n, float) for n in names])
    for n in names:
        table[n] = columns[n]
    return str(write_result_csv(path, table))


@pytest.fixture(scope="module")
def recorded(fmu_dir, tmp_path_factory):
    folder = tmp_path_factory.mktemp("replay")
    system = boom_suspension(fmu_dir, 2, controller_enabled=False)
    full = simulate_system(system, DURATION, STEP, outputs=["Tractor.x_mount", "Tractor.psi_mount", *TIPS],
                           progress=False)
    path = write_csv(folder / "mount.csv", {"time": full["time"][::EVERY],
                                            "x_mount": full["Tractor.x_mount"][::EVERY],
                                            "psi_mount": full["Tractor.psi_mount"][::EVERY]})
    return system, full, path, folder


def test_a_replayed_tractor_recording_gives_the_full_systems_tip_motion(recorded):
    system, full, path, _ = recorded
    r = replay(system, path, outputs=TIPS, progress=False)
    assert r["time"][-1] == pytest.approx(DURATION)
    for tip in TIPS:
        mine, theirs = r[tip], full[tip][: len(r)]
        assert np.abs(theirs).max() > 0.02  # the boom moved: tens of mm at the tips
        diff = mine - theirs
        assert math.sqrt(np.mean(diff**2)) <= 0.02 * math.sqrt(np.mean(theirs**2))
        assert np.abs(diff).max() <= 0.02 * np.abs(theirs).max()


def test_the_cli_replays_it_and_the_saved_variant_takes_the_recording_as_input(recorded, capsys):
    system, _, path, folder = recorded
    ssp = write_ssp(system, folder / "BoomSuspension.ssp")
    out, variant = folder / "replayed.csv", folder / "variant.ssp"
    assert cli.main(["simulate", str(ssp), "--mount-motion", path, "--output", str(out), "--save-system",
                     str(variant), "--record", TIPS[0], "--record", TIPS[1]]) == 0
    printed = capsys.readouterr().out
    assert "v_mount, r_mount derived (Butterworth 20 Hz" in printed and "BoomPlant, BoomController" in printed
    by_cli = np.genfromtxt(out, delimiter=",", names=True, deletechars="")
    direct = replay(read_ssp(ssp), path, outputs=TIPS, progress=False)
    for tip in TIPS:
        np.testing.assert_array_equal(by_cli[tip], direct[tip])
    # the variant has free mount inputs: --input drives them (today's SSP has none free)
    saved = read_ssp(variant)
    assert {c.name for c in saved.components} == {"BoomPlant", "BoomController"}
    motion = read_mount_motion(path)
    inputs = write_csv(folder / "inputs.csv", motion.inputs())
    again = folder / "again.csv"
    assert cli.main(["simulate", str(variant), "--input", inputs, "--stop-time", str(DURATION), "--output",
                     str(again), "--record", TIPS[0]]) == 0
    np.testing.assert_allclose(np.genfromtxt(again, delimiter=",", names=True, deletechars="")[TIPS[0]],
                               direct[TIPS[0]], rtol=0, atol=1e-12)


def test_the_variant_drops_track_and_tractor_and_frees_the_mount_inputs(fmu_dir):
    system = boom_suspension(fmu_dir, 3)
    variant = replay_system(system)
    assert [c.name for c in variant.components] == ["BoomPlant", "BoomController"]
    assert {c.target for c in variant.connections} == {"BoomPlant.u_left", "BoomPlant.u_right",
                                                       "BoomController.a_left", "BoomController.a_right"}
    # a tractor that also drives something that stays cannot be replaced without losing that
    odd = type(system)(system.name, system.components,
                       system.connections + (Connection("Tractor.a_mount", "BoomController.a_left"),))
    with pytest.raises(InputError, match=r"Tractor.a_mount -> BoomController.a_left"):
        replay_system(odd)


def test_derived_rates_follow_the_stated_filter():
    rng = np.random.default_rng(7)
    t = np.arange(0.0, 10.0 + 1e-9, 0.005)  # 200 Hz
    w = 2 * math.pi * 2.0
    x = 0.01 * np.sin(w * t) + 1e-5 * rng.standard_normal(t.size)  # 10 mm at 2 Hz, 10 um noise
    v, fc = derive_rate(t, x)
    assert fc == CUTOFF_HZ == 20.0
    interior = slice(40, -40)
    error = v[interior] - 0.01 * w * np.cos(w * t[interior])
    assert np.abs(error).max() < 0.01 * 0.01 * w  # 1 % of the rate's amplitude, noise included
    # differencing the raw samples instead leaves about 5x the error here (the noise, amplified)
    raw = np.gradient(x, t)[interior] - 0.01 * w * np.cos(w * t[interior])
    assert np.sqrt(np.mean(raw**2)) > 3 * np.sqrt(np.mean(error**2))
    slow = np.arange(0.0, 10.0 + 1e-9, 0.025)  # 40 Hz: the cut-off drops to a quarter of it
    assert derive_rate(slow, np.sin(w * slow))[1] == pytest.approx(10.0)
    # uneven sampling is handled on a uniform grid
    uneven = np.sort(np.concatenate([t[::2], t[1::2][::3]]))
    v2, _ = derive_rate(uneven, 0.01 * np.sin(w * uneven))
    assert np.abs(v2[20:-20] - 0.01 * w * np.cos(w * uneven[20:-20])).max() < 0.02 * 0.01 * w


def test_given_rates_are_used_as_recorded(tmp_path):
    t = np.linspace(0.0, 1.0, 101)
    path = write_csv(tmp_path / "m.csv", {"time": t, "x_mount": 0.0 * t, "psi_mount": 0.0 * t, "v_mount": t,
                                          "r_mount": 2 * t})
    motion = read_mount_motion(path)
    assert motion.derived == () and motion.cutoff_hz is None
    np.testing.assert_array_equal(motion.signals["v_mount"], t)
    np.testing.assert_array_equal(motion.inputs()["BoomPlant.r_mount"], 2 * t)


def test_bad_recordings_are_refused_naming_the_file_line_and_column(recorded, tmp_path, capsys):
    system, _, _, _ = recorded
    rows = "\n".join(f"{0.01 * k},{0.001 * k},0.0" for k in range(1, 20))
    cases = {
        "time,x_mount,psi_mount\n0,0,0\n0.01,0.001,0\n0.02,abc,0\n" + rows: "line 4, column 2 (x_mount): 'abc'",
        "time,x_mount,psi_mount\n0,0,0\n0.01,0.001,0\n0.01,0.002,0\n" + rows: "line 4, column 1 (time)",
        "time,x_mount,psi_mount\n0,0,0\n0.02,0.001,0\n0.01,0.002,0\n": "line 4, column 1 (time)",
        "time,x_mount\n0,0\n0.01,0.001\n": "['psi_mount'] missing",
        "time,x_mount,psi_mount,z_mount\n0,0,0,0\n": "unknown column(s) ['z_mount']",
        "t,x_mount,psi_mount\n0,0,0\n0.01,0,0\n": "the first column must be 'time'",
        "time,x_mount,psi_mount\n0,0,0\n0.01,0,0\n": "2 rows; at least 10",
        "time,x_mount,psi_mount\n0,0,0,0\n": "line 2: 4 cells",
    }
    for text, message in cases.items():
        path = tmp_path / "bad.csv"
        path.write_text(text)
        with pytest.raises(InputError) as info:
            read_mount_motion(path)
        assert str(path) in str(info.value) and message in str(info.value), (message, str(info.value))
    good = write_csv(tmp_path / "short.csv", {"time": np.linspace(0, 1, 11), "x_mount": np.zeros(11),
                                              "psi_mount": np.zeros(11)})
    with pytest.raises(InputError, match=r"stop time 2 s is after the end of the mount motion .*short.csv \(1 s\)"):
        replay(system, good, stop_time=2.0, progress=False)
    # on the command line: one line, exit status 1, no result file
    ssp = write_ssp(system, tmp_path / "s.ssp")
    path = tmp_path / "bad.csv"
    path.write_text("time,x_mount,psi_mount\n0,0,0\n0.01,0.001,0\n0.02,abc,0\n" + rows)
    out = tmp_path / "never.csv"
    assert cli.main(["simulate", str(ssp), "--mount-motion", str(path), "--output", str(out)]) == 1
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(err) == 1 and "line 4, column 2 (x_mount)" in err[0] and str(path) in err[0]
    assert not out.exists()
    assert cli.main(["simulate", str(ssp), "--mount-motion", good, "--input", good, "--output", str(out)]) == 1
    assert "cannot be combined" in capsys.readouterr().err
