"""``sprayboom``: the command line.

    sprayboom run --out DIR                      the main job
    sprayboom identify --out DIR [--fmu BoomPlant.fmu] [--set parameter=value ...]
    sprayboom tradeoff --out DIR [--betas 0.5,1,2 ...]   robustness vs tip reduction
    sprayboom simulate SYSTEM.ssp --stop-time T --step-size H --output result.csv
                      [--set Component.variable=value ...] [--input file.csv] [--output-interval DT]
                      [--mount-motion recording.csv] [--save-system variant.ssp]
    sprayboom cross-check --out DIR              the eight FMUs in the FMI Cross-Check layout
    sprayboom build --out DIR                    the FMUs and system files (as build_fmu.py)
    sprayboom dose RESULT.csv --speed V --out DIR [--nozzle-spacing 0.5] [--height 0.5] [--angle 110]
                                                 the spray deposit of a simulation result
    sprayboom campaign SPEC.toml --out DIR [--scheduler tcp://host:port] [--workers N] [--resume]
                                                 many closed-loop runs on dask (local or a cluster)

A mistake in what a user gives (a file, a value, a parameter) is shown as one line on stderr
with exit status 1; anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
import time
from pathlib import Path
from typing import Any, Callable

from sprayboom.common.errors import InputError, SprayboomError, one_line
from sprayboom.common.provenance import sprayboom_version
from sprayboom.common.values import parse_value
from sprayboom.cosim.master import ENGINES, SCHEMES, RunStats, simulate_system
from sprayboom.cosim.results import check_output_path
from sprayboom.cosim.ssp import read_ssp
from sprayboom import build_command
from sprayboom.studies.stability import GATE_C_RUN_S, RULE, shortest_judged_run_s

#: the shortest run the stability criterion can judge [s]
SHORTEST_RUN_S = shortest_judged_run_s()


def _assignments(items: list[str]) -> dict[str, str]:
    """--set Component.variable=value items; the values stay text (typed by the variable)."""
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or "." not in name:
            raise InputError(f"--set {item!r}: expected Component.variable=value")
        out[name.strip()] = value.strip()
    return out


def _plant_assignments(items: list[str]) -> dict[str, Any]:
    """--set values of plant parameters: ``name=value`` (a ``BoomPlant.`` prefix is allowed)."""
    from sprayboom.plant.parameters import ParameterError, parameter_variables

    known = parameter_variables()
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        name = name.strip().split(".", 1)[-1]
        if not sep or not name:
            raise InputError(f"--set {item!r}: expected parameter=value")
        if name not in known:
            raise ParameterError(f"--set {item!r}: {name!r} is not a BoomPlant parameter")
        out[name] = parse_value(value.strip(), known[name].type, f"BoomPlant.{name}")
    return out


_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")


def join_negative_numbers(argv: list[str]) -> list[str]:
    """``--step-size -1e-3`` as ``--step-size=-1e-3``: argparse takes a token that starts with a
    dash for an option unless it is a plain negative number, so a value like -1e-3 would be
    "expected one argument" instead of a value refused with its reason."""
    out: list[str] = []
    for token in argv:
        if out and _NUMBER.match(token) and out[-1].startswith("--") and "=" not in out[-1]:
            out[-1] = f"{out[-1]}={token}"
        else:
            out.append(token)
    return out


def positive(name: str, unit: str, minimum: float = 0.0, inclusive: bool = False) -> Callable[[str], float]:
    """argparse type: a finite number above ``minimum`` (or at least it, ``inclusive``), refused
    with the reason otherwise."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} {text!r}: expected a number [{unit}]") from None
        if not (math.isfinite(value) and (value >= minimum if inclusive else value > minimum)):
            bound = f"at least {minimum:g}" if inclusive else f"above {minimum:g}"
            raise argparse.ArgumentTypeError(f"{name} {text}: must be a finite number {bound} {unit}")
        return value
    return parse


def _beta_list(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--betas {text!r}: expected numbers separated by commas") from None
    if not values or any(not v > 0 for v in values):
        raise argparse.ArgumentTypeError(f"--betas {text!r}: every beta must be > 0")
    return values


def _system_that_runs(args: argparse.Namespace, system, parameters: dict[str, str]):
    """--mount-motion and --save-system: (the system that runs, the recording or None)."""
    motion = None
    if args.mount_motion:
        from sprayboom.models.mount_replay import read_mount_motion, replay_system

        if args.input:
            raise InputError("--mount-motion and --input cannot be combined: the recording is the run's external input")
        motion = read_mount_motion(args.mount_motion)
        system = replay_system(system)
    if args.save_system:
        from sprayboom.cosim.ssp import write_ssp
        from sprayboom.cosim.variables import describe_fmu

        typed = {}
        for name, text in parameters.items():  # an SSP file holds typed values: type them by their variable
            comp, var = name.split(".", 1)
            variables = describe_fmu(system.component(comp).fmu).variables
            if var not in variables:
                raise InputError(f"--set {name}: component {comp} has no variable {var!r}")
            typed[name] = parse_value(text, variables[var].type, name, items=variables[var].item_values)
        write_ssp(system.with_parameters(typed), check_output_path(args.save_system, "--save-system"))
        print(f"wrote the system that runs to {args.save_system}")
    return system, motion


def simulate_command(args: argparse.Namespace) -> int:
    output = check_output_path(args.output, "--output")
    system = read_ssp(args.system, allow_outside=args.allow_outside_sources)
    parameters = _assignments(args.set or [])
    system, motion = _system_that_runs(args, system, parameters)
    stop = args.stop_time if args.stop_time is not None else system.stop_time
    step = args.step_size if args.step_size is not None else system.step_size
    start_time, stop = motion.window(step, args.stop_time) if motion is not None else (0.0, stop)
    say = (lambda text: None) if args.quiet else print
    say(f"simulating {args.system} (system {system.name!r}: {', '.join(c.name for c in system.components)}), "
        f"{len(system.connections)} connections, {args.scheme}, step {step} s, until {stop} s")
    for name, value in parameters.items():
        say(f"  set {name} = {value}")
    if args.input:
        say(f"  inputs from {args.input}")
    if motion is not None:
        say(f"  mount motion from {motion.describe()}, in place of what drove BoomPlant's mount inputs")
    start = time.perf_counter()
    stats = RunStats()
    # rows are streamed to OUTPUT.part chunk by chunk and renamed at the end: memory stays the
    # same whatever the length of the run, and a failed run leaves no file
    result = simulate_system(system, stop, step, scheme=args.scheme, output_interval=args.output_interval,
                             inputs=args.input if motion is None else motion.inputs(), parameters=parameters,
                             outputs=args.record or None, progress=False if args.quiet else None, output=output,
                             engine=args.engine, stats=stats, start_time=start_time)
    wall = time.perf_counter() - start
    simulated = stats.steps * step
    print(f"wrote {output}: {result.rows} rows x {len(result.columns)} columns ({wall:.1f} s wall, "
          f"{simulated / wall:.0f}x real time; stepping {simulated / max(stats.stepping_s, 1e-9):.0f}x, "
          f"engine {stats.engine})")
    return 0


def cross_check_command(args: argparse.Namespace) -> int:
    from sprayboom.common.tables import markdown_table
    from sprayboom.models.cross_check import check_against_reference, export_cross_check, simulate_from_inputs, validate_export

    start = time.perf_counter()
    exported = export_cross_check(args.out, args.fmu_dir)
    count, problems = validate_export(args.out)
    rows = []
    for e in exported:
        problem = check_against_reference(e.folder, simulate_from_inputs(e.folder))
        rows.append([e.model, f"{e.fmi_version}.0", str(e.folder.relative_to(args.out)),
                     "passed" if problem is None else problem])
    if not args.quiet:
        print(markdown_table(["model", "FMI", "folder", "re-simulated from _in.csv vs _ref.csv"], rows, "llll"))
    print(f"fmpy's cross-check validator (the layout's files, model descriptions and CSVs; it simulates nothing): "
          f"{count} FMUs, {len(problems)} problems"
          + "".join(f"\n  {p}" for p in problems))
    print(f"wrote {args.out / 'fmus'} ({time.perf_counter() - start:.1f} s)")
    return 0 if not problems and all(r[-1] == "passed" for r in rows) else 1


def identify_command(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from sprayboom.common.progress import Progress
    from sprayboom.common.tables import fit_width
    from sprayboom.fmubuild.build import build_model
    from sprayboom.identification.identify import IdentificationSettings, identify
    from sprayboom.reporting.files import output_folder
    from sprayboom.reporting.identification import summary_table, write_identification

    out = output_folder(args.out)
    parameters = _plant_assignments(args.set or [])
    fmu = args.fmu or build_model("BoomPlant", out / "fmus", (2,))[0]
    settings = IdentificationSettings()
    overrides = {k: v for k, v in (("period_s", args.period_s), ("n_periods", args.periods), ("rms_m", args.rms_m),
                                   ("workers", args.workers)) if v is not None}
    if args.band:
        overrides["band_hz"] = tuple(args.band)
    settings = replace(settings, **overrides)
    progress = Progress(quiet=args.quiet)
    with progress.stage("identify") as stage:
        stage.note(f"{fmu}: 4 excitations x 2 modes, {settings.n_periods} + {settings.n_extra_periods} periods "
                   f"of {settings.period_s:g} s at {settings.fs_hz:g} Hz, band {settings.band_hz[0]:g}-"
                   f"{settings.band_hz[1]:g} Hz, {settings.rms_m * 1e3:g} mm RMS")
        ident = identify(fmu, settings, parameters, progress=progress.bars)
        paths = write_identification(ident, out)
        stage.summary = f"wrote {', '.join(p.name for p in paths)} in {out}"
    print(fit_width(summary_table(ident), f"the full table is in {out / 'identification.md'}"))
    return 0


def tradeoff_command(args: argparse.Namespace) -> int:
    from sprayboom.common.progress import Progress
    from sprayboom.reporting.files import output_folder
    from sprayboom.reporting.tradeoff import write_tradeoff
    from sprayboom.studies.tradeoff import DEFAULT_BETAS, beta_tradeoff

    out = output_folder(args.out)
    progress = Progress(quiet=args.quiet)
    with progress.stage("tradeoff") as stage:
        def on_row(r, elapsed):
            progress.say(f"[tradeoff] {r.label}: beta {r.beta[0]:.3g}/{r.beta[1]:.3g}, check {r.verdict[0]}/"
                         f"{r.verdict[1]}, reduction {r.reduction_both_tips:.2f}, stable everywhere: "
                         f"{r.stable_everywhere} ({elapsed:.0f} s)")

        rows = beta_tradeoff(out, args.betas or DEFAULT_BETAS, duration_s=args.duration,
                             variants=not args.no_variants, on_row=on_row, note=stage.note)
        write_tradeoff(rows, out, args.duration, not args.no_variants)
        stage.summary = f"{len(rows)} designs"
    print(f"results in {out}: tradeoff.md, tradeoff.json, tradeoff.png")
    return 0


def dose_command(args: argparse.Namespace) -> int:
    from sprayboom.api import dose
    from sprayboom.reporting.dose import write_dose
    from sprayboom.reporting.files import output_folder

    analysis = dose(args.result, args.speed, nozzle_spacing_m=args.nozzle_spacing, height_m=args.height,
                    fan_angle_deg=args.angle, settle_s=args.settle)
    paths = write_dose(analysis, output_folder(args.out))
    m, d, settings = analysis.metrics, analysis.deposit, analysis.settings
    print(f"dose of {args.result} at {args.speed:g} m/s ({settings.n_nozzles} nozzles every "
          f"{settings.nozzle_spacing_m:g} m, {d.intended_l_ha:.0f} l/ha intended), {m.evaluated_m:.1f} m of track:")
    print(f"  longitudinal CV {100 * m.cv_longitudinal:.2f} % (lanes {100 * min(m.cv_lanes):.2f}-"
          f"{100 * max(m.cv_lanes):.2f} %), overall CV {100 * m.cv_overall:.2f} %, static transverse CV "
          f"{100 * m.cv_transverse_static:.2f} %")
    print(f"  dose {m.min_ratio:.2f}-{m.max_ratio:.2f} x intended; {100 * m.within_10:.1f} % of the area within "
          f"+-10 %, {100 * m.within_20:.1f} % within +-20 %")
    if not d.modal:
        print("  (arm deflection: tip deflection distributed with the first mode shape; no defl columns)")
    print(f"wrote {', '.join(str(p) for p in paths)}")
    return 0


def campaign_command(args: argparse.Namespace) -> int:
    import os

    from sprayboom.cosim.cluster import cluster_client
    from sprayboom.reporting.campaign import write_campaign
    from sprayboom.reporting.files import output_folder
    from sprayboom.studies.campaign import CSV_NAME, read_campaign_spec, run_campaign

    if args.scheduler and args.workers is not None:
        raise InputError("give --scheduler (an existing cluster) or --workers (a local one), not both")
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers {args.workers}: give at least 1")
    spec = read_campaign_spec(args.spec)
    out = output_folder(args.out)
    workers = args.workers or os.cpu_count() or 1
    where = (f"the dask scheduler at {args.scheduler}" if args.scheduler else
             "this process" if workers == 1 else f"a local cluster of {workers} worker processes")
    if not args.quiet:
        print(f"campaign {args.spec}: {spec.samples} samples, {spec.duration_s:g} s runs with the controller off and "
              f"on, on {where}", flush=True)
    try:
        with cluster_client(args.scheduler, workers) as client:
            table = run_campaign(spec, client, workers=1, out_dir=out, resume=args.resume,
                                 progress=False if args.quiet else None)
    except KeyboardInterrupt:
        print(f"sprayboom: the samples done so far are in {out / CSV_NAME}; run again with --resume to finish",
              file=sys.stderr)
        raise
    paths = write_campaign(table, out)
    q = table.quantiles()
    resumed = f" ({table.resumed} taken from the earlier run)" if table.resumed else ""
    print(f"ran {table.ran} samples{resumed} in {table.wall_s:.1f} s: {table.stable_count} of {len(table.rows)} "
          f"stable, {table.failed_count} failed; reduction (both tips) p10 {q['p10']:.2f}, p50 {q['p50']:.2f}, "
          f"p90 {q['p90']:.2f}")
    print(f"wrote {', '.join(str(p) for p in paths)}")
    return 0


def run_command(args: argparse.Namespace) -> int:
    from sprayboom.common.progress import Progress
    from sprayboom.main_job import run_main_job
    from sprayboom.studies.acceptance import MonteCarloSettings

    run_main_job(args.out, duration_s=args.duration, variants=not args.no_variants,
                 monte_carlo=MonteCarloSettings(duration_s=args.monte_carlo_duration),
                 progress=Progress(quiet=args.quiet), workers=args.workers)
    print(f"results in {args.out}: summary.md, summary.json, design.json, figures, fmus/, variants/")
    return 0


def _campaign_help() -> str:
    from sprayboom.studies import campaign_spec

    doc = campaign_spec.__doc__
    return doc[doc.index("The spec (TOML)"):].strip()


def parser() -> argparse.ArgumentParser:
    main_parser = argparse.ArgumentParser(prog="sprayboom", description=__doc__,
                                          formatter_class=argparse.RawDescriptionHelpFormatter)
    main_parser.add_argument("--version", action="version", version=f"sprayboom {sprayboom_version()}")
    quiet = argparse.ArgumentParser(add_help=False)
    quiet.add_argument("--quiet", action="store_true", help="no progress, only the results")
    commands = main_parser.add_subparsers(dest="command", required=True)
    run = commands.add_parser("run", parents=[quiet],
                              help="the main job: build, identify, design, validate, write results")
    run.add_argument("--out", type=Path, required=True, help="output folder")
    run.add_argument("--duration", type=positive("--duration", "s", SHORTEST_RUN_S, inclusive=True), default=60.0,
                     help=f"length of each validation run [s], at least {SHORTEST_RUN_S:g} (default 60)")
    run.add_argument("--no-variants", action="store_true", help="skip the plant variants")
    run.add_argument("--monte-carlo-duration", type=positive("--monte-carlo-duration", "s", SHORTEST_RUN_S,
                                                             inclusive=True),
                     default=GATE_C_RUN_S,
                     help=f"length of each run of gate (c)'s Monte Carlo [s] (default "
                          f"{GATE_C_RUN_S:g}, the decision of 2026-12-21; runs under "
                          f"{RULE.growth_run_s:g} s are too short for the criterion's growth test and are judged "
                          "without it)")
    run.add_argument("--workers", type=int, help="local dask worker processes (default: the CPU count)")
    sim = commands.add_parser("simulate", parents=[quiet], help="co-simulate an SSP system file")
    sim.add_argument("system", type=Path, help="SSP archive (.ssp), folder or .ssd file")
    sim.add_argument("--stop-time", type=positive("--stop-time", "s"),
                     help="[s] (default: the system's DefaultExperiment)")
    sim.add_argument("--step-size", type=positive("--step-size", "s"),
                     help="communication step [s] (default: the system's)")
    sim.add_argument("--output", type=Path, required=True, help="result CSV")
    sim.add_argument("--output-interval", type=positive("--output-interval", "s"),
                     help="recording interval [s], a multiple of the step")
    sim.add_argument("--set", action="append", metavar="Component.variable=value", help="parameter value")
    sim.add_argument("--input", type=Path, help="CSV of external inputs: time, then Component.variable columns")
    sim.add_argument("--record", action="append", metavar="Component.variable",
                     help="variable to record (repeatable; default: all outputs)")
    sim.add_argument("--scheme", choices=SCHEMES, default="gauss-seidel",
                     help="gauss-seidel (default): components step one after another, each taking the "
                          "outputs its predecessors just computed; jacobi: all inputs are set from the "
                          "outputs at the step's start, then all components step")
    sim.add_argument("--engine", choices=ENGINES, default="auto",
                     help="stepping loop: the C kernel, the Python loop, or auto (C, else Python); same results")
    sim.add_argument("--mount-motion", type=Path, metavar="FILE.csv",
                     help="replay a recording of the boom mount's motion in place of the components that drive "
                          "BoomPlant's mount inputs (Track and Tractor): columns time [s], x_mount [m], psi_mount "
                          "[rad], optionally v_mount [m/s] and r_mount [rad/s] (else derived: zero-phase 20 Hz "
                          "Butterworth, central difference); the run starts at the first time and ends at the last")
    sim.add_argument("--save-system", type=Path, metavar="FILE.ssp",
                     help="also write the system that runs (with --mount-motion: the variant without Track and "
                          "Tractor, whose mount inputs are free) as an SSP archive")
    sim.add_argument("--allow-outside-sources", action="store_true",
                     help="let the system file load FMUs (and parameter files) from outside its own folder or "
                          "archive, which runs their native code")
    ident = commands.add_parser("identify", parents=[quiet], help="identify the plant FMU (paper section 3)")
    ident.add_argument("--out", type=Path, required=True, help="output folder")
    ident.add_argument("--fmu", type=Path, help="BoomPlant.fmu (default: build one into OUT/fmus)")
    ident.add_argument("--set", action="append", metavar="parameter=value", help="plant parameter value")
    ident.add_argument("--period-s", type=float, help="excitation period [s]")
    ident.add_argument("--periods", type=int, help="steady periods used")
    ident.add_argument("--rms-m", type=float, help="excitation RMS [m]")
    ident.add_argument("--band", type=float, nargs=2, metavar=("F_MIN", "F_MAX"), help="excited band [Hz]")
    ident.add_argument("--workers", type=int, help="parallel processes")
    trade = commands.add_parser("tradeoff", parents=[quiet], help="designs at fixed betas against the beta "
                                                                  "iteration, validated on the nonlinear plant")
    trade.add_argument("--out", type=Path, required=True, help="output folder")
    trade.add_argument("--betas", type=_beta_list, help="comma-separated fixed betas (default: "
                                                        "0.5,0.7,1,1.4,2,2.8,4)")
    trade.add_argument("--duration", type=positive("--duration", "s", SHORTEST_RUN_S, inclusive=True), default=60.0,
                       help=f"length of each validation run [s], at least {SHORTEST_RUN_S:g} (default 60)")
    trade.add_argument("--no-variants", action="store_true", help="skip the plant variants")
    from sprayboom.studies.dose import help_text

    dose = commands.add_parser("dose", help="the spray deposit of a simulation result and its uniformity",
                               description=help_text())
    dose.add_argument("result", type=Path, metavar="RESULT.csv", help="result of sprayboom simulate")
    dose.add_argument("--speed", type=float, required=True, help="forward speed of the run [m/s] (rough track: "
                                                                 "5 km/h = 1.3889 m/s)")
    dose.add_argument("--out", type=Path, required=True, help="output folder (dose.json, dose.png)")
    dose.add_argument("--nozzle-spacing", type=float, default=0.5, help="[m] (default 0.5)")
    dose.add_argument("--height", type=float, default=0.5, help="nozzle height above the target [m] (default 0.5)")
    dose.add_argument("--angle", type=float, default=110.0, help="flat fan angle [deg] (default 110)")
    dose.add_argument("--settle", type=float, help="start of the record left out [s] (default: the validation's "
                                                   "settling time)")
    camp = commands.add_parser("campaign", parents=[quiet], help="many closed-loop runs (controller off and on) over a declared "
                                                "parameter space, on dask", description=_campaign_help(),
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    camp.add_argument("spec", type=Path, metavar="SPEC.toml", help="the campaign spec")
    camp.add_argument("--out", type=Path, required=True, help="output folder (campaign.csv, .parquet, .md, .png)")
    camp.add_argument("--scheduler", metavar="ADDRESS", help="a running dask scheduler, tcp://host:port (default: a "
                                                             "local cluster)")
    camp.add_argument("--workers", type=int, help="worker processes of the local cluster (default: the number of "
                                                  "cores; 1: run in this process)")
    camp.add_argument("--resume", action="store_true", help="keep the rows already in OUT/campaign.csv (same "
                                                            "campaign) and run only the missing samples")
    build = commands.add_parser("build", help="build the FMUs and the system files (as python build_fmu.py)")
    build_command.add_arguments(build)
    xc = commands.add_parser("cross-check", parents=[quiet], help="write the eight FMUs in the FMI Cross-Check repository layout "
                                                 "with reference results, and check them")
    xc.add_argument("--out", type=Path, required=True, help="repository root: fmus/<2.0|3.0>/cs/linux64/sprayboom/...")
    xc.add_argument("--fmu-dir", type=Path, help="folder with fmi2/ and fmi3/ FMUs of all models (default: build them)")
    return main_parser


def main(argv: list[str] | None = None) -> int:
    cli = parser()
    args = cli.parse_args(join_negative_numbers(list(sys.argv[1:] if argv is None else argv)))
    handlers = {"run": run_command, "identify": identify_command, "tradeoff": tradeoff_command,
                "simulate": simulate_command, "dose": dose_command, "cross-check": cross_check_command,
                "campaign": campaign_command,
                "build": lambda a: build_command.run(a, cli)}
    try:
        return handlers[args.command](args)
    except SprayboomError as exc:
        print(f"sprayboom: error: {one_line(exc)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("sprayboom: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
