"""``sprayboom``: the command line.

    sprayboom run --out DIR                      the main job
    sprayboom identify --out DIR [--fmu BoomPlant.fmu] [--set parameter=value ...]
    sprayboom tradeoff --out DIR [--betas 0.5,1,2 ...]   robustness vs tip reduction
    sprayboom simulate SYSTEM.ssp --stop-time T --step-size H --output result.csv
                      [--set Component.variable=value ...] [--input file.csv]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from cosim.component import FMUError
from cosim.master import SCHEMES, simulate_system, write_result_csv
from cosim.ssp import read_ssp
from cosim.system import SystemDescriptionError


def _value(text: str) -> Any:
    """A --set value: JSON number/true/false, else the text as a string."""
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def _assignments(items: list[str]) -> dict[str, Any]:
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or "." not in name:
            raise SystemDescriptionError(f"--set {item!r}: expected Component.variable=value")
        out[name.strip()] = _value(value.strip())
    return out


def _plant_assignments(items: list[str]) -> dict[str, Any]:
    """--set values of plant parameters: ``name=value`` (a ``BoomPlant.`` prefix is allowed)."""
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise SystemDescriptionError(f"--set {item!r}: expected parameter=value")
        out[name.strip().split(".", 1)[-1]] = _value(value.strip())
    return out


def _beta_list(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--betas {text!r}: expected numbers separated by commas") from None
    if not values or any(not v > 0 for v in values):
        raise argparse.ArgumentTypeError(f"--betas {text!r}: every beta must be > 0")
    return values


def simulate_command(args: argparse.Namespace) -> int:
    system = read_ssp(args.system)
    parameters = _assignments(args.set or [])
    stop = args.stop_time if args.stop_time is not None else system.stop_time
    step = args.step_size if args.step_size is not None else system.step_size
    print(f"simulating {args.system} (system {system.name!r}: {', '.join(c.name for c in system.components)}), "
          f"{len(system.connections)} connections, {args.scheme}, step {step} s, until {stop} s")
    for name, value in parameters.items():
        print(f"  set {name} = {value!r}")
    if args.input:
        print(f"  inputs from {args.input}")
    start = time.perf_counter()
    result = simulate_system(system, stop, step, scheme=args.scheme, output_interval=args.output_interval,
                             inputs=args.input, parameters=parameters, outputs=args.record or None,
                             progress=None)
    wall = time.perf_counter() - start
    write_result_csv(args.output, result)
    print(f"wrote {args.output}: {len(result)} rows x {len(result.dtype.names)} columns "
          f"({wall:.1f} s wall, {(stop or 0) / wall:.0f}x real time)")
    return 0


def identify_command(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from controller.identify import IdentificationSettings, identify, summary_table, write_identification
    from fmubuild.build import build_model

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fmu = args.fmu or build_model("BoomPlant", out / "fmus", (2,))[0]
    settings = IdentificationSettings()
    overrides = {k: v for k, v in (("period_s", args.period_s), ("n_periods", args.periods), ("rms_m", args.rms_m),
                                   ("workers", args.workers)) if v is not None}
    if args.band:
        overrides["band_hz"] = tuple(args.band)
    settings = replace(settings, **overrides)
    parameters = _plant_assignments(args.set or [])
    print(f"identifying {fmu}: 4 excitations x 2 modes, {settings.n_periods} + {settings.n_extra_periods} periods "
          f"of {settings.period_s:g} s at {settings.fs_hz:g} Hz, band {settings.band_hz[0]:g}-{settings.band_hz[1]:g} Hz, "
          f"{settings.rms_m * 1e3:g} mm RMS")
    ident = identify(fmu, settings, parameters, progress=None)
    paths = write_identification(ident, out)
    print(summary_table(ident))
    print(f"wrote {', '.join(str(p) for p in paths)} ({ident.wall_s:.1f} s)")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="sprayboom", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True)
    run = commands.add_parser("run", help="the main job: build, identify, design, validate, write results")
    run.add_argument("--out", type=Path, required=True, help="output folder")
    run.add_argument("--duration", type=float, default=60.0, help="length of each validation run [s]")
    run.add_argument("--no-variants", action="store_true", help="skip the plant variants")
    sim = commands.add_parser("simulate", help="co-simulate an SSP system file")
    sim.add_argument("system", type=Path, help="SSP archive (.ssp), folder or .ssd file")
    sim.add_argument("--stop-time", type=float, help="[s] (default: the system's DefaultExperiment)")
    sim.add_argument("--step-size", type=float, help="communication step [s] (default: the system's)")
    sim.add_argument("--output", type=Path, required=True, help="result CSV")
    sim.add_argument("--output-interval", type=float, help="recording interval [s], a multiple of the step")
    sim.add_argument("--set", action="append", metavar="Component.variable=value", help="parameter value")
    sim.add_argument("--input", type=Path, help="CSV of external inputs: time, then Component.variable columns")
    sim.add_argument("--record", action="append", metavar="Component.variable",
                     help="variable to record (repeatable; default: all outputs)")
    sim.add_argument("--scheme", choices=SCHEMES, default="gauss-seidel")
    ident = commands.add_parser("identify", help="identify the plant FMU (paper section 3)")
    ident.add_argument("--out", type=Path, required=True, help="output folder")
    ident.add_argument("--fmu", type=Path, help="BoomPlant.fmu (default: build one into OUT/fmus)")
    ident.add_argument("--set", action="append", metavar="parameter=value", help="plant parameter value")
    ident.add_argument("--period-s", type=float, help="excitation period [s]")
    ident.add_argument("--periods", type=int, help="steady periods used")
    ident.add_argument("--rms-m", type=float, help="excitation RMS [m]")
    ident.add_argument("--band", type=float, nargs=2, metavar=("F_MIN", "F_MAX"), help="excited band [Hz]")
    ident.add_argument("--workers", type=int, help="parallel processes")
    trade = commands.add_parser("tradeoff", help="designs at fixed betas against the beta iteration, "
                                                 "validated on the nonlinear plant")
    trade.add_argument("--out", type=Path, required=True, help="output folder")
    trade.add_argument("--betas", type=_beta_list, help="comma-separated fixed betas (default: "
                                                        "0.5,0.7,1,1.4,2,2.8,4)")
    trade.add_argument("--duration", type=float, default=60.0, help="length of each validation run [s]")
    trade.add_argument("--no-variants", action="store_true", help="skip the plant variants")
    args = parser.parse_args(argv)
    try:
        if args.command == "run":
            from sprayboom.main_job import run_main_job

            run_main_job(args.out, duration_s=args.duration, variants=not args.no_variants)
            print(f"results in {args.out}: summary.md, summary.json, design.json, figures, fmus/")
            return 0
        if args.command == "identify":
            return identify_command(args)
        if args.command == "tradeoff":
            from sprayboom.tradeoff import DEFAULT_BETAS, beta_tradeoff

            beta_tradeoff(args.out, args.betas or DEFAULT_BETAS, duration_s=args.duration,
                          variants=not args.no_variants)
            print(f"results in {args.out}: tradeoff.md, tradeoff.json, tradeoff.png")
            return 0
        return simulate_command(args)
    except (SystemDescriptionError, FMUError, FileNotFoundError, ValueError) as exc:
        print(f"sprayboom: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
