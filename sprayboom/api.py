"""The Python API: one function per task, each what a ``sprayboom`` command does, for scripts.

    import sprayboom

    paths = sprayboom.build_fmus("fmus")                         # the FMUs and BoomSuspension.ssp
    result = sprayboom.simulate("fmus/fmi3/BoomSuspension.ssp", stop_time_s=20.0)
    print(sprayboom.dose(result, speed_m_s=1.3889).metrics.cv_longitudinal)

Every function is importable from :mod:`sprayboom` itself; the heavy modules (numpy, fmpy, dask,
python-control) are imported when a function is called, so ``import sprayboom`` costs nothing.
A mistake in what is given raises a :class:`~sprayboom.common.errors.SprayboomError` subclass
naming the file, variable or value, as the command line reports it.

=====================  ==========================================  ======================
function               does                                        command
=====================  ==========================================  ======================
:func:`build_fmus`     the four FMUs (FMI 2 and 3), system files   ``sprayboom build``
:func:`simulate`       a co-simulation of a system or SSP file     ``sprayboom simulate``
:func:`identify`       the paper's identification on a plant FMU   ``sprayboom identify``
:func:`design`         the H-infinity design, gates (a) and (b)    (inside ``run``)
:func:`run_campaign`   many closed-loop runs on dask               ``sprayboom campaign``
:func:`dose`           the spray deposit of a result and its CV    ``sprayboom dose``
:func:`run`            the main job: build to validation           ``sprayboom run``
=====================  ==========================================  ======================
"""

from __future__ import annotations

from dataclasses import fields, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping, Sequence

from sprayboom.common.errors import InputError

if TYPE_CHECKING:  # for the signatures only; imported where they are used
    import numpy as np

    from sprayboom.controller.design import SuspensionController
    from sprayboom.cosim.results import StreamedResult
    from sprayboom.cosim.system import System
    from sprayboom.identification.identify import Identification
    from sprayboom.studies.campaign import CampaignSpec, CampaignTable
    from sprayboom.studies.dose import DoseAnalysis

__all__ = ["build_fmus", "simulate", "identify", "design", "run_campaign", "dose", "run"]


def _with_overrides(settings: Any, overrides: Mapping[str, Any], what: str) -> Any:
    """``settings`` with the named fields replaced; InputError naming an unknown field."""
    names = {f.name for f in fields(settings)}
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise InputError(f"{what} has no setting {', '.join(map(repr, unknown))} (settings: {', '.join(sorted(names))})")
    return replace(settings, **overrides)


def build_fmus(out_dir: str | Path, *, fmi_versions: Sequence[int] = (2, 3), controller_design: str | Path | None = None,
               platforms: Sequence[str] | None = None) -> list[Path]:
    """Build every FMU of the project and the system file of each FMI version.

    Parameters
    ----------
    out_dir : folder that receives ``fmi2/`` and ``fmi3/``
    fmi_versions : 2, 3 or both
    controller_design : a design file (JSON, as :func:`design` writes) for BoomController;
        default: the committed design that ships
    platforms : the binaries to build, of ``x86_64-linux``, ``x86_64-windows``, ``aarch64-linux``,
        ...; default: this machine's and every other whose cross compiler is installed

    Returns
    -------
    the paths written: ``out_dir/fmi<v>/<Model>.fmu`` for the four models, then
    ``out_dir/fmi<v>/BoomSuspension.ssp``

    Raises
    ------
    BuildError
        without a C compiler (the message says how to install one), for a platform that cannot be
        built here, or a design file that does not fit
    """
    from sprayboom.fmubuild.build import build_all, design_file_models
    from sprayboom.fmubuild.platforms import resolve_platforms
    from sprayboom.models.suspension import write_system_files

    chosen, _ = resolve_platforms(platforms)
    designs = {m: controller_design for m in design_file_models()} if controller_design is not None else None
    paths = build_all(out_dir, tuple(fmi_versions), designs, platforms=chosen)
    return paths + write_system_files(out_dir, tuple(fmi_versions))


def simulate(system: str | Path | System, stop_time_s: float | None = None, step_size_s: float | None = None, *,
             parameters: Mapping[str, Any] | None = None, inputs: Any = None, outputs: Sequence[str] | None = None,
             output_interval_s: float | None = None, output: str | Path | None = None,
             scheme: str = "gauss-seidel", allow_outside_sources: bool = False,
             progress: bool | None = False) -> np.ndarray | StreamedResult:
    """Co-simulate a system at a fixed communication step (our master, on fmpy's FMI calls).

    Parameters
    ----------
    system : an SSP archive (``.ssp``), a folder holding ``SystemStructure.ssd`` or an ``.ssd``
        file; or a :class:`~sprayboom.cosim.system.System` (e.g.
        :func:`sprayboom.models.suspension.boom_suspension`)
    stop_time_s, step_size_s : stop time and communication step [s]; default: the system's
    parameters : ``"Component.variable"`` -> value, over the system's own (typed by the
        variable: ``True``, ``3``, ``"smooth"`` or their text)
    inputs : external inputs of free inputs: a structured array whose first field is the time
        [s] (fmpy's convention), a mapping with a ``"time"`` entry, or a CSV path
    outputs : ``"Component.variable"`` names to record; default: every output
    output_interval_s : recording interval [s], a multiple of the step; default: every step
    output : a CSV file to stream the rows to (memory then stays the same whatever the length)
    scheme : ``"gauss-seidel"`` (components in dependency order) or ``"jacobi"``
    allow_outside_sources : let an SSP file load FMUs from outside its archive or folder
        (loading an FMU runs its native code)
    progress : show a progress bar (None: only on a terminal)

    Returns
    -------
    a numpy structured array with ``time`` [s] and one field per recorded variable, in the
    variables' SI units (as ``fmpy.simulate_fmu``); with ``output``: a
    :class:`~sprayboom.cosim.results.StreamedResult` (path, rows, columns)

    Raises
    ------
    SystemDescriptionError, FMUError, InputError
        naming the file, component or variable
    """
    from sprayboom.cosim.master import simulate_system
    from sprayboom.cosim.ssp import read_ssp

    if isinstance(system, (str, Path)):
        system = read_ssp(system, allow_outside=allow_outside_sources)
    return simulate_system(system, stop_time_s, step_size_s, parameters=parameters, inputs=inputs, outputs=outputs,
                           output_interval=output_interval_s, output=output, scheme=scheme, progress=progress)


def identify(plant_fmu: str | Path, *, parameters: Mapping[str, Any] | None = None, out_dir: str | Path | None = None,
             progress: bool | None = False, **settings: Any) -> Identification:
    """Identify the plant FMU as the paper's section 3 does (it is treated as the lab rig).

    Four periodic excitations in common and differential mode, the errors-in-variables FRFs,
    the decoupling and a rational fit per channel, the order chosen by MDL.

    Parameters
    ----------
    plant_fmu : ``BoomPlant.fmu`` (FMI 2 or 3), e.g. from :func:`build_fmus`
    parameters : plant parameter name -> value, the rig the pipeline runs on (e.g.
        ``{"F_coulomb": 300.0}`` [N])
    out_dir : also write ``identified_model.json``, ``identification.png`` (Fig. 2) and
        ``identification.md`` here
    progress : progress bar of the experiments (None: only on a terminal)
    **settings : fields of :class:`~sprayboom.identification.identify.IdentificationSettings`
        to change, e.g. ``period_s=10.0`` [s], ``n_periods=4``, ``rms_m=0.015`` [m],
        ``band_hz=(0.1, 10.0)``, ``workers=2`` (default: the paper's experiments, about 15 s on
        two cores)

    Returns
    -------
    :class:`~sprayboom.identification.identify.Identification`: ``.translation`` and
    ``.rotation`` channels (the four FRF_EV and FRF_EVa, the chosen rational fit ``.fit``
    from setpoint [m] to acceleration [m/s^2]: ``.numerator``, ``.denominator`` in s [rad/s],
    ``.poles``, ``.fit_error``, ``.to_statespace()``), the decoupling, the settings

    Raises
    ------
    ModelError, IdentificationError, InputError
        for a parameter, a setting or an FMU that does not fit
    """
    from sprayboom.identification.identify import IdentificationSettings, identify as identify_plant

    chosen = _with_overrides(IdentificationSettings(), settings, "the identification")
    result = identify_plant(plant_fmu, chosen, parameters, progress=progress)
    if out_dir is not None:
        from sprayboom.reporting.files import output_folder
        from sprayboom.reporting.identification import write_identification

        write_identification(result, output_folder(out_dir))
    return result


def design(identification: Identification, *, out_dir: str | Path | None = None,
           **settings: Any) -> SuspensionController:
    """Design the suspension controller from an identification (the paper's section 4).

    Per channel the mixed-sensitivity H-infinity controller ``min ||[W S; beta T]||_inf`` with
    beta from the iteration over gate (a), the paper's robustness check against the four
    measured FRFs, and gate (b), the margins; assembled as ``K = V diag(k_t, k_r) U^T`` and
    discretised by Tustin. Gate (c), the nonlinear Monte Carlo, is :func:`run`'s.

    Parameters
    ----------
    identification : what :func:`identify` returns
    out_dir : also write ``design.json`` (the design file :func:`build_fmus` takes as
        ``controller_design``), ``design.md``, ``robustness_*.png`` (Fig. 4) and
        ``sensitivity.png`` here
    **settings : fields of :class:`~sprayboom.controller.design.DesignSettings` to change, e.g.
        ``band_hz=(0.3, 4.0)`` [Hz], ``depth=0.2``, ``Ts=1e-3`` [s]

    Returns
    -------
    :class:`~sprayboom.controller.design.SuspensionController`: ``.translation``,
    ``.rotation`` (model, beta iteration, controller), ``.controller`` (discrete, ``Ts``),
    ``.loop_check`` (the sampled closed loop on the identified model), ``.design_file``

    Raises
    ------
    SynthesisError, RobustnessError
        when no verified controller or no beta passes the gates
    """
    from sprayboom.controller.design import DesignSettings, design_controller

    controller = design_controller(identification, _with_overrides(DesignSettings(), settings, "the design"))
    if out_dir is not None:
        from sprayboom.fmubuild.design_file import write_design_file
        from sprayboom.reporting.design import write_design_report
        from sprayboom.reporting.files import output_folder

        folder = output_folder(out_dir)
        write_design_file(folder / "design.json", controller.design_file)
        write_design_report(controller, folder)
    return controller


def run_campaign(spec: str | Path | CampaignSpec, out_dir: str | Path | None = None, *, workers: int | None = None,
                 scheduler: str | None = None, resume: bool = False, progress: bool | None = False) -> CampaignTable:
    """Run a campaign: each sample's closed loop with the controller off and on, on dask.

    Parameters
    ----------
    spec : a campaign spec, TOML (format: ``sprayboom campaign --help``) or a
        :class:`~sprayboom.studies.campaign_spec.CampaignSpec`
    out_dir : write ``campaign.csv`` (row by row as samples finish), ``campaign.md``,
        ``campaign.png`` (and ``campaign.parquet`` with pyarrow) here; None: in memory only
    workers : processes of a local dask cluster (default: the CPU count); 1 runs in this
        process. Every sample has its own seed: the rows are the same however they run
    scheduler : the address of a running dask scheduler (``tcp://host:port``) instead
    resume : keep the rows of ``out_dir/campaign.csv`` of this same campaign, run the rest
    progress : progress bar (None: only on a terminal)

    Returns
    -------
    :class:`~sprayboom.studies.campaign.CampaignTable`: ``.rows`` (tip RMS off and on [m],
    ``reduction``, ``stable``, ...), ``.quantiles()``, ``.stable_count``

    Raises
    ------
    CampaignSpecError, CampaignFileError, ClusterError, InputError
        for a wrong spec, a folder it cannot resume from, a scheduler it cannot reach
    """
    from sprayboom.cosim.cluster import cluster_client
    from sprayboom.studies.campaign import read_campaign_spec, run_campaign as run_samples

    if scheduler is not None and workers is not None:
        raise InputError("give a scheduler (an existing cluster) or workers (a local one), not both")
    if isinstance(spec, (str, Path)):
        spec = read_campaign_spec(spec)
    folder = None
    if out_dir is not None:
        from sprayboom.reporting.files import output_folder

        folder = output_folder(out_dir)
    with cluster_client(scheduler, workers) as client:
        table = run_samples(spec, client, workers=1, out_dir=folder, resume=resume, progress=progress)
    if folder is not None:
        from sprayboom.reporting.campaign import write_campaign

        write_campaign(table, folder)
    return table


def dose(result: str | Path | np.ndarray, speed_m_s: float, *, nozzle_spacing_m: float = 0.5, height_m: float = 0.5,
         fan_angle_deg: float = 110.0, settle_s: float | None = None,
         out_dir: str | Path | None = None) -> DoseAnalysis:
    """The spray deposit on the ground of a run and how uniform it is.

    Parameters
    ----------
    result : a result of :func:`simulate` (structured array) or its CSV file; it needs
        ``time``, ``BoomPlant.x_frame``, ``BoomPlant.psi_frame``, ``BoomPlant.tip_left`` and
        ``BoomPlant.tip_right`` (recorded by default)
    speed_m_s : forward speed of the run [m/s] (the rough track: 5 km/h = 1.3889 m/s)
    nozzle_spacing_m : [m]
    height_m : nozzle height above the target [m]
    fan_angle_deg : flat fan angle [deg]
    settle_s : start of the record left out [s] (default: the validation's settling time)
    out_dir : also write ``dose.json`` and ``dose.png`` here

    Returns
    -------
    :class:`~sprayboom.studies.dose.DoseAnalysis`: ``.metrics.cv_longitudinal`` (the
    agronomic figure, a fraction), ``.metrics.min_ratio`` and ``.max_ratio`` (dose over the
    intended one), ``.deposit`` (the ground grid [l/m^2])

    Raises
    ------
    DoseError
        for a missing column or file, a speed that does not fit the run, a setting out of range
    """
    from sprayboom.studies.dose import DoseSettings, analyse_dose, read_result

    settings = DoseSettings(nozzle_spacing_m=nozzle_spacing_m, height_m=height_m, fan_angle_deg=fan_angle_deg,
                            **({"settle_s": settle_s} if settle_s is not None else {}))
    source = "result"
    if isinstance(result, (str, Path)):
        source, result = str(result), read_result(result)
    analysis = analyse_dose(result, speed_m_s, settings, source=source)
    if out_dir is not None:
        from sprayboom.reporting.dose import write_dose
        from sprayboom.reporting.files import output_folder

        write_dose(analysis, output_folder(out_dir))
    return analysis


def run(out_dir: str | Path, *, duration_s: float = 60.0, variants: bool = True, workers: int | None = None,
        quiet: bool = False) -> dict[str, Any]:
    """The main job: build, identify, design through the three gates, validate, report.

    Parameters
    ----------
    out_dir : the results folder (``summary.md``, ``design.json``, ``fmus/``, figures; see the
        README's table)
    duration_s : length of each validation run [s]
    variants : also validate on the eight plant variants
    workers : local dask worker processes (default: the CPU count)
    quiet : no progress on stderr

    Returns
    -------
    the summary, as written to ``out_dir/summary.json``
    """
    from sprayboom.common.progress import Progress
    from sprayboom.main_job import run_main_job

    return run_main_job(out_dir, duration_s=duration_s, variants=variants, progress=Progress(quiet=quiet),
                        workers=workers)
