"""The calibration of gate (c)'s stability criterion at full size: 40 samples of 600 s at the main
job's seed, over gate (c)'s box (sprayboom.studies.calibration).

The designs are those the main job judged: its designs at the betas of gates (a) and (b), kept in
tests/data/gates_a_b/ (written by ``sprayboom run``, see their provenance), and the full
dead-band compensation of the design-gates issue (studies/calibration_data/). The controller-off
runs are made once for the module and serve every control, as in gate (c).

Every control runs on all 40 samples but the two scaled by a tenth, which run to their end (a
stable run cannot stop early): here they run on the first ten samples, every track twice, to
keep the suite's time; the main job runs them on all 40 and tables them in acceptance.md.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from sprayboom.cosim.cluster import cluster_client
from sprayboom.fmubuild.design_file import read_design_file
from sprayboom.studies.acceptance import MonteCarloSettings, prepare_campaign
from sprayboom.studies.calibration import (FULL_COMPENSATION_DESIGN, FULL_COMPENSATION_UNSTABLE, GAIN_MARGIN_FACTOR,
                                           NEGATIVE_SCALE, POSITIVE_SHARE, scaled_design)
from sprayboom.studies.campaign import CampaignRun, run_campaigns, run_off_runs

pytestmark = pytest.mark.slow

DATA = Path(__file__).resolve().parent / "data" / "gates_a_b"
MONTE = MonteCarloSettings()  # the main job's: 40 samples, seed 2026, 600 s
#: The samples the negative controls scaled by a tenth run on here (module docstring).
TENTH_SAMPLES = list(range(10))


@pytest.fixture(scope="module")
def client():
    with cluster_client(None, 2) as c:
        yield c


@pytest.fixture(scope="module")
def campaign(fmu_dir, tmp_path_factory):
    """gate (c)'s campaign of a design: its spec and FMUs (the controller built with it)."""
    work = tmp_path_factory.mktemp("calibration")

    def make(design, label):
        return prepare_campaign(design, fmu_dir, work, MONTE, None, label)

    return make


@pytest.fixture(scope="module")
def off_runs(campaign, client):
    spec, fmus = campaign(read_design_file(DATA / "without_compensation.json"), "reference")
    return run_off_runs(spec, fmus, client)


def run_control(campaign, off_runs, client, design, label, samples=None):
    spec, fmus = campaign(design, label)
    (table,) = run_campaigns([CampaignRun(spec, fmus, samples, off_runs)], client)
    assert table.failed_count == 0, [r["error"] for r in table.rows if r["error"]]
    return table


def test_every_controller_off_run_judged_as_the_on_run_is_stable(off_runs):
    assert len(off_runs) == MONTE.samples
    unstable = {i: o.stability_reason_off for i, o in off_runs.items() if o.error or not o.stable_off}
    assert unstable == {}


@pytest.mark.parametrize("variant", ["without_compensation", "with_compensation"])
def test_each_design_with_its_output_scaled_by_a_tenth_is_stable_in_every_sample(campaign, off_runs, client, variant):
    design = scaled_design(read_design_file(DATA / f"{variant}.json"), NEGATIVE_SCALE, "the test")
    table = run_control(campaign, off_runs, client, design, f"tenth_{variant}", TENTH_SAMPLES)
    assert sorted({r["track"] for r in table.rows}) == sorted(MONTE.tracks)
    assert [(r["sample"], r["stability_reason"]) for r in table.rows if not r["stable"]] == []


def test_the_design_at_one_and_a_half_times_its_gain_margin_is_flagged_in_nine_samples_of_ten(
        campaign, off_runs, client):
    design = read_design_file(DATA / "without_compensation.json")
    margin = min(design.provenance[c]["gain_margin"] for c in ("translation", "rotation"))
    table = run_control(campaign, off_runs, client, scaled_design(design, GAIN_MARGIN_FACTOR * margin, "the test"),
                        "loud")
    flagged = [r["sample"] for r in table.rows if not r["stable"]]
    assert len(flagged) >= POSITIVE_SHARE * MONTE.samples, [(r["sample"], r["reduction"]) for r in table.rows
                                                            if r["stable"]]
    # the verdicts are certain early: the runs stopped long before their 600 s
    assert sum(r["judged_s"] for r in table.rows if not r["stable"]) < 0.5 * len(flagged) * MONTE.duration_s


def test_the_full_dead_band_compensation_is_flagged_in_the_samples_found_unstable(campaign, off_runs, client):
    table = run_control(campaign, off_runs, client, read_design_file(FULL_COMPENSATION_DESIGN), "full",
                        samples=list(FULL_COMPENSATION_UNSTABLE))
    assert sorted(r["sample"] for r in table.rows) == sorted(FULL_COMPENSATION_UNSTABLE)
    assert [r["sample"] for r in table.rows if r["stable"]] == []


def test_the_kept_designs_are_what_the_main_job_judged():
    """The test data are the main job's designs at the betas of gates (a) and (b), one per variant."""
    for variant in ("without_compensation", "with_compensation"):
        design = read_design_file(DATA / f"{variant}.json")
        assert (design.friction_compensation is not None) == (variant == "with_compensation")
        assert design.provenance["kept_as"].startswith("test data of tests/test_calibration.py")
