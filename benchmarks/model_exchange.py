"""Model Exchange figures (issue 21): the cost of one BoomPlant derivative evaluation, fmpy's
CVode against co-simulation over 60 s, and the agreement of Model Exchange with co-simulation.

    python benchmarks/model_exchange.py [--fmu-dir DIR] [--tolerances 1e-5,1e-6] [--no-closed-loop]

- Derivative cost: a small C program (derivative_harness.c) loads the FMI 2 binary, instantiates
  it for Model Exchange and times fmi2GetDerivatives alone and with fmi2SetTime and
  fmi2SetContinuousStates before it (best of 5).
- 60 s wall time: BoomPlant open loop, fed the rough track's mount motion (co-simulated Track and
  Tractor at 1 ms), through fmpy.simulate_fmu as co-simulation (1 ms) and as Model Exchange with
  CVode at each tolerance.
- Agreement over 20 s: rods and tips as RMS of the difference over the RMS, against the
  co-simulation converged in its sub-step (solver_step 5 us), for the default co-simulation
  (0.2 ms sub-steps), 20 us sub-steps and Model Exchange at each tolerance; the slip phases
  (rod faster than 1 mm/s) as intersection over union. Tractor too.
- Closed loop over 20 s: BoomPlant and BoomController as Model Exchange in the test host
  (tests/me_host.py: CVode, the controller at its time events) against our master at 1 ms.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import fmpy
import numpy as np

from sprayboom.cosim.master import simulate_system
from sprayboom.fmubuild.build import build_all
from sprayboom.models.mount_replay import replay_system
from sprayboom.models.suspension import boom_suspension

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))  # the test host of the closed loop
from c_harness import prepare  # noqa: E402  (benchmarks/c_harness.py, beside this script)
from tests.me_host import MOUNT, relative_error, run_closed_loop, table  # noqa: E402

WHEELS = ("z_fl", "z_fr", "z_rl", "z_rr")
RODS_TIPS = ("rod_left", "rod_right", "tip_left", "tip_right")


def derivative_cost_us(fmu: Path, work: Path, n_calls: int = 200_000, repeats: int = 5) -> tuple[float, float]:
    md, unzipped, harness, library = prepare(fmu, work, "derivative_harness")
    runs = []
    for _ in range(repeats):
        out = subprocess.run([str(harness), str(library), md.guid, (unzipped / "resources").as_uri(),
                              str(md.numberOfContinuousStates), str(n_calls)], capture_output=True, text=True,
                             check=True)
        _, get_only, full, _ = out.stdout.split()
        runs.append((float(get_only), float(full)))
    return min(r[0] for r in runs), min(r[1] for r in runs)  # least disturbed by the machine's other jobs


def recorded_inputs(fmu_dir: Path, stop: float) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    names = [f"Track.{w}" for w in WHEELS] + [f"Tractor.{m}" for m in MOUNT]
    rec = simulate_system(boom_suspension(fmu_dir, 2), stop, 1e-3, parameters={"BoomController.enabled": False},
                          outputs=names, progress=False)
    return rec["time"], {n.split(".")[1]: rec[n] for n in names}


def slip_overlap(time, a, b) -> float:
    slip_a = np.abs(np.gradient(a, time)) >= 1e-3
    slip_b = np.abs(np.gradient(b, time)) >= 1e-3
    return float((slip_a & slip_b).sum() / max(1, (slip_a | slip_b).sum()))


def agreement(path: str, inputs: np.ndarray, stop: float, tolerances) -> None:
    def cs(step):
        return fmpy.simulate_fmu(path, stop_time=stop, output_interval=1e-3, fmi_type="CoSimulation", input=inputs,
                                 output=list(RODS_TIPS), start_values={"solver_step": step})
    ref = cs(5e-6)
    t = ref["time"]
    runs = [("co-simulation, default 0.2 ms sub-steps", cs(2e-4), None),
            ("co-simulation, 20 us sub-steps", cs(2e-5), None)]
    for rtol in tolerances:
        start = time.perf_counter()
        me = fmpy.simulate_fmu(path, stop_time=stop, output_interval=1e-3 if rtol >= 1e-6 else 2.5e-4,
                               fmi_type="ModelExchange", solver="CVode", relative_tolerance=rtol, input=inputs,
                               output=list(RODS_TIPS))
        runs.append((f"Model Exchange, CVode rtol {rtol:g}", me, time.perf_counter() - start))
    print(f"BoomPlant, {stop:g} s of the rough track's mount motion, open loop, against co-simulation with 5 us "
          "sub-steps (RMS of the difference / RMS; slip phases: intersection over union):")
    for label, run, wall in runs:
        errors = ", ".join(f"{n} {100 * relative_error(ref[n], t, run['time'], run[n]):.2f} %" for n in RODS_TIPS)
        slips = ", ".join(f"{slip_overlap(t, ref[n], np.interp(t, run['time'], run[n])):.3f}"
                          for n in ("rod_left", "rod_right"))
        print(f"  {label}: {errors}; slip phases {slips}" + (f" ({wall:.0f} s wall)" if wall else ""))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--fmu-dir", type=Path, help="built FMUs (fmi2/, fmi3/); default: build them")
    parser.add_argument("--tolerances", default="1e-5,1e-6", help="CVode relative tolerances (1e-7 takes ~10 min)")
    parser.add_argument("--no-closed-loop", action="store_true")
    args = parser.parse_args()
    tolerances = [float(x) for x in args.tolerances.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        fmu_dir = args.fmu_dir
        if fmu_dir is None:
            fmu_dir = work / "fmus"
            build_all(fmu_dir)
        plant = fmu_dir / "fmi2" / "BoomPlant.fmu"
        get_only, full = derivative_cost_us(plant, work)
        print(f"BoomPlant derivative evaluation (28 states, C harness): {get_only:.3f} us per fmi2GetDerivatives, "
              f"{full:.3f} us with fmi2SetTime and fmi2SetContinuousStates before it")

        time_60, signals_60 = recorded_inputs(fmu_dir, 60.0)
        mount_60 = table(MOUNT, time_60, signals_60)
        start = time.perf_counter()
        fmpy.simulate_fmu(str(plant), stop_time=60.0, output_interval=1e-3, fmi_type="CoSimulation", input=mount_60,
                          output=list(RODS_TIPS))
        cs_wall = time.perf_counter() - start
        print(f"60 s open loop on the rough track through fmpy.simulate_fmu: co-simulation at 1 ms {cs_wall:.1f} s wall")
        for rtol in tolerances:
            start = time.perf_counter()
            fmpy.simulate_fmu(str(plant), stop_time=60.0, output_interval=1e-3 if rtol >= 1e-6 else 2.5e-4,
                              fmi_type="ModelExchange", solver="CVode", relative_tolerance=rtol, input=mount_60,
                              output=list(RODS_TIPS))
            wall = time.perf_counter() - start
            print(f"  Model Exchange, CVode rtol {rtol:g}: {wall:.1f} s wall ({wall / cs_wall:.1f}x co-simulation)")

        keep = time_60 <= 20.0 + 1e-9
        agreement(str(plant), table(MOUNT, time_60[keep], {n: signals_60[n][keep] for n in MOUNT}), 20.0,
                  tolerances)

        tractor = str(fmu_dir / "fmi2" / "Tractor.fmu")
        wheels = table(WHEELS, time_60[keep], {n: signals_60[n][keep] for n in WHEELS})
        cs = fmpy.simulate_fmu(tractor, stop_time=20.0, output_interval=1e-3, fmi_type="CoSimulation", input=wheels,
                               output=list(MOUNT))
        me = fmpy.simulate_fmu(tractor, stop_time=20.0, output_interval=1e-3, fmi_type="ModelExchange",
                               solver="CVode", relative_tolerance=1e-6, input=wheels, output=list(MOUNT))
        print("Tractor, 20 s of the rough track, Model Exchange (rtol 1e-6) against co-simulation at 1 ms: " +
              ", ".join(f"{n} {100 * relative_error(cs[n], cs['time'], me['time'], me[n]):.2f} %" for n in MOUNT))

        if not args.no_closed_loop:
            mount = {n: signals_60[n] for n in MOUNT}
            ref = simulate_system(replay_system(boom_suspension(fmu_dir, 2)), 20.0, 1e-3,
                                  inputs={"time": time_60, **{f"BoomPlant.{n}": v for n, v in mount.items()}},
                                  parameters={"BoomController.enabled": True},
                                  outputs=["BoomPlant.tip_left", "BoomPlant.tip_right"], progress=False)
            start = time.perf_counter()
            run = run_closed_loop(plant, fmu_dir / "fmi2" / "BoomController.fmu", time_60, mount, 20.0)
            wall = time.perf_counter() - start
            errors = ", ".join(f"{n} {100 * relative_error(ref[f'BoomPlant.{n}'], ref['time'], run.time, run.values[n]):.2f} %"
                               for n in ("tip_left", "tip_right"))
            print(f"Closed loop, 20 s, BoomPlant and BoomController as Model Exchange (test host, CVode rtol 1e-6) "
                  f"against our master at 1 ms: {errors} ({run.state_events} state events, {run.time_events} time "
                  f"events, {wall:.0f} s wall)")


if __name__ == "__main__":
    main()
