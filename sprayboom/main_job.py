"""The main job behind ``sprayboom run --out DIR``."""

from __future__ import annotations

import time
from pathlib import Path

from fmubuild.build import build_model
from fmubuild.cli import BUILT_MODELS
from plant.demo import run_demo


def run_main_job(out_dir: Path) -> dict[str, Path]:
    """Build all FMUs into ``out_dir/fmus`` and run the stages; returns the files written, by name."""
    out_dir = Path(out_dir)
    written: dict[str, Path] = {}
    start = time.perf_counter()
    for model in BUILT_MODELS:
        for path in build_model(model, out_dir / "fmus"):
            written[f"{path.parent.name}/{path.name}"] = path
    print(f"[build] {len(written)} FMUs in {out_dir / 'fmus'} ({time.perf_counter() - start:.1f} s)")
    start = time.perf_counter()
    for path in run_demo(out_dir / "fmus" / "fmi2" / "BoomPlant.fmu", out_dir):
        written[path.name] = path
    print(f"[plant demo] plant_demo.csv, plant_demo.png ({time.perf_counter() - start:.1f} s)")
    return written
