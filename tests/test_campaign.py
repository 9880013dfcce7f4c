"""Campaigns on dask.distributed: the same rows serially, on a local cluster and on a real
scheduler and worker; a worker killed mid-run; refused parameters; spec errors; Ctrl-C and
--resume; the report files.

Runs are short (40 s: 10 s of settling and one 30 s window for the stability criterion, the
shortest it judges) to keep the module quick: the figures of such short runs are not meant as
results, only compared between ways of running them.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from sprayboom.cosim.cluster import CACHE_FOLDER, FileSet, cluster_client, map_completed
from sprayboom.cosim.parallel import run_parallel
from sprayboom.models.profiles import write_profile_csv
from sprayboom.models.tracks import ROUGH, generate_track
from sprayboom.reporting.campaign import campaign_figure, write_campaign
from sprayboom.cli import main
from sprayboom.studies.campaign import (CSV_NAME, CampaignFileError, CampaignRun, CampaignSpec, CampaignSpecError,
                                        build_campaign_fmus, check_variables, read_campaign_fmus, read_campaign_spec,
                                        read_rows_csv, run_campaign, run_campaigns, run_off_runs, sample_plan,
                                        write_campaign_spec)
from tests.interrupts import popen_interruptible

DASK = Path(sys.executable).with_name("dask")


def same_rows(a, b, skip=("wall_s",)) -> bool:
    """Equal bit for bit (floats by their round-trip repr, so NaN equals NaN), ``skip`` aside."""
    if len(a) != len(b):
        return False
    return all(set(x) == set(y) and all(repr(x[k]) == repr(y[k]) for k in x if k not in skip) for x, y in zip(a, b))


@pytest.fixture(scope="module")
def fmus(fmu_dir):
    return read_campaign_fmus(fmu_dir)


@pytest.fixture(scope="module")
def profile_csv(tmp_path_factory):
    """A CSV profile of a 35 m class D track with another seed than the built-in one."""
    path = tmp_path_factory.mktemp("profiles") / "field.csv"
    write_profile_csv(path, generate_track(replace(ROUGH, name="field", seed=7)))
    return path


@pytest.fixture(scope="module")
def spec6(profile_csv):
    """Six samples over every kind of track, two ranges (speed one of them) and a cycled value."""
    return CampaignSpec(samples=6, seed=12, duration_s=40.0, tracks=("rough", "smooth", "ISO-C", str(profile_csv)),
                        ranges={"BoomPlant.F_coulomb": [100.0, 400.0], "speed": [1.0, 3.0]},
                        values={"BoomController.u_max": [0.1, 0.12]})


@pytest.fixture(scope="module")
def serial(spec6, fmus):
    """spec6 run in this process, one sample after the other."""
    return run_campaign(spec6, workers=1, fmus=fmus)


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    # The workers inherit TMPDIR: a worker killed below leaves its sample folder in pytest's tree, not in /tmp.
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("TMPDIR", str(tmp_path_factory.mktemp("workers")))
        with cluster_client(None, 2) as c:
            yield c


def test_serial_rows(serial, spec6):
    assert [r["sample"] for r in serial.rows] == list(range(6))
    assert [r["track"] for r in serial.rows] == [str(t) for t in spec6.tracks] + [str(t) for t in spec6.tracks[:2]]
    assert [r["BoomController.u_max"] for r in serial.rows] == [0.1, 0.12] * 3
    for r in serial.rows:
        assert r["error"] == ""
        assert 1.0 <= r["speed"] <= 3.0 and 100.0 <= r["BoomPlant.F_coulomb"] <= 400.0
        for side in ("left", "right"):
            assert r[f"tip_rms_off_{side}"] > 0 and r[f"tip_rms_on_{side}"] > 0
            assert r[f"reduction_{side}"] == r[f"tip_rms_off_{side}"] / r[f"tip_rms_on_{side}"]
        off = math.sqrt((r["tip_rms_off_left"] ** 2 + r["tip_rms_off_right"] ** 2) / 2)
        on = math.sqrt((r["tip_rms_on_left"] ** 2 + r["tip_rms_on_right"] ** 2) / 2)
        assert r["reduction"] == pytest.approx(off / on, rel=1e-12)
        assert 0 < r["rod_max_on"] < 0.1485 and r["p_max_on"] > 0
        assert r["stable"] == (r["stability_reason"] == "")
    # the four tracks excite the boom differently
    assert len({r["tip_rms_off_left"] for r in serial.rows[:4]}) == 4
    q = serial.quantiles()
    assert q["p10"] <= q["p50"] <= q["p90"]
    assert q["p50"] == float(np.median([r["reduction"] for r in serial.rows]))


def test_local_cluster_equals_serial(serial, spec6, fmus, client, profile_csv):
    table = run_campaign(spec6, client, fmus=fmus)
    assert same_rows(table.rows, serial.rows)
    # both workers ran samples, each with the FMUs (extracted, by content) and the profile written
    # into its own scratch folder once
    def contents(dask_worker):
        cache = Path(dask_worker.local_directory) / CACHE_FOLDER
        return {d: sorted(str(p.relative_to(cache / d)) for p in (cache / d).glob("*/*")) for d in os.listdir(cache)}

    sets = client.run(contents)
    assert len(sets) == 2 and len({tuple(s) for s in sets.values()}) == 1
    (listing,) = next(iter(sets.values())).values()
    assert "c0/profiles" in listing
    assert sorted(p.split("/")[1].rsplit("-", 1)[0] for p in listing if p.startswith("fmus/")) == \
        ["BoomController", "BoomPlant", "Track", "Tractor"]


def _square_or_die(marker: str, x: int) -> int:
    """Kills its own worker process the first time it runs for x == 0."""
    if x == 0 and not os.path.exists(marker):
        Path(marker).touch()
        os.kill(os.getpid(), signal.SIGKILL)
    return x * x


def _head(folder: Path, x: int) -> bytes:
    return (folder / "data" / "a.bin").read_bytes()[:x]


def test_map_completed_retries_a_killed_worker(client, tmp_path):
    marker = str(tmp_path / "killed-once")
    results = dict(map_completed(_square_or_die, [(marker, x) for x in range(6)], client))
    assert Path(marker).exists()  # the first attempt did kill its worker
    assert results == {x: x * x for x in range(6)}


def test_map_completed_ships_files_and_keeps_order_serially(client):
    files = FileSet.of({"data/a.bin": bytes(range(10))})
    jobs = [(x,) for x in range(5)]
    on_cluster = dict(map_completed(_head, jobs, client, files=files))
    serially = list(map_completed(_head, jobs, None, files=files))
    assert [i for i, _ in serially] == list(range(5))
    assert on_cluster == dict(serially) == {x: bytes(range(x)) for x in range(5)}
    assert run_parallel(pow, [(2, 3), (3, 2)], workers=1) == [8, 9]
    assert run_parallel(pow, [(2, 3), (3, 2)], client=client) == [8, 9]


def test_run_parallel_raises_the_first_error(client):
    with pytest.raises(ZeroDivisionError):
        run_parallel(divmod, [(1, 1), (1, 0)], client=client)


@pytest.mark.slow
def test_worker_killed_mid_campaign(serial, spec6, fmus, client, tmp_path):
    """SIGKILL a worker that is running a sample once the first row is in; all rows still come."""
    spec = replace(spec6, duration_s=60.0)
    reference = run_campaign(spec, workers=1, fmus=fmus)
    pids = client.run(os.getpid)
    killed = {}

    def kill_when_first_row_is_written() -> None:
        csv = tmp_path / CSV_NAME
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if csv.exists() and len(csv.read_text().splitlines()) >= 2:
                busy = [w for w, keys in client.processing().items() if keys and w in pids]
                if busy:
                    killed["rows"] = len(csv.read_text().splitlines()) - 1
                    os.kill(pids[busy[0]], signal.SIGKILL)
                    killed["pid"] = pids[busy[0]]
                    return
            time.sleep(0.005)

    watcher = threading.Thread(target=kill_when_first_row_is_written)
    watcher.start()
    table = run_campaign(spec, client, fmus=fmus, out_dir=tmp_path)
    watcher.join()
    assert killed and killed["rows"] < spec.samples
    assert same_rows(table.rows, reference.rows)
    client.wait_for_workers(2, timeout=30)  # the nanny restarted it
    assert killed["pid"] not in client.run(os.getpid).values()


def test_refused_parameter_gives_an_error_row(fmus, tmp_path):
    spec = CampaignSpec(samples=3, seed=1, duration_s=40.0, values={"BoomPlant.F_coulomb": [300.0, -5.0]})
    table = run_campaign(spec, workers=1, fmus=fmus, out_dir=tmp_path)
    good, bad, again = table.rows
    assert good["error"] == again["error"] == "" and good["reduction"] > 0
    assert bad["error"].startswith("FMUError") and "F_coulomb = -5 is below its minimum 0" in bad["error"]
    assert bad["stable"] is False and math.isnan(bad["reduction"])
    assert table.failed_count == 1
    on_file = read_rows_csv(tmp_path / CSV_NAME, spec.columns, {"BoomPlant.F_coulomb": "Real"})
    assert same_rows(on_file, table.rows, skip=())


def _spec_toml(spec: CampaignSpec, path: Path) -> Path:
    lines = ["[campaign]", f"samples = {spec.samples}", f"seed = {spec.seed}", f"duration = {spec.duration_s!r}",
             f"tracks = {json.dumps([str(t) for t in spec.tracks])}", f"sampling = {json.dumps(spec.sampling)}",
             "[ranges]", *[f"{json.dumps(k)} = {list(v)!r}" for k, v in spec.ranges.items()],
             "[values]", *[f"{json.dumps(k)} = {list(v)!r}" for k, v in spec.values.items()]]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.slow
def test_real_scheduler_and_worker_through_the_cli(serial, spec6, tmp_path, capsys):
    """``dask scheduler`` and ``dask worker`` as separate processes on 127.0.0.1, reached by --scheduler."""
    address_file = tmp_path / "scheduler.json"
    common = ["--no-dashboard"]
    scheduler = subprocess.Popen([str(DASK), "scheduler", "--host", "127.0.0.1", "--port", "0",
                                  "--scheduler-file", str(address_file), *common],
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=tmp_path)
    worker = None
    try:
        deadline = time.monotonic() + 60
        while not address_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(address_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        worker = subprocess.Popen([str(DASK), "worker", address, "--nworkers", "1", "--nthreads", "1", *common],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=tmp_path)
        from distributed import Client

        with Client(address, timeout=30) as probe:
            probe.wait_for_workers(1, timeout=60)
        out = tmp_path / "out"
        assert main(["campaign", str(_spec_toml(spec6, tmp_path / "spec.toml")), "--out", str(out),
                     "--scheduler", address]) == 0
        assert f"on the dask scheduler at {address}" in capsys.readouterr().out
    finally:
        for process in (worker, scheduler):
            if process is not None:
                process.terminate()
                process.wait(timeout=30)
    types = {"BoomPlant.F_coulomb": "Real", "BoomController.u_max": "Real"}
    assert same_rows(read_rows_csv(out / CSV_NAME, spec6.columns, types), serial.rows)


@pytest.mark.parametrize("text, key", [
    ("[campaign]\nseed = 1\nduration = 40", "campaign.samples"),
    ("[campaign]\nsamples = 0\nseed = 1\nduration = 40", "campaign.samples"),
    ("[campaign]\nsamples = 2.5\nseed = 1\nduration = 40", "campaign.samples"),
    ("[campaign]\nsamples = 2\nseed = -1\nduration = 40", "campaign.seed"),
    ("[campaign]\nsamples = 2\nseed = 1\nduration = 39", "campaign.duration"),
    ("[campaign]\nsamples = 2\nseed = 1\nduration = 40.0005", "campaign.duration"),
    ("[campaign]\nsamples = 2\nseed = 1\nduration = 40\nstep = 0", "campaign.step"),
    ("[campaign]\nsamples = 2\nseed = 1\nduration = 40\nsampling = \"sobol\"", "campaign.sampling"),
    ("[campaign]\nsamples = 2\nseed = 1\nduration = 40\nstpe = 1e-3", "campaign.stpe"),
    ("[campaign]\nsamples = 2\nseed = 1\nduration = 40\ndesign = \"missing.json\"", "campaign.design"),
    ("[campaign]\nsamples = 2\nseed = 1\nduration = 40\ntracks = []", "campaign.tracks"),
    ("[campaign]\nsamples = 2\nseed = 1\nduration = 40\ntracks = [\"rough\", \"bumpy\"]", "campaign.tracks[1]"),
    ("[campaign]\nsamples = 2\nseed = 1\nduration = 40\ntracks = [\"ISO-C\", \"missing.csv\"]", "campaign.tracks[1]"),
    ("[campaign]\nsamples = 2\nseed = 1\nduration = 40\n[range]\nspeed = [1, 2]", "range"),
    ("[campaign]\nsamples = 2\nseed = 1\nduration = 40\n[ranges]\nspeed = [2, 1]", "ranges.speed"),
    ("[campaign]\nsamples = 2\nseed = 1\nduration = 40\n[ranges]\nspeed = [0, 1]", "ranges.speed"),
    ("[campaign]\nsamples = 2\nseed = 1\nduration = 40\n[ranges]\n\"BoomPlant.F_coulomb\" = [1]",
     'ranges."BoomPlant.F_coulomb"'),
    ("[campaign]\nsamples = 2\nseed = 1\nduration = 40\n[ranges]\nBoomPlant.F_coulomb = [1, \"2\"]",
     'ranges."BoomPlant.F_coulomb"'),
    ("[campaign]\nsamples = 2\nseed = 1\nduration = 40\n[ranges]\n\"Boom.F_coulomb\" = [1, 2]",
     'ranges."Boom.F_coulomb"'),
    ("[campaign]\nsamples = 2\nseed = 1\nduration = 40\n[ranges]\nF_coulomb = [1, 2]", "ranges.F_coulomb"),
    ("[campaign]\nsamples = 2\nseed = 1\nduration = 40\n[values]\n\"Track.speed\" = [1, 2]", 'values."Track.speed"'),
    ("[campaign]\nsamples = 2\nseed = 1\nduration = 40\n[values]\n\"BoomController.enabled\" = [true]",
     'values."BoomController.enabled"'),
    ("[campaign]\nsamples = 2\nseed = 1\nduration = 40\n[values]\n\"BoomPlant.F_coulomb\" = []",
     'values."BoomPlant.F_coulomb"'),
    ("[campaign]\nsamples = 2\nseed = 1\nduration = 40\n[ranges]\nspeed = [1, 2]\n[values]\nspeed = [1]",
     "values.speed"),
    ("[campaign]\nsamples = 2\nseed = 1\nduration = 40\nsamples = 3", "(file)"),
])
def test_spec_errors_name_the_file_and_key(tmp_path, text, key):
    path = tmp_path / "spec.toml"
    path.write_text(text + "\n")
    with pytest.raises(CampaignSpecError) as info:
        read_campaign_spec(path)
    assert info.value.key == key
    assert str(info.value).startswith(f"{path}: {key}: ")


@pytest.mark.parametrize("kind, name, items, message", [
    ("ranges", "BoomPlant.F_colomb", [1.0, 2.0], "the BoomPlant FMU has no variable 'F_colomb'"),
    ("ranges", "BoomPlant.f_coulomb", [1.0, 2.0], "did you mean 'F_coulomb'?"),
    ("ranges", "BoomPlant.tip_left", [1.0, 2.0], "is an output, not a parameter"),
    ("ranges", "Track.repeat", [0.0, 1.0], "ranges are for real parameters"),
    ("values", "Track.repeat", ["sometimes"], "is not a valid Boolean value"),
    ("values", "BoomPlant.F_coulomb", ["heavy"], "is not a valid Float64 value"),
])
def test_variables_are_checked_against_the_fmus(fmus, kind, name, items, message):
    spec = CampaignSpec(samples=2, seed=1, duration_s=40.0, **{kind: {name: items}})
    with pytest.raises(CampaignSpecError, match=message) as info:
        check_variables(spec, fmus.variables)
    assert info.value.key == f'{kind}."{name}"'


def test_cli_spec_error_is_one_line(tmp_path, capsys):
    path = tmp_path / "spec.toml"
    path.write_text("[campaign]\nsamples = 2\nseed = 1\nduration = 40\n[ranges]\n\"BoomPlant.F_colomb\" = [1, 2]\n")
    assert main(["campaign", str(path), "--out", str(tmp_path / "out"), "--workers", "1"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0
    assert err == (f"sprayboom: error: {path}: ranges.\"BoomPlant.F_colomb\": the BoomPlant FMU has no variable "
                   "'F_colomb'")
    assert main(["campaign", str(path), "--out", str(tmp_path / "out"), "--workers", "0"]) == 1
    assert "--workers 0" in capsys.readouterr().err
    assert main(["campaign", str(path), "--out", str(tmp_path / "out"), "--scheduler", "localhost"]) == 1
    assert capsys.readouterr().err.strip() == ("sprayboom: error: cannot connect to the dask scheduler at 'localhost': "
                                               "missing port number in address 'localhost'")
    assert main(["campaign", str(path), "--out", str(tmp_path / "out"), "--scheduler", "tcp://127.0.0.1:8786",
                 "--workers", "2"]) == 1
    assert "not both" in capsys.readouterr().err


def test_example_spec_reads():
    spec = read_campaign_spec(Path(__file__).resolve().parents[1] / "examples" / "campaign.toml")
    assert spec.samples == 8 and spec.duration_s == 40.0 and spec.sampling == "lhs"


@pytest.mark.parametrize("design_below", (True, False))
def test_a_written_spec_reads_back_to_the_same_samples(spec6, tmp_path, design_below):
    shipped = Path(__file__).resolve().parents[1] / "fmu_src" / "BoomController" / "default_design.json"
    design = tmp_path / "designs" / "d.json" if design_below else shipped
    if design_below:
        design.parent.mkdir()
        design.write_bytes(shipped.read_bytes())
    spec = replace(spec6, design=str(design))
    path = write_campaign_spec(spec, tmp_path / "spec.toml")
    text = path.read_text(encoding="utf-8")
    assert ('design = "designs/d.json"' in text) == design_below  # relative where it lies below the file
    back = read_campaign_spec(path)
    assert Path(back.design).resolve() == design.resolve() and back.source == str(path)
    assert (back.samples, back.seed, back.duration_s, back.step_s, back.sampling) == \
        (spec.samples, spec.seed, spec.duration_s, spec.step_s, spec.sampling)
    assert [str(t) for t in back.tracks] == [str(t) for t in spec.tracks]
    assert {k: list(v) for k, v in back.ranges.items()} == {k: list(v) for k, v in spec.ranges.items()}
    assert {k: list(v) for k, v in back.values.items()} == {k: list(v) for k, v in spec.values.items()}
    assert sample_plan(back) == sample_plan(spec)


def test_latin_hypercube_and_cycling():
    spec = CampaignSpec(samples=10, seed=3, duration_s=40.0, tracks=("rough", "ISO-B", "ISO-D"),
                        ranges={"BoomPlant.F_coulomb": [100.0, 400.0], "speed": [1.0, 3.0]},
                        values={"BoomController.u_max": [0.1, 0.11, 0.12]})
    plan = sample_plan(spec)
    for name, (lo, hi), get in (("BoomPlant.F_coulomb", (100.0, 400.0), lambda s: s.values["BoomPlant.F_coulomb"]),
                                ("speed", (1.0, 3.0), lambda s: s.speed_m_s)):
        strata = sorted(int((get(s) - lo) / (hi - lo) * 10) for s in plan)
        assert strata == list(range(10)), name  # one sample in each tenth of each range
    assert [s.track for s in plan] == ["rough", "ISO-B", "ISO-D"] * 3 + ["rough"]
    assert [s.values["BoomController.u_max"] for s in plan[:4]] == [0.1, 0.11, 0.12, 0.1]
    assert len({s.seed for s in plan}) == 10
    assert sample_plan(spec) == plan  # seeded
    uniform = replace(spec, sampling="uniform")
    # each uniform sample depends on its own seed only, not on the number of samples
    assert sample_plan(replace(uniform, samples=4)) == sample_plan(uniform)[:4]
    assert sample_plan(replace(spec, samples=4)) != plan[:4]


def test_default_speeds_and_track_seeds(spec6):
    plan = sample_plan(replace(spec6, ranges={}))
    assert [round(s.speed_m_s * 3.6, 9) for s in plan[:4]] == [5.0, 12.0, 5.0, 5.0]
    assert plan[3].profile == "profiles/3-field.csv" and plan[2].profile is None


def test_resume_extends_a_uniform_campaign(fmus, tmp_path):
    spec = CampaignSpec(samples=4, seed=5, duration_s=40.0, sampling="uniform", tracks=("rough", "ISO-B"),
                        ranges={"BoomPlant.F_coulomb": [150.0, 300.0]})
    first = run_campaign(spec, workers=1, fmus=fmus, out_dir=tmp_path)
    more = run_campaign(replace(spec, samples=6), workers=1, fmus=fmus, out_dir=tmp_path, resume=True)
    assert (more.resumed, more.ran) == (4, 2)
    assert same_rows(more.rows[:4], first.rows, skip=())  # wall_s too: they were not run again
    fresh = run_campaign(replace(spec, samples=6), workers=1, fmus=fmus)
    assert same_rows(more.rows, fresh.rows)
    on_file = read_rows_csv(tmp_path / CSV_NAME, spec.columns, {"BoomPlant.F_coulomb": "Real"})
    assert same_rows(on_file, more.rows, skip=())
    with pytest.raises(CampaignFileError, match="seed differ"):
        run_campaign(replace(spec, seed=6), workers=1, fmus=fmus, out_dir=tmp_path, resume=True)
    lhs = replace(spec, sampling="lhs")
    run_campaign(lhs, workers=1, fmus=fmus, out_dir=tmp_path / "lhs")
    with pytest.raises(CampaignFileError, match="samples differ"):  # a hypercube of 6 has other points
        run_campaign(replace(lhs, samples=6), workers=1, fmus=fmus, out_dir=tmp_path / "lhs", resume=True)


@pytest.mark.slow
def test_ctrl_c_leaves_a_valid_partial_csv_and_resume_finishes(spec6, tmp_path, capsys):
    spec = replace(spec6, samples=10, duration_s=40.0)
    path = _spec_toml(spec, tmp_path / "spec.toml")
    out = tmp_path / "out"
    process = popen_interruptible([sys.executable, "-m", "sprayboom.cli", "campaign", str(path), "--out", str(out),
                                "--workers", "1"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    csv = out / CSV_NAME
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and process.poll() is None:
        if csv.exists() and len(csv.read_text().splitlines()) >= 3:
            break
        time.sleep(0.01)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    assert "run again with --resume" in err
    types = {"BoomPlant.F_coulomb": "Real", "BoomController.u_max": "Real"}
    partial = read_rows_csv(csv, spec.columns, types)
    assert 2 <= len(partial) < spec.samples
    assert [r["sample"] for r in partial] == list(range(len(partial)))  # serially, in order
    assert main(["campaign", str(path), "--out", str(out), "--workers", "1", "--resume"]) == 0
    assert f"ran {spec.samples - len(partial)} samples ({len(partial)} taken from the earlier run)" in \
        capsys.readouterr().out
    rows = read_rows_csv(csv, spec.columns, types)
    assert [r["sample"] for r in rows] == list(range(spec.samples)) and not any(r["error"] for r in rows)
    assert same_rows(rows[:len(partial)], partial, skip=())


def test_report_files(serial, tmp_path):
    paths = write_campaign(serial, tmp_path)
    assert [p.name for p in paths] == ["campaign.csv", "campaign.parquet", "campaign.md", "campaign.png"]
    import pyarrow.parquet as pq

    parquet = pq.read_table(tmp_path / "campaign.parquet").to_pylist()
    assert same_rows(parquet, serial.rows, skip=())
    text = (tmp_path / "campaign.md").read_text()
    q = serial.quantiles()
    assert f"| both tips | {q['p10']:.3g} | {q['p50']:.3g} | {q['p90']:.3g} |" in text
    assert f"| 6 | 6 | 0 | {serial.stable_count} | {6 - serial.stable_count} |" in text
    fig = campaign_figure(serial)
    visible = [ax for ax in fig.axes if ax.get_visible()]
    assert [ax.get_xlabel() for ax in visible] == ["reduction, both tips (off / on) [-]", "BoomPlant.F_coulomb",
                                                   "speed [m/s]", "BoomController.u_max", "track"]
    points = sum(len(line.get_xdata()) for line in visible[1].get_lines())
    assert points == 6


def test_an_extracted_fmu_runs_in_place(fmu_dir, tmp_path):
    """What a campaign worker caches: FMUs extracted once, run in place, bit for bit as the archives."""
    from sprayboom.cosim.master import simulate_system
    from sprayboom.models.suspension import COMPONENTS, boom_suspension

    files = {f"fmi2/{m}.fmu": (fmu_dir / "fmi2" / f"{m}.fmu").read_bytes() for m in COMPONENTS}
    root = FileSet.of(files, unpack=files).materialize(tmp_path)
    assert (root / "fmi2" / "BoomPlant.fmu" / "modelDescription.xml").is_file()
    outputs = ["BoomPlant.tip_left", "BoomPlant.rod_right", "BoomController.u_left"]
    extracted = simulate_system(boom_suspension(root, 2), 2.0, 1e-3, outputs=outputs, progress=False)
    archived = simulate_system(boom_suspension(fmu_dir, 2), 2.0, 1e-3, outputs=outputs, progress=False)
    assert all(np.array_equal(extracted[c], archived[c]) for c in archived.dtype.names)
    assert (root / "fmi2" / "BoomPlant.fmu" / "modelDescription.xml").is_file()  # left for the next run
    assert FileSet.of(files, unpack=files).materialize(tmp_path) == root


@pytest.fixture(scope="module")
def loud(tmp_path_factory):
    """The shipped controller with its output scaled by twice its gain margin (its provenance's)."""
    from sprayboom.fmubuild.design_file import read_design_file, write_design_file
    from sprayboom.studies.calibration import scaled_design

    shipped = read_design_file(Path(__file__).resolve().parents[1] / "fmu_src" / "BoomController" /
                               "default_design.json")
    margin = min(shipped.provenance[c]["gain_margin"] for c in ("translation", "rotation"))
    path = write_design_file(tmp_path_factory.mktemp("loud") / "loud.json",
                             scaled_design(shipped, 2.0 * margin, "a test"))
    return path, build_campaign_fmus(path)


def test_controller_off_runs_serve_every_design_and_equal_the_samples_own(spec6, fmus, loud, client):
    """One off run per sample, computed once, gives every campaign over the samples the rows it
    would have made itself; several campaigns run as one stream give each its own table."""
    spec = replace(spec6, samples=3)
    own = run_campaign(spec, workers=1, fmus=fmus)  # each sample runs its off run itself
    off = run_off_runs(spec, fmus, client)
    assert sorted(off) == [0, 1, 2] and all(not o.error and o.reference.windows == 1 for o in off.values())
    shared = run_campaign(spec, client, fmus=fmus, off_runs=off)
    assert same_rows(shared.rows, own.rows)
    loud_path, loud_fmus = loud
    loud_spec = replace(spec, design=str(loud_path))
    both = run_campaigns([CampaignRun(spec, fmus, off_runs=off), CampaignRun(loud_spec, loud_fmus, [1, 2], off)],
                         client)
    assert same_rows(both[0].rows, own.rows)
    assert [r["sample"] for r in both[1].rows] == [1, 2]
    alone = run_campaign(loud_spec, workers=1, fmus=loud_fmus)
    assert same_rows(both[1].rows, alone.rows[1:])


def test_an_unstable_run_stops_early_with_the_full_runs_verdict(spec6, loud):
    loud_path, loud_fmus = loud
    spec = replace(spec6, samples=2, duration_s=60.0, design=str(loud_path))
    early = run_campaign(spec, workers=1, fmus=loud_fmus)
    full = run_campaign(spec, workers=1, fmus=loud_fmus, early_stop=False)
    for e, f in zip(early.rows, full.rows):
        assert not e["stable"] and not f["stable"] and e["error"] == f["error"] == ""
        assert e["judged_s"] < 60.0 and f["judged_s"] == 60.0
        assert e["judged_s"] % 5.0 == pytest.approx(0.0, abs=1e-9)  # it stops at a chunk of the monitor
        assert e["tip_rms_off_left"] > 0 and math.isfinite(e["reduction"])  # figures over the seconds it ran
