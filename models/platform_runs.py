"""The four-FMU closed loop run by the C harness (fmubuild/c_tools/fmu_harness.c) on another
platform's binaries, natively or under an emulator (:mod:`sprayboom.fmubuild.foreign`), and compared with
the run of this machine's binaries: the check that the Windows and aarch64 builds compute what the
Linux one does (tests/test_cross_platform.py, benchmarks/cross_platform.py).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sprayboom.common.errors import BuildError
from sprayboom.fmubuild.foreign import Runner
from sprayboom.fmubuild.harness import FmuBinary, harness_config, run_harness, samples
from sprayboom.models.suspension import boom_suspension

#: what the runs record: a signal of each FMU, the plant's from its three subsystems
OUTPUTS = ("BoomPlant.tip_left", "BoomPlant.tip_right", "BoomPlant.a_left", "BoomPlant.rod_right",
           "BoomPlant.pA_left", "BoomController.u_left", "BoomController.u_right", "Tractor.x_mount",
           "Tractor.psi_mount", "Track.z_fl")


def closed_loop(fmu_dir: str | Path, fmi_version: int, harness: Path, work_dir: str | Path,
                runner: Runner | None = None, stop_time_s: float = 20.0, step_s: float = 1e-3,
                state_every_s: float = 5.0, record_every: int = 20, timeout_s: float = 600.0) -> np.ndarray:
    """The boom suspension of ``fmu_dir`` (rough track, controller on) for ``stop_time_s``, each
    FMU's state taken, serialized, deserialized and set again every ``state_every_s``.

    Parameters
    ----------
    harness : fmu_harness built for ``runner``'s platform (:func:`sprayboom.fmubuild.harness.compile_tool`)
    work_dir : where the FMUs are unpacked
    runner : the platform and how to run its programs; default this machine's
    record_every : steps between the recorded samples

    Returns
    -------
    One row per sample: the step count, then :data:`OUTPUTS` (SI units).
    """
    system = boom_suspension(fmu_dir, fmi_version)
    binaries = {c.name: FmuBinary.unpack(c.fmu, Path(work_dir) / c.name, runner) for c in system.components}
    config = harness_config(binaries, {c.name: dict(c.parameters) for c in system.components},
                            [(c.source, c.target) for c in system.connections], [], OUTPUTS, step_s,
                            round(stop_time_s / step_s), states_every=round(state_every_s / step_s),
                            record_every=record_every)
    run = run_harness(harness, config, timeout=timeout_s, runner=runner)
    if run.returncode != 0:
        raise BuildError(f"the closed loop on {runner.target.name if runner else 'this machine'} failed "
                         f"(exit {run.returncode}): {run.stderr[-3000:]}")
    return samples(run)


def relative_differences(run: np.ndarray, reference: np.ndarray) -> dict[str, float]:
    """Per output: the largest difference over the run, relative to the reference's largest
    magnitude (a pointwise ratio would blow up where a signal crosses zero)."""
    if run.shape != reference.shape or not np.array_equal(run[:, 0], reference[:, 0]):
        raise BuildError(f"the runs recorded different samples: {run.shape} and {reference.shape}")
    scale = np.max(np.abs(reference[:, 1:]), axis=0)
    if np.any(scale == 0.0):
        raise BuildError(f"outputs that stay zero in the reference run: "
                         f"{[n for n, s in zip(OUTPUTS, scale) if s == 0.0]}")
    worst = np.max(np.abs(run[:, 1:] - reference[:, 1:]), axis=0) / scale
    return dict(zip(OUTPUTS, (float(x) for x in worst)))
