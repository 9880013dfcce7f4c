"""A demonstration run of the plant FMU: the boom on its position loops, shaken by the mount."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from fmpy.util import write_csv  # noqa: E402

from plant.simulate import simulate_plant  # noqa: E402

# Mount motion of a tractor on a rough field, as a few sines: amplitude, frequency [Hz], phase.
DEMO_JOLT = ((0.004, 0.7, 0.0), (0.003, 1.6, 1.0), (0.002, 3.1, 2.0))  # m
DEMO_YAW = ((0.002, 0.5, 0.3), (0.001, 1.9, 1.3))  # rad


def demo_inputs(t: np.ndarray) -> dict[str, np.ndarray]:
    def sines(terms):
        value = sum(a * np.sin(2 * np.pi * f * t + ph) for a, f, ph in terms)
        rate = sum(a * 2 * np.pi * f * np.cos(2 * np.pi * f * t + ph) for a, f, ph in terms)
        return value, rate

    x, v = sines(DEMO_JOLT)
    psi, r = sines(DEMO_YAW)
    return {"x_mount": x, "v_mount": v, "psi_mount": psi, "r_mount": r}


def run_demo(fmu_path: Path, out_dir: Path, duration_s: float = 20.0, step_s: float = 1e-3) -> list[Path]:
    """Simulate the plant on the demo mount motion; write ``plant_demo.csv`` and ``plant_demo.png``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    t = np.arange(0.0, duration_s + 0.5 * step_s, step_s)
    inputs = demo_inputs(t)
    result = simulate_plant(fmu_path, t, inputs)
    csv_path = out_dir / "plant_demo.csv"
    write_csv(str(csv_path), result)

    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    tip_mount = inputs["x_mount"] - 6.0 * inputs["psi_mount"]
    axes[0].plot(t, 1e3 * tip_mount, color="0.6", label="mount motion at the left tip position")
    axes[0].plot(t, 1e3 * result["tip_left"], label="left tip")
    axes[0].plot(t, 1e3 * result["tip_right"], label="right tip", alpha=0.8)
    axes[0].set_ylabel("fore-aft [mm]")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title("BoomPlant on its position loops, mount shaken (no active control)")
    axes[1].plot(t, 1e3 * result["rod_left"], label="left rod")
    axes[1].plot(t, 1e3 * result["rod_right"], label="right rod")
    axes[1].set_ylabel("rod (LVDT) [mm]")
    axes[1].legend(loc="upper right", fontsize=8)
    for name in ("pA_left", "pB_left", "pA_right", "pB_right"):
        axes[2].plot(t, 1e-5 * result[name], label=name)
    axes[2].set_ylabel("pressure [bar]")
    axes[2].set_xlabel("time [s]")
    axes[2].legend(loc="upper right", fontsize=8, ncol=4)
    fig.tight_layout()
    png_path = out_dir / "plant_demo.png"
    fig.savefig(png_path, dpi=110)
    plt.close(fig)
    return [csv_path, png_path]
