"""The main job end to end at reduced length: every file it promises, and a controller that is
stable on the nonlinear plant."""

from __future__ import annotations

import io
import json
import re
from pathlib import Path

import pytest
from fmpy.validation import validate_fmu

from sprayboom.cosim.ssp import read_ssp
from sprayboom.common.progress import Progress
from sprayboom.main_job import run_main_job
from sprayboom.studies.acceptance import MonteCarloSettings
from sprayboom.studies.campaign import read_campaign_spec

pytestmark = pytest.mark.slow


QUICK_MONTE_CARLO = MonteCarloSettings(samples=4, duration_s=40.0, max_steps=1)


@pytest.fixture(scope="module")
def job(tmp_path_factory, quick_settings):
    out = tmp_path_factory.mktemp("run")
    stages = io.StringIO()  # piped: one line per stage
    summary = run_main_job(out, identification=quick_settings, duration_s=40.0, variants=False,
                           monte_carlo=QUICK_MONTE_CARLO, progress=Progress(stream=stages), workers=2)
    (out / "stages.txt").write_text(stages.getvalue())
    return out, summary


def test_each_stage_says_what_it_did_in_one_line(job):
    out, _ = job
    lines = (out / "stages.txt").read_text().splitlines()
    assert [line.split("]")[0] + "]" for line in lines] == ["[build]", "[identify]", "[design]", "[gate (c)]",
                                                            "[validate]", "[report]"], lines
    assert all(re.search(r" \(\d+\.\d s\)$", line) for line in lines), lines
    assert "without friction compensation: beta" in lines[2] and "after gates (a), (b)" in lines[2]
    assert "Monte Carlo" in lines[3] and "calibration: " in lines[3]
    assert "inverted: the box's smallest" in lines[1]


def test_main_job_writes_everything(job):
    out, _ = job
    for version in (2, 3):
        for model in ("Track", "Tractor", "BoomPlant", "BoomController"):
            path = out / "fmus" / f"fmi{version}" / f"{model}.fmu"
            assert path.is_file() and validate_fmu(str(path)) == []
        assert read_ssp(out / "fmus" / f"fmi{version}" / "BoomSuspension.ssp").component("BoomController")
    for name in ("BoomSuspension.ssp", "identified_model.json", "identification.png", "identification.md",
                 "design.json", "design.md", "acceptance.md", "robustness_translation.png", "robustness_rotation.png",
                 "sensitivity.png", "validation_rough.png", "validation_smooth.png", "summary.json", "summary.md",
                 "monte_carlo/campaign.csv", "monte_carlo/campaign.md", "monte_carlo/campaign.png"):
        assert (out / name).is_file(), name
    for key in ("without_compensation", "with_compensation"):
        for name in ("design.json", "design.md", "acceptance.md", "monte_carlo/campaign.csv"):
            assert (out / "variants" / key / name).is_file(), (key, name)
    assert (out / "variants" / "with_compensation" / "identification.md").is_file()
    # each gate-(c) Monte Carlo leaves a campaign spec that `sprayboom campaign` reads (its design beside it)
    for spec_file in (out / "variants" / "without_compensation" / "gate_c").glob("gate_c_step_*.toml"):
        spec = read_campaign_spec(spec_file)
        assert spec.samples == QUICK_MONTE_CARLO.samples and spec.duration_s == QUICK_MONTE_CARLO.duration_s
        assert Path(spec.design) == spec_file.with_suffix(".json").resolve()
    assert (out / "variants" / "without_compensation" / "gate_c" / "gate_c_step_0.toml").is_file()
    text = (out / "summary.md").read_text()
    assert "Tip RMS reduction on the rough track" in text and "isolation bound" in text
    assert "binding gate" in text and "Monte Carlo" in text


def test_the_shipped_design_follows_the_stated_decision(job):
    """The compensated design ships only if it passes gate (c) and beats the other on the smooth
    track and in the Monte Carlo median: recomputed here from the summary's own numbers."""
    out, summary = job
    v = summary["variants"]

    def smooth(key):
        return next(r["reduction_both_tips"] for r in v[key]["validation"] if r["track"] == "smooth")

    comp, plain = v["with_compensation"], v["without_compensation"]
    ships = (comp["acceptance"]["passed"] and smooth("with_compensation") > smooth("without_compensation")
             and comp["acceptance"]["monte_carlo"][-1]["p50"] > plain["acceptance"]["monte_carlo"][-1]["p50"])
    assert summary["shipped"] == ("with_compensation" if ships else "without_compensation")
    shipped = json.loads((out / "design.json").read_text())
    assert ("friction_compensation" in shipped) == ships
    assert shipped["A"] == json.loads((out / "variants" / summary["shipped"] / "design.json").read_text())["A"]


def test_every_gate_is_reported_and_the_controllers_are_stable(job):
    out, summary = job
    saved = json.loads((out / "summary.json").read_text())
    assert saved["shipped"] == summary["shipped"]
    for key, variant in summary["variants"].items():
        mc = variant["acceptance"]["monte_carlo"]
        assert 1 <= len(mc) <= QUICK_MONTE_CARLO.max_steps + 1 and mc[-1]["samples"] == QUICK_MONTE_CARLO.samples
        assert set(variant["acceptance"]["binding"]) == {"translation", "rotation"}
        for row in variant["validation"]:
            assert row["on"]["pressure_max"] <= 130e5
            assert row["stability"]["stable"], (key, row["track"], row["stability"]["reason"])
        assert 0 < variant["fraction_of_isolation_bound"] < 1.5
        for track in ("rough", "smooth"):  # the deposit of the nominal runs, off and on
            dose = variant["dose"][track]
            assert 0 < dose["on"]["cv_longitudinal"] and 0 < dose["off"]["cv_longitudinal"]
            assert dose["cv_reduction"] == pytest.approx(dose["off"]["cv_longitudinal"] / dose["on"]["cv_longitudinal"])
    assert summary["isolation_bound"]["both_tips"] > 1.0


def test_the_criterion_and_its_calibration_are_reported(job):
    """acceptance.md states the criterion and the run length and tables the calibration controls;
    at 4 samples the full-dead-band control (samples 33 and 14) does not apply."""
    out, summary = job
    text = (out / "acceptance.md").read_text()
    assert "30 s windows after 10 s of settling" in text and "A 40 s run has 1 window" in text
    assert "## Calibration of the stability criterion" in text
    for key in ("without_compensation", "with_compensation"):
        controls = summary["variants"][key]["acceptance"]["calibration"]
        assert [c["kind"] for c in controls] == ["negative", "negative", "negative", "positive"]
        assert controls[0]["control"] == "controller-off runs judged as controller-on runs"
        assert all(c["samples"] == QUICK_MONTE_CARLO.samples for c in controls)
        for c in controls:
            assert c["passed"] == (c["flagged"] == 0 if c["kind"] == "negative" else c["flagged"] >= 0.9 * c["samples"])
            assert f"| {c['kind']} | {c['control']}" in text
    # the calibration's designs and specs are kept beside the variants'
    specs = sorted((out / "variants" / "calibration").glob("control_*.toml"))
    assert len(specs) == 3 and all(read_campaign_spec(p).samples == QUICK_MONTE_CARLO.samples for p in specs)
    targets = summary["variants"][summary["shipped"]]["targets"]
    assert targets["rough_reduction"]["target"] == 3.7 and targets["monte_carlo_p50"]["target"] == 2.0
    assert "## Targets of the gate-(c) issue" in (out / "summary.md").read_text()


def test_tradeoff_command_refuses_bad_betas(capsys):
    from sprayboom.cli import main

    with pytest.raises(SystemExit):
        main(["tradeoff", "--out", "unused", "--betas", "1,x"])
    assert "--betas '1,x': expected numbers" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["tradeoff", "--out", "unused", "--betas", "1,-2"])
    assert "every beta must be > 0" in capsys.readouterr().err


def test_tradeoff_reports_the_check_and_the_plant_for_each_beta(tmp_path, quick_settings):
    from sprayboom.reporting.tradeoff import tradeoff_figure, write_tradeoff
    from sprayboom.studies.tradeoff import beta_tradeoff

    notes = []  # what the tradeoff stage shows on a terminal, from its first second on
    rows = beta_tradeoff(tmp_path, betas=(20.0,), identification=quick_settings, duration_s=40.0, variants=False,
                         note=notes.append)
    order = ["identifying the plant", "beta iteration: designing", "beta iteration: validating on the nonlinear plant",
             "beta 20: designing", "beta 20: validating on the nonlinear plant"]
    at = [notes.index(text) for text in order]
    assert at[0] == 0 and at == sorted(at), notes
    iterations = notes[at[1] + 1:at[2]]  # each design of the beta iteration is shown as it is made
    assert iterations and all(re.match(r"(translation|rotation): design \d+, beta ", n) for n in iterations), iterations
    assert [r.label for r in rows] == ["beta iteration", "beta 20"]
    iterated, fixed = rows
    assert fixed.beta == (20.0, 20.0) and max(iterated.beta) < 20.0
    # the iteration's own design passes the check; a far larger beta passes it with room and,
    # keeping |T| far lower, controls less on the nonlinear plant
    assert "crossed" not in iterated.verdict and fixed.verdict == ("far_below", "far_below")
    assert fixed.reduction_both_tips < iterated.reduction_both_tips
    assert all(r.stable_everywhere for r in rows)
    write_tradeoff(rows, tmp_path, 40.0, False)
    table = (tmp_path / "tradeoff.md").read_text()
    assert "| beta iteration |" in table and "| beta 20 |" in table
    assert len(json.loads((tmp_path / "tradeoff.json").read_text())) == 2
    ax = tradeoff_figure(rows).axes[0]
    assert ax.get_xlabel().startswith("beta") and ax.get_ylabel().startswith("tip RMS reduction")
    assert ax.get_xscale() == "log" and ax.get_title()
