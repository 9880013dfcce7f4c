"""What the command line prints: stage progress (live on a terminal, one line per stage when
piped), --quiet, tables cut to the terminal's 120 columns, --version, the help of --scheme, and
bad numbers refused by the argument parser before anything runs."""

from __future__ import annotations

import io
import re
import time

import pytest

from sprayboom.common.progress import MAX_WIDTH, Progress
from sprayboom.common.tables import fit_width, markdown_table
from sprayboom.cli import main


def test_piped_progress_prints_one_line_per_stage_with_its_time():
    out = io.StringIO()  # not a terminal
    progress = Progress(stream=out)
    assert progress.live is False and progress.bars is False
    with progress.stage("design") as stage:
        stage.note("translation channel, beta 1.2")  # notes are for a terminal only
        stage.summary = "beta 1.46 / 1.26"
    with progress.stage("validate") as stage:
        stage.note("30 runs")  # without a summary the last note is the line
    lines = out.getvalue().splitlines()
    assert len(lines) == 2
    assert re.fullmatch(r"\[design\] beta 1\.46 / 1\.26 \(\d+\.\d s\)", lines[0]), lines[0]
    assert re.fullmatch(r"\[validate\] 30 runs \(\d+\.\d s\)", lines[1]), lines[1]


def test_live_progress_rewrites_the_stage_line_in_place():
    out = io.StringIO()
    progress = Progress(stream=out, live=True)
    with progress.stage("identify") as stage:
        stage.note("multisine 1 of 4")
        stage.note("multisine 2 of 4")
    text = out.getvalue()
    # each note rewrites the line; at the end it is cleared and the stage's line written for good
    assert text.count("\r[identify] multisine") == 3 and text.endswith("\n")
    assert "\r" + " " * MAX_WIDTH + "\r[identify] multisine 2 of 4" in text
    last = text.split("\r")[-1]
    assert re.fullmatch(r"\[identify\] multisine 2 of 4 \(\d+\.\d s\)\n", last), last
    assert all(len(piece) <= MAX_WIDTH for piece in text.replace("\n", "").split("\r"))


def test_quiet_progress_says_nothing():
    out = io.StringIO()
    progress = Progress(stream=out, quiet=True)
    with progress.stage("build") as stage:
        stage.note("BoomPlant")
        stage.summary = "built"
    progress.say("a line")
    assert out.getvalue() == "" and progress.bars is False


def test_a_wide_table_is_cut_to_120_columns_and_says_where_the_rest_is():
    header = [f"a rather long column name {i}" for i in range(9)]
    wide = markdown_table(header, [[f"{i * 1.2345:.4f}" for i in range(9)]] * 3)
    assert max(len(line) for line in wide.splitlines()) > 120
    cut = fit_width(wide, "the full table is in summary.md")
    lines = cut.splitlines()
    assert all(len(line) <= 120 for line in lines)
    assert lines[0].startswith("| a rather long column name 0 |")
    assert re.fullmatch(r"\(\d+ more columns: the full table is in summary\.md\)", lines[-1]), lines[-1]
    narrow = markdown_table(["a", "b"], [["1", "2"]])
    assert fit_width(narrow, "x") == narrow


def test_version(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    assert re.fullmatch(r"sprayboom \S+\n", capsys.readouterr().out)


def test_scheme_has_help_text(capsys):
    with pytest.raises(SystemExit):
        main(["simulate", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--scheme {gauss-seidel,jacobi}" in text
    assert "components step one after another" in text and "jacobi: all inputs are set" in text


def test_a_negative_step_size_is_read_as_a_value_and_refused_with_the_reason(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["simulate", str(tmp_path / "B.ssp"), "--stop-time", "1", "--step-size", "-1e-3",
              "--output", str(tmp_path / "out.csv")])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "--step-size -1e-3: must be a finite number above 0 s" in err
    assert "expected one argument" not in err


@pytest.mark.parametrize("option", ("--duration", "--monte-carlo-duration"))
def test_run_refuses_a_run_length_before_anything_starts(tmp_path, capsys, option):
    out = tmp_path / "results"
    began = time.perf_counter()
    with pytest.raises(SystemExit) as exit_:
        main(["run", "--out", str(out), option, "-1"])
    assert exit_.value.code == 2 and time.perf_counter() - began < 5.0
    assert f"{option} -1: must be a finite number at least 40 s" in capsys.readouterr().err
    assert not out.exists()  # nothing was built


def test_simulate_quiet_prints_only_the_result_line(ssp_files, tmp_path, capsys):
    args = ["simulate", str(ssp_files[2]), "--stop-time", "0.05", "--step-size", "0.001",
            "--output", str(tmp_path / "out.csv")]
    assert main(args) == 0
    loud = capsys.readouterr()
    assert loud.out.startswith("simulating ") and "wrote " in loud.out
    assert main(args + ["--quiet"]) == 0
    quiet = capsys.readouterr()
    assert quiet.err == "" and quiet.out.count("\n") == 1 and quiet.out.startswith("wrote ")
