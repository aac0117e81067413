"""The one place that builds a run from a scenario.

:func:`prepare` turns a :class:`~mrisim.scenario.Scenario` into the plain
objects of a run (:class:`~mrisim.run.simulation.RunInputs`): phantom,
motion, tracker samples, the :class:`~mrisim.scanner.scanner.Scanner`
(trajectory, signal model, receive chain), reconstructor, coil combiner,
estimators and the hybrid pass's options; :func:`check_scenario` is
everything ``run`` (and ``validate``) rejects; :func:`run_scenario` checks,
prepares and runs (:func:`mrisim.run.simulation.simulate`). It is also the
door to scenario files for the rest of the package (:func:`load_scenario`,
:func:`parse_scenario`, re-exported): nothing else outside the experiment
specs imports :mod:`mrisim.scenario`, and the scanner, physics and recon
modules never see a scenario model.
"""

from __future__ import annotations

import math
import sys
from functools import partial
from pathlib import Path

import numpy as np

from mrisim.errors import MrisimInputError
from mrisim.estimators import Estimator, build_estimator
from mrisim.estimators.registry import label_of, params_model
from mrisim.export.layout import export_problem
from mrisim.geometry.pose import Pose
from mrisim.motion.model import Motion, build_motion, check_reach, replay_gaps
from mrisim.parallel import parallel_map, worker_count
from mrisim.phantom.files import AnyPhantom, load_phantom
from mrisim.phantom.slice_profile import SliceProfile
from mrisim.phantom.tissue import Sequence
from mrisim.recon.coil_combination import CoilCombiner
from mrisim.recon.iterative import NOISY_TIKHONOV
from mrisim.recon.nufft import Reconstructor
from mrisim.run.hybrid import HybridOptions, ReacquireOptions
from mrisim.run.metrics import ScoreMask
from mrisim.run.resources import RunSize, check_resources, run_size
from mrisim.run.simulation import (
    EstimatorEntry,
    GoldStandard,
    Outcome,
    RunInfo,
    RunInputs,
    RunResult,
    gold_standard,
    run_result,
    score_estimator,
    simulate,
    with_noise_floor,
)
from mrisim.scanner.coils import CoilArray, birdcage_array
from mrisim.scanner.receive import ReceiveChain, build_receive_chain
from mrisim.scanner.scanner import Scanner
from mrisim.scanner.slice_physics import MotionFreeSlice, SlicePhysics
from mrisim.scanner.spoke_physics import PlanarPhysics, SpokePhysics
from mrisim.scanner.trajectory import RadialTrajectory
from mrisim.scenario import (
    AcquisitionConfig,
    RetrospectiveConfig,
    Scenario,
    load_scenario,
    parse_scenario,
)
from mrisim.tracker.model import simulate_tracking
from mrisim.tracker.samples import TrackerSample

__all__ = [
    "RunResult",
    "build_estimators",
    "build_physics",
    "check_scenario",
    "hybrid_options",
    "load_scenario",
    "parse_scenario",
    "prepare",
    "run_scenario",
    "run_workers",
    "score_mask",
]


def prepare(scenario: Scenario) -> RunInputs:
    """Build the phantom, scanner, truth, tracker samples, reconstructor and estimators.

    The run's :class:`numpy.random.Generator` is seeded from ``scenario.seed``;
    the motion draws from it first, then the tracker, then the receive chain
    (the noise seed, with noise), then the samples after the scan (with
    reacquisition), so the same seed gives the same numbers.
    """
    rng = np.random.default_rng(scenario.seed)
    acq = scenario.acquisition
    phantom = _load_phantom(scenario)
    trajectory = RadialTrajectory(
        n_spokes=acq.n_spokes,
        n=scenario.image.n,
        fov_mm=scenario.image.fov_mm,
        oversampling=acq.oversampling,
        ordering=acq.ordering,
        tiny_golden_n=acq.tiny_golden_n,
    )
    motion = _build_motion(scenario, rng)
    setup, samples = simulate_tracking(
        motion, scenario.tracker.to_config(acq.tr_ms), scenario.duration_s, rng
    )
    receive = _receive_chain(acq, rng)
    physics = build_physics(scenario, phantom)
    scanner = Scanner.radial(trajectory, physics, tr_ms=acq.tr_ms, receive=receive)
    rot, d = motion.rotations_translations(scanner.spoke_times_s)
    recon = Reconstructor(
        scanner.kx,
        scanner.ky,
        n=scenario.image.n,
        fov_mm=scenario.image.fov_mm,
        method=scenario.recon.method,
        density=scenario.recon.density,
        cg_iterations=scenario.recon.cg_iterations,
        cg_tol=scenario.recon.cg_tolerance,
        tikhonov=_tikhonov(scenario),
    )
    combiner = CoilCombiner.for_receive(
        receive,
        method=scenario.recon.coil_combination,
        n=scenario.image.n,
        fov_mm=scenario.image.fov_mm,
    )
    return RunInputs(
        info=_run_info(scenario),
        phantom=phantom,
        scanner=scanner,
        motion=motion,
        true_rotations=rot,
        true_translations_mm=d,
        setup=setup,
        samples=samples,
        reconstructor=recon,
        combiner=combiner,
        estimators=_estimator_entries(scenario, motion),
        hybrid=hybrid_options(scenario.retrospective),
        extra_samples=_reacquisition_samples(scenario, motion, rng),
        score_mask=score_mask(scenario, phantom),
    )


def _tikhonov(scenario: Scenario) -> float:
    """``recon.tikhonov``, or its default: 0 without thermal noise, NOISY_TIKHONOV with it."""
    if scenario.recon.tikhonov is not None:
        return scenario.recon.tikhonov
    return NOISY_TIKHONOV if scenario.acquisition.has_noise else 0.0


def score_mask(scenario: Scenario, phantom: AnyPhantom) -> ScoreMask:
    """Where the run scores its images (``metrics.mask``; default the phantom's ``score_mask``).

    A phantom with tissue classes (``mni152``) adds each class's pixels of
    the motion-free slab as a region scored apart.

    Raises
    ------
    MrisimInputError
        A mask file that is missing, not a .npy array, or not N x N.
    """
    rule = scenario.metrics.mask or getattr(phantom, "score_mask", "none")
    regions = {}
    if hasattr(phantom, "slice_regions"):
        acq = scenario.acquisition
        regions = phantom.slice_regions(
            scenario.image.n,
            scenario.image.fov_mm,
            phantom.slice_position_mm(acq.slice_position),
            acq.slice_thickness_mm,
        )
    path = scenario.metrics.mask_file(scenario.base_dir)
    if path is None:
        return ScoreMask(rule=rule, regions=regions)
    where = f"{scenario.source or '<scenario>'}: metrics.mask"
    try:
        mask = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise MrisimInputError(f"{where}: cannot read {path} as a .npy array ({exc})") from None
    n = scenario.image.n
    if mask.shape != (n, n):
        raise MrisimInputError(
            f"{where}: {path} has shape {mask.shape}; allowed: the image's ({n}, {n})"
        )
    if not mask.astype(bool).any():
        raise MrisimInputError(f"{where}: {path} masks out every pixel")
    return ScoreMask(rule="file", file_mask=mask.astype(bool), regions=regions)


def _run_info(scenario: Scenario) -> RunInfo:
    acq = scenario.acquisition
    return RunInfo(
        name=scenario.name,
        seed=scenario.seed,
        resolved_yaml=scenario.resolved_yaml(),
        input_files=scenario.input_files(),
        tr_ms=acq.tr_ms,
        snr=acq.snr,
        noise_sigma=acq.noise_sigma,
        ismrmrd=scenario.output.ismrmrd,
        nifti=scenario.output.nifti,
        coil_kspace=scenario.output.coil_kspace,
    )


def _receive_chain(acq: AcquisitionConfig, rng: np.random.Generator) -> ReceiveChain:
    """The receive chain ``acquisition.coils`` and its noise keys ask for."""
    cfg = acq.coils
    coils: CoilArray | None = None
    if cfg is not None and cfg.model != "uniform":
        coils = birdcage_array(
            count=cfg.count,
            radius_mm=cfg.radius_mm,
            fit_radius_mm=cfg.fit_radius_mm,
            harmonics=cfg.harmonics,
            period_mm=cfg.period_mm,
            angle_offset_rad=math.radians(cfg.angle_offset_deg),
        )
    return build_receive_chain(
        coils,
        noise_correlation=0.0 if cfg is None else cfg.noise_correlation,
        has_noise=acq.has_noise,
        noise_pairing=acq.noise_pairing,
        rng=rng,
    )


def hybrid_options(config: RetrospectiveConfig) -> HybridOptions | None:
    """The hybrid pass's options of ``retrospective`` (None when it is not enabled)."""
    if not config.enabled:
        return None
    reacquire = config.reacquire
    return HybridOptions(
        smoother=config.smoother,
        generic_half_window_ms=config.generic_half_window_ms,
        correction=config.correction,
        shrink_chi2=config.shrink_chi2,
        reacquire=None
        if reacquire is None
        else ReacquireOptions(
            threshold_deg=reacquire.threshold_deg,
            threshold_mm=reacquire.threshold_mm,
            max_spokes=reacquire.max_spokes,
        ),
    )


def _estimator_entries(scenario: Scenario, truth: Motion) -> tuple[EstimatorEntry, ...]:
    """The scenario's estimators, in order, each built when the run comes to it."""
    source = scenario.source or "<scenario>"
    # the label with the scenario's folder searched: a plug-in beside it is named by its
    # class's ``name`` whether or not this process has imported it yet (a worker has not)
    return tuple(
        EstimatorEntry(
            label_of(spec.kind, spec.name, search_dir=scenario.base_dir),
            spec.kind,
            partial(
                build_estimator,
                spec,
                truth=truth,
                where=f"{source}: estimators[{i}]",
                search_dir=scenario.base_dir,
            ),
        )
        for i, spec in enumerate(scenario.estimators)
    )


def build_physics(scenario: Scenario, phantom: AnyPhantom) -> SpokePhysics:
    """The scenario's signal model (``acquisition.physics``) for its phantom.

    ``slice`` (the default for a 3D phantom) is :class:`~mrisim.scanner.slice_physics.SlicePhysics`
    with the scenario's slice thickness, position and profile; ``planar`` (the
    default for a 2D phantom) is :class:`~mrisim.scanner.spoke_physics.PlanarPhysics` of the
    2D phantom, or of the motion-free slice of a 3D one. The slice keys are
    not used by planar physics of a 2D phantom.

    Raises
    ------
    MrisimInputError
        Slice physics with a 2D phantom, an unknown named slice, or a slice
        outside the phantom; the message names the file and field.
    """
    source = scenario.source or "<scenario>"
    acq = scenario.acquisition
    is_3d = getattr(phantom, "dimensions", 2) == 3
    kind = acq.physics or ("slice" if is_3d else "planar")
    if not is_3d:
        if kind == "slice":
            raise MrisimInputError(
                f"{source}: acquisition.physics: slice physics needs a 3D phantom, and "
                f"{phantom.name!r} is 2D; allowed: planar, or a 3D phantom (phantom: acr)"
            )
        return PlanarPhysics(phantom)
    try:
        z0 = phantom.slice_position_mm(acq.slice_position)
    except ValueError as exc:
        raise MrisimInputError(f"{source}: acquisition.slice_position: {exc}") from None
    z_lo, z_hi = phantom.z_range_mm
    if not z_lo < z0 < z_hi:
        raise MrisimInputError(
            f"{source}: acquisition.slice_position: z = {z0:g} mm is outside the phantom "
            f"{phantom.name!r} (z from {z_lo:g} to {z_hi:g} mm)"
        )
    profile = SliceProfile(
        kind=acq.slice_profile,
        thickness_mm=acq.slice_thickness_mm,
        time_bandwidth=acq.slice_time_bandwidth,
    )
    physics = SlicePhysics(phantom, profile, z0)
    return physics if kind == "slice" else PlanarPhysics(MotionFreeSlice(physics))


def _reacquisition_samples(
    scenario: Scenario, motion: Motion, rng: np.random.Generator
) -> list[TrackerSample]:
    """Tracker samples after the last spoke, as long as reacquisition may go on (else none).

    Drawn last from the run's Generator, so that the scan's own motion,
    samples and noise are those of the same scenario without reacquisition.
    """
    reacquire = scenario.retrospective.reacquire
    if reacquire is None:
        return []
    tr_s = scenario.acquisition.tr_ms / 1e3
    longest_s = scenario.duration_s + reacquire.max_spokes * tr_s
    _, samples = simulate_tracking(
        motion, scenario.tracker.to_config(scenario.acquisition.tr_ms), longest_s, rng
    )
    return [s for s in samples if s.t_s > scenario.duration_s + 1e-9]


def _load_phantom(scenario: Scenario) -> AnyPhantom:
    """The scenario's phantom, with the contrast of its sequence where it has tissues.

    Errors name the scenario file and its ``phantom`` key.
    """
    try:
        phantom = load_phantom(scenario.phantom_file())
    except MrisimInputError as exc:
        raise MrisimInputError(f"{scenario.source or '<scenario>'}: phantom: {exc}") from None
    if hasattr(phantom, "with_sequence"):
        acq = scenario.acquisition
        sequence = Sequence(tr_ms=acq.tr_ms, flip_angle_deg=acq.flip_angle_deg, te_ms=acq.te_ms)
        phantom = phantom.with_sequence(sequence)
    return phantom


def build_estimators(scenario: Scenario, truth: Motion) -> dict[str, Estimator]:
    """Instantiate every estimator of the scenario, in order, keyed by label.

    Raises
    ------
    MrisimInputError
        For an unknown estimator or bad constructor keywords, naming the field.
    """
    source = scenario.source or "<scenario>"
    return {
        spec.label: build_estimator(
            spec, truth=truth, where=f"{source}: estimators[{i}]", search_dir=scenario.base_dir
        )
        for i, spec in enumerate(scenario.estimators)
    }


def check_scenario(
    scenario: Scenario,
    *,
    output_dir: Path | None = None,
    ismrmrd: bool = False,
    nifti: bool = False,
) -> None:
    """Everything ``run`` would reject, without simulating; :func:`run_scenario` calls it first.

    ``ismrmrd`` and ``nifti`` (``mrisim run --ismrmrd --nifti``), or the
    scenario's ``output`` keys, add what those exports cannot hold
    (:func:`mrisim.export.layout.export_problem`).

    The memory the run needs (and, given ``output_dir``, the disk space of its
    results) is estimated against what the machine has (:mod:`mrisim.run.resources`).
    The phantom is loaded, the signal model built (slice physics checked) and
    the motion built (trace files read). Estimator
    parameters were validated when the scenario was: an estimator with a
    typed ``Params`` model accepts every valid instance, so only the
    constructors of plain-keyword plug-ins (which may check their keywords
    themselves, with a ValueError or TypeError) are called here; any other
    exception from a constructor is the plug-in's own failure, recorded when
    the run builds it.

    Raises
    ------
    MrisimInputError
        Naming the file and field at fault.
    """
    source = scenario.source or "<scenario>"
    problem = check_resources(_run_size(scenario), where=source, output_dir=output_dir)
    if problem is not None:
        raise MrisimInputError(problem)
    problem = export_problem(
        labels=[spec.label for spec in scenario.estimators],
        n_spokes=scenario.acquisition.n_spokes,
        ismrmrd=ismrmrd or scenario.output.ismrmrd,
        nifti=nifti or scenario.output.nifti,
        where=source,
    )
    if problem is not None:
        raise MrisimInputError(problem)
    phantom = _load_phantom(scenario)
    physics = build_physics(scenario, phantom)
    score_mask(scenario, phantom)
    peak = _centre_signal(scenario, physics)
    _check_signal(scenario, peak)
    _check_noise(scenario, peak)
    _check_windows(scenario)
    motion = _build_motion(scenario, np.random.default_rng(scenario.seed))
    check_reach(motion, scenario.duration_s, where=f"{source}: motion")
    for line in replay_gaps(motion, scenario.duration_s, where=f"{source}: motion"):
        print(f"mrisim: warning: {line}", file=sys.stderr)
    for i, spec in enumerate(scenario.estimators):
        if params_model(spec.kind, search_dir=scenario.base_dir) is None:
            try:
                build_estimator(
                    spec,
                    truth=motion,
                    where=f"{source}: estimators[{i}]",
                    search_dir=scenario.base_dir,
                )
            except MrisimInputError:
                raise
            except Exception:  # noqa: S110 - a broken plug-in fails in the run, costing only itself
                pass


#: Most a k-space noise sigma may be, in units of the largest sample of the motion-free
#: k-space: beyond it every image is noise, and the images' squares overflow.
MAX_NOISE_TO_SIGNAL = 1e6
#: Least image SNR ``acquisition.snr`` may ask for (below it the image is noise).
MIN_SNR = 1e-3


def _centre_signal(scenario: Scenario, physics: SpokePhysics) -> float:
    """The largest |signal| of the motion-free k-space on a small grid around its centre (mm^2)."""
    k_max = 0.5 * scenario.image.n / scenario.image.fov_mm
    k = np.linspace(-k_max, k_max, 17)
    kx, ky = np.meshgrid(k, k)
    identity = Pose.identity()
    values = physics.signal(np.stack([kx.ravel(), ky.ravel()]), identity, identity)
    return float(np.max(np.abs(values)))


def _check_signal(scenario: Scenario, peak: float) -> None:
    """Refuse a phantom (or slice) with no signal (``peak``: :func:`_centre_signal`)."""
    if not peak > 0:
        raise MrisimInputError(
            f"{scenario.source or '<scenario>'}: phantom: {scenario.phantom!r} gives no signal "
            "(every intensity is zero, or the slice misses it); a gold standard of zeros "
            "cannot score a run; allowed: a phantom with a nonzero intensity in the slice"
        )


def _check_noise(scenario: Scenario, peak: float) -> None:
    """Refuse a noise level beyond :data:`MAX_NOISE_TO_SIGNAL` times ``peak`` (the
    motion-free k-space's largest sample, :func:`_centre_signal`) or an SNR below
    :data:`MIN_SNR`."""
    source = scenario.source or "<scenario>"
    acq = scenario.acquisition
    if acq.snr is not None and acq.snr < MIN_SNR:
        raise MrisimInputError(
            f"{source}: acquisition.snr: {acq.snr:g} is below {MIN_SNR:g}, an image of pure "
            f"noise; allowed: at least {MIN_SNR:g}"
        )
    if acq.noise_sigma:
        limit = MAX_NOISE_TO_SIGNAL * peak
        if acq.noise_sigma > limit:
            raise MrisimInputError(
                f"{source}: acquisition.noise_sigma: {acq.noise_sigma:g} is more than "
                f"{MAX_NOISE_TO_SIGNAL:g} times the phantom's largest k-space sample; every image "
                f"would be noise (and overflow); allowed: at most {limit:.3g}"
            )


def _check_windows(scenario: Scenario) -> None:
    """Refuse a Hankel window longer than the scan's tracker samples (it never leaves warm-up)."""
    source = scenario.source or "<scenario>"
    config = scenario.tracker.to_config(scenario.acquisition.tr_ms)
    n_samples = int(scenario.duration_s / config.period_s) + 1
    for i, spec in enumerate(scenario.estimators):
        model = params_model(spec.kind, search_dir=scenario.base_dir)
        window = getattr(model.model_validate(spec.params), "window", None) if model else None
        if spec.kind in ("hankel", "hankel_kalman") and window is not None:
            if window + 1 > n_samples:
                raise MrisimInputError(
                    f"{source}: estimators[{i}].params.window: {window} needs {window + 1} "
                    f"tracker samples and the scan has {n_samples}; it would never leave its "
                    f"warm-up and report the static fit as {spec.label!r}; allowed: at most "
                    f"{n_samples - 1}"
                )


def _run_size(scenario: Scenario) -> RunSize:
    """The dimensions of a run, for :func:`mrisim.run.resources.check_resources`."""
    acq = scenario.acquisition
    config = scenario.tracker.to_config(acq.tr_ms)
    n_samples = int(scenario.duration_s / config.period_s) + 1
    n_rows = 3 * (config.points_mm.shape[1] + config.vectors.shape[1])
    return run_size(
        n=scenario.image.n,
        n_spokes=acq.n_spokes,
        n_readout=acq.oversampling * scenario.image.n,
        n_estimators=len(scenario.estimators),
        n_samples=n_samples,
        n_rows=n_rows,
    )


def _build_motion(scenario: Scenario, rng: np.random.Generator) -> Motion:
    source = scenario.source or "<scenario>"
    return build_motion(
        scenario.motion,
        duration_s=max(scenario.duration_s, scenario.acquisition.tr_ms / 1e3),
        rng=rng,
        base_dir=scenario.base_dir,
        where=f"{source}: motion",
    )


#: Spoke samples to record (spokes x readout x coils x estimators) from which a run with
#: several estimators pays for worker processes (starting them, importing and preparing
#: the run in each, costs seconds): measured in docs/scenarios.md, quickstart (6e5) is
#: slower with two and paper_fig2 (2.06e6) faster.
POOL_MIN_SAMPLES = 2_000_000


def run_workers(scenario: Scenario, workers: int | None = None) -> int:
    """Processes to score a scenario's estimators in: ``workers``, or by default all
    cores when the run has several estimators and enough to record to pay for them
    (:data:`POOL_MIN_SAMPLES`), else one."""
    n = len(scenario.estimators)
    if workers is not None:
        return worker_count(workers, n)
    acq = scenario.acquisition
    coils = acq.coils.count if acq.coils is not None else 1
    samples = acq.n_spokes * acq.oversampling * scenario.image.n * coils * n
    return worker_count(None, n) if samples >= POOL_MIN_SAMPLES else 1


def run_scenario(scenario: Scenario, *, progress: bool = False, workers: int = 1) -> RunResult:
    """Simulate every estimator of a scenario and score it against the gold standard.

    :func:`check_scenario`, :func:`prepare`, then
    :func:`mrisim.run.simulation.simulate` (failed estimators, coils, noise
    and the hybrid pass are described there). With ``workers`` > 1 the
    estimators are scored in that many processes through the one parallel
    map (:func:`mrisim.parallel.parallel_map`), each process building the
    run's inputs and gold standard once from the scenario: every estimator
    depends only on those and its own index, so the result is the same bit for
    bit (:func:`run_workers` chooses a count for the command line).

    Raises
    ------
    MrisimInputError
        Whatever :func:`check_scenario` rejects, before anything is simulated.
    """
    check_scenario(scenario)
    n_workers = worker_count(workers, len(scenario.estimators))
    if n_workers == 1:
        return simulate(prepare(scenario), progress=progress)
    # the gold standard with its noise floor is a job too, so that no process waits on it
    jobs = [("gold", (scenario, None))] + [
        (i, (scenario, i)) for i in range(len(scenario.estimators))
    ]
    done = dict(
        parallel_map(_run_part, jobs, workers=n_workers, progress=progress, desc="estimators")
    )
    gold = done.pop("gold")
    return run_result(prepare(scenario), gold, done)


#: A worker's prepared run: (the scenario's JSON, its inputs and gold standard).
_PREPARED: list[tuple[str, RunInputs, GoldStandard]] = []


def _run_part(scenario: Scenario, index: int | None) -> Outcome | GoldStandard:
    """Estimator ``index`` of ``scenario``, or (None) its gold standard with the noise floor,
    in a worker that prepares each scenario once."""
    key = scenario.model_dump_json() + f"|{scenario.source}|{scenario.base_dir}"
    if not _PREPARED or _PREPARED[0][0] != key:
        inputs = prepare(scenario)
        _PREPARED[:] = [(key, inputs, gold_standard(inputs, noise_floor=False))]
    _, inputs, gold = _PREPARED[0]
    if index is None:
        return with_noise_floor(inputs, gold)
    return score_estimator(inputs, gold, index)
