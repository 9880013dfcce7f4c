"""Campaign scaling on dask: 64 samples of 60 s (controller off and on) with 1 and 2 workers.

    python benchmarks/campaign_scaling.py [--samples 64] [--duration 60]

Targets on this 2-core machine: at least 1.7x from 1 to 2 workers, and a per-task overhead of
dask under 5 % of the bare simulation.

* The bare simulation is the same campaign on the serial path (``workers=1``: the same
  ``run_sample`` calls in this process, no dask), so its wall time is the work itself.
* The overhead is that of a LocalCluster of 1 worker over it, (T_1 - T_serial) / T_serial: task
  submission, shipping the FMUs' bytes with every task, results coming back, scheduling gaps.
  It is also given per task against the tasks' own wall times (the rows' ``wall_s``).
* Each cluster is started and warmed up (2 short samples: the worker imports the project,
  loads the stepping kernel and writes the FMUs into its cache, once per worker) before the
  timed campaigns; that one-off cost is printed apart. With ``--repeats`` the three runs are
  interleaved round by round and the figures come from the best and the median round.
* The rows of the three runs must be equal bit for bit (``wall_s`` aside).
* The machine is shared: the CPU seconds the runs used (this process on the serial path, the
  worker processes on the clusters), per second of wall time, and the load average are printed
  beside the times, so that a scaling held down by other users' processes shows as such (two
  workers with two free cores use close to 2 CPU s per s).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from dataclasses import replace

from sprayboom.cosim.cluster import cluster_client
from sprayboom.studies.campaign import CampaignSpec, build_campaign_fmus, run_campaign


def spec(samples: int, duration_s: float) -> CampaignSpec:
    """A tolerance box like the Monte Carlo gate's: friction, arm stiffness, speed, five tracks."""
    return CampaignSpec(samples=samples, seed=2026, duration_s=duration_s,
                        tracks=("rough", "smooth", "ISO-B", "ISO-C", "ISO-D"),
                        ranges={"BoomPlant.F_coulomb": [100.0, 400.0], "BoomPlant.EI_arm": [18102.6, 27154.0],
                                "speed": [0.83, 2.78]})


def _same(a, b) -> bool:
    return all(repr(x[k]) == repr(y[k]) for x, y in zip(a, b) for k in x if k != "wall_s") and len(a) == len(b)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--samples", type=int, default=64)
    parser.add_argument("--duration", type=float, default=60.0, help="[s] per run")
    parser.add_argument("--repeats", type=int, default=1, help="rounds of the three runs, interleaved; the "
                                                               "figures then come from the best and the median")
    args = parser.parse_args()
    campaign = spec(args.samples, args.duration)
    warm_up = replace(campaign, samples=2, duration_s=20.0)
    fmus = build_campaign_fmus()
    n = campaign.samples
    print(f"{n} samples of {args.duration:g} s, controller off and on ({2 * n} runs, {2 * n * args.duration:.0f} s "
          f"simulated), {os.cpu_count()} cores", flush=True)
    times: dict[int, list[float]] = {0: [], 1: [], 2: []}  # 0: serial, in this process
    tables = {}
    with cluster_client(None, 1, serial_for_one=False) as one, cluster_client(None, 2) as two:
        clients = {1: one, 2: two}
        for workers, client in clients.items():
            start = time.perf_counter()
            run_campaign(warm_up, client, fmus=fmus, progress=False)
            print(f"  {workers}-worker cluster warmed up in {time.perf_counter() - start:.1f} s (not counted)")
        for round_ in range(args.repeats):
            line = []
            for workers in (0, 1, 2):
                load = os.getloadavg()[0]
                cpu = time.process_time() if workers == 0 else sum(clients[workers].run(_cpu_s).values())
                start = time.perf_counter()
                tables[workers] = run_campaign(campaign, clients.get(workers), workers=1, fmus=fmus, progress=False)
                wall = time.perf_counter() - start
                used = (time.process_time() if workers == 0 else sum(clients[workers].run(_cpu_s).values())) - cpu
                times[workers].append(wall)
                name = "serial" if workers == 0 else f"{workers} worker{'s' if workers > 1 else ''}"
                line.append(f"{name} {wall:.1f} s ({used:.1f} CPU s, {used / wall:.2f} per s, load {load:.2f})")
            print(f"  round {round_ + 1}: " + "; ".join(line), flush=True)
    same = _same(tables[0].rows, tables[1].rows) and _same(tables[0].rows, tables[2].rows)
    print(f"  rows equal bit for bit (serial, 1 worker, 2 workers): {'yes' if same else 'NO'}")
    best = {k: min(v) for k, v in times.items()}
    median = {k: statistics.median(v) for k, v in times.items()}
    task_sum = sum(r["wall_s"] for r in tables[1].rows)
    print(f"scaling 1 -> 2 workers: {best[1] / best[2]:.2f}x from the best runs, {median[1] / median[2]:.2f}x from "
          f"the medians (target >= 1.7x)")
    print(f"per-task overhead of dask over the bare simulation: {100 * (best[1] - best[0]) / best[0]:.1f} % from the "
          f"best runs, {100 * (median[1] - median[0]) / median[0]:.1f} % from the medians (target < 5 %); against the "
          f"tasks' own wall times (last round): {1e3 * (times[1][-1] - task_sum) / n:.1f} ms per task of "
          f"{1e3 * task_sum / n:.0f} ms, {100 * (times[1][-1] - task_sum) / task_sum:.1f} %")


def _cpu_s() -> float:
    """CPU seconds of the calling (worker) process so far."""
    times = os.times()
    return times.user + times.system


if __name__ == "__main__":
    main()
