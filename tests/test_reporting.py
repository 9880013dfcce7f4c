"""The reporting layer: the one Markdown table helper, strict JSON, output folders, and the
validation figure's content (inspected through the Figure object)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from sprayboom.common.errors import InputError
from sprayboom.common.tables import markdown_table
from sprayboom.reporting.files import json_text, output_folder
from sprayboom.reporting.validation import tips_figure


def test_markdown_table_escapes_and_aligns():
    text = markdown_table(("a", "b"), [(1, "x|y"), (2.5, "z")], align="rl")
    assert text.splitlines() == ["| a | b |", "|---:|---|", "| 1 | x\\|y |", "| 2.5 | z |"]
    with pytest.raises(ValueError, match="row 0 has 1 cells"):
        markdown_table(("a", "b"), [(1,)])


def test_json_is_strict_and_numpy_aware():
    doc = json.loads(json_text({"x": np.float64(1.5), "a": np.arange(3), "bad": math.nan, "inf": [math.inf]}))
    assert doc == {"x": 1.5, "a": [0, 1, 2], "bad": None, "inf": [None]}


def test_output_folder_refuses_a_file(tmp_path):
    (tmp_path / "f").write_text("")
    with pytest.raises(InputError, match="is a file, not a folder"):
        output_folder(tmp_path / "f")
    assert output_folder(tmp_path / "new" / "deeper").is_dir()


def test_tips_figure_shows_both_tips_off_and_on():
    t = np.arange(0, 10, 0.01)
    dtype = [("time", float), ("BoomPlant.tip_left", float), ("BoomPlant.tip_right", float)]
    off, on = np.zeros(t.size, dtype=dtype), np.zeros(t.size, dtype=dtype)
    off["time"] = on["time"] = t
    off["BoomPlant.tip_left"] = off["BoomPlant.tip_right"] = 0.02 + 0.03 * np.sin(2 * np.pi * t)  # 21.2 mm RMS
    on["BoomPlant.tip_left"] = on["BoomPlant.tip_right"] = 0.01 * np.sin(2 * np.pi * t)  # 7.1 mm RMS
    fig = tips_figure(off, on, "Boom tip displacement, rough track, controller off and on", speed_m_s=5 / 3.6)
    top, bottom = fig.axes
    assert top.get_title() == "Boom tip displacement, rough track, controller off and on, 5 km/h"
    assert top.get_ylabel() == "left tip about its mean [mm]" and bottom.get_ylabel() == "right tip about its mean [mm]"
    assert bottom.get_xlabel().startswith("time [s] (the controller runs from t = 0; RMS over t >= 5 s")
    for ax in fig.axes:
        labels = [line.get_label() for line in ax.get_lines()][:2]
        assert labels == ["controller off: RMS 21.2 mm (offset +20.0 mm removed)",
                          "controller on: RMS 7.1 mm (offset +0.0 mm removed)"]
        drawn = ax.get_lines()[0].get_ydata()
        assert abs(float(np.mean(drawn[t >= 5]))) < 1e-9  # the offset is removed from what is drawn
