"""Track FMU: profile lookup, interpolation, the rear-wheel delay, looping, and refused profiles."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest

from sprayboom.common.errors import FMUError
from sprayboom.cosim.component import Component
from sprayboom.cosim.master import simulate_system
from sprayboom.cosim.system import ComponentSpec, System
from sprayboom.models.profiles import TrackProfile, read_profile_csv, write_profile_csv
from sprayboom.models.tracks import ROUGH, SMOOTH, generate_track

VERSIONS = (2, 3)
WHEELS = ["Track.z_fl", "Track.z_fr", "Track.z_rl", "Track.z_rr", "Track.distance"]


def run_track(path, duration, step, **parameters):
    system = System("track", (ComponentSpec("Track", path, parameters),), ())
    return simulate_system(system, duration, step, outputs=WHEELS, progress=False)


@pytest.mark.parametrize("version", VERSIONS)
def test_builtin_profiles_are_the_generated_tracks(fmu, version, tmp_path):
    with zipfile.ZipFile(fmu("Track", version)) as z:
        z.extractall(tmp_path)
    for spec, name in ((SMOOTH, "track_smooth.csv"), (ROUGH, "track_rough.csv")):
        shipped = read_profile_csv(tmp_path / "resources" / name)
        generated = generate_track(spec)
        np.testing.assert_array_equal(shipped.z_left_m, generated.z_left_m)
        np.testing.assert_array_equal(shipped.distance_m, generated.distance_m)


@pytest.mark.parametrize("version", VERSIONS)
def test_elevations_match_the_profile_at_samples_and_interpolate_between(fmu, version):
    profile = generate_track(ROUGH)
    # 0.05 m/s and 1 s steps: the front axle sits on sample k at step k
    r = run_track(fmu("Track", version), 100.0, 1.0, track=2, speed=0.05, wheelbase=2.5)
    np.testing.assert_allclose(r["Track.z_fl"], profile.z_left_m[:101], rtol=0, atol=1e-15)
    np.testing.assert_allclose(r["Track.z_fr"], profile.z_right_m[:101], rtol=0, atol=1e-15)
    half = run_track(fmu("Track", version), 99.5, 0.5, track=2, speed=0.05, wheelbase=2.5)
    midpoints = 0.5 * (profile.z_left_m[:100] + profile.z_left_m[1:101])
    np.testing.assert_allclose(half["Track.z_fl"][1::2], midpoints, rtol=0, atol=1e-15)


@pytest.mark.parametrize("version", VERSIONS)
def test_rear_is_the_front_delayed_by_wheelbase_over_speed(fmu, version):
    r = run_track(fmu("Track", version), 60.0, 0.01, track=2, speed=1.25, wheelbase=2.5)  # delay 2 s
    delay = 200
    for front, rear in (("Track.z_fl", "Track.z_rl"), ("Track.z_fr", "Track.z_rr")):
        np.testing.assert_allclose(r[rear][delay:], r[front][:-delay], rtol=0, atol=1e-12)
    np.testing.assert_allclose(r["Track.distance"], 1.25 * r["time"], rtol=1e-12)
    # repeat: 60 s at 1.25 m/s is 75 m, more than two laps of the 35 m track
    lap = int(round(35.0 / 1.25 / 0.01))
    np.testing.assert_allclose(r["Track.z_fl"][lap:], r["Track.z_fl"][:-lap], rtol=0, atol=1e-12)


@pytest.mark.parametrize("version", VERSIONS)
def test_user_profile_and_holding_its_ends_without_repeat(fmu, version, tmp_path):
    d = np.arange(0.0, 10.01, 0.5)
    profile = TrackProfile(d, 0.01 * np.sin(d), -0.02 * np.cos(d))
    path = tmp_path / "bumps.csv"
    write_profile_csv(path, profile)
    r = run_track(fmu("Track", version), 20.0, 0.5, track=0, profile=str(path), speed=1.0, repeat=False)
    np.testing.assert_allclose(r["Track.z_fl"][:21], profile.z_left_m, rtol=0, atol=1e-15)
    assert np.all(r["Track.z_fl"][21:] == profile.z_left_m[-1])  # held after the end
    assert np.all(r["Track.z_rl"][:6] == profile.z_left_m[0])  # rear before the start


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("text, line, reason", [
    ("distance,z_left\n0,0\n1,0\n", 1, "the header must be exactly"),
    ("distance,z_left,z_right\n0,0,0\n1,abc,0\n", 3, "z_left = 'abc' is not a finite decimal number"),
    ("distance,z_left,z_right\n0,0,0\n0,0,0\n", 3, r"distance 0 does not increase \(previous 0\)"),
    ("distance,z_left,z_right\n0,0,0\n1,0\n", 3, "expected three comma-separated numbers"),
    ("distance,z_left,z_right\n0,0,0\n\n2,0,0\n", 3, "blank lines are only allowed at the end"),
    ("distance,z_left,z_right\n0,0,nan\n1,0,0\n", 2, "z_right = 'nan' is not a finite decimal number"),
    ("distance,z_left,z_right\n0,0,0\n", 2, "1 data rows; at least two rows"),
])
def test_malformed_profiles_are_refused_naming_file_and_line(fmu, version, tmp_path, text, line, reason):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with Component(fmu("Track", version)) as c:
        c.set_values({"track": 0, "profile": str(path)})
        with pytest.raises(FMUError, match=f"profile {path}: line {line}: {reason}"):
            c.initialize(0.0)
        with pytest.raises(ValueError):  # the Python reader refuses the same file
            read_profile_csv(path)


@pytest.mark.parametrize("version", VERSIONS)
def test_missing_profile_is_refused(fmu, version, tmp_path):
    with Component(fmu("Track", version)) as c:
        c.set_values({"track": 0, "profile": str(tmp_path / "nowhere.csv")})
        with pytest.raises(FMUError, match="nowhere.csv: cannot open"):
            c.initialize(0.0)
    with Component(fmu("Track", version)) as c:
        c.set_values({"track": 0})
        with pytest.raises(FMUError, match="track = 0 needs a CSV file in profile"):
            c.initialize(0.0)
    with Component(fmu("Track", version)) as c:
        with pytest.raises(FMUError, match="track = 3 is outside its range"):
            c.set_values({"track": 3})
