"""One scenario, end to end: truth, tracking, every estimator's acquisition,
reconstruction and scores.

The gold standard is the acquisition with zero residual motion (the oracle's):
every spoke at its nominal coordinates. Every estimator's k-space goes through
the same :class:`~mrisim.recon.nufft.Reconstructor`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mrisim import __version__
from mrisim.errors import MrisimInputError
from mrisim.estimators import Estimator, build_estimator
from mrisim.estimators.registry import params_model
from mrisim.geometry.pose import Pose
from mrisim.motion.model import Motion, build_motion, check_reach
from mrisim.phantom.files import load_phantom
from mrisim.phantom.phantom2d import Phantom
from mrisim.phantom.phantom3d import Phantom3D
from mrisim.phantom.slice_profile import SliceProfile
from mrisim.recon.nufft import Reconstructor
from mrisim.run.hybrid import HybridResult, RetrospectiveInputs, hybrid_pass
from mrisim.run.metrics import EstimatorMetrics, nrmse, pose_errors, ssim
from mrisim.run.resources import RunSize, check_resources, run_size
from mrisim.scanner.noise import ThermalNoise
from mrisim.scanner.prospective import AcquisitionResult, EstimatorFailed, ProspectiveScan
from mrisim.scanner.receive import ReceiveChain, build_receive_chain
from mrisim.scanner.slice_physics import MotionFreeSlice, SlicePhysics
from mrisim.scanner.spoke_physics import PlanarPhysics, SpokePhysics
from mrisim.scanner.trajectory import RadialTrajectory
from mrisim.scenario import Scenario
from mrisim.tracker.model import simulate_tracking
from mrisim.tracker.samples import TrackerSample, TrackerSetup

__all__ = [
    "EstimatorResult",
    "EstimatorFailure",
    "NoiseFloor",
    "RunResult",
    "RunInputs",
    "prepare",
    "build_estimators",
    "build_physics",
    "check_scenario",
    "run_scenario",
]


@dataclass(frozen=True)
class EstimatorResult:
    """An estimator's acquisition, image and scores."""

    acquisition: AcquisitionResult
    image: NDArray[np.complex128]
    nrmse: float
    ssim: float
    rot_err_deg: NDArray[np.float64]
    trans_err_mm: NDArray[np.float64]
    hybrid: HybridResult | None = None

    @property
    def metrics(self) -> EstimatorMetrics:
        """The record of this estimator's scores."""
        return EstimatorMetrics.from_run(
            nrmse=self.nrmse,
            ssim=self.ssim,
            rot_err_deg=self.rot_err_deg,
            trans_err_mm=self.trans_err_mm,
            step_ms=self.acquisition.step_ms,
            hybrid=None if self.hybrid is None else self.hybrid.metrics(),
        )


@dataclass(frozen=True)
class EstimatorFailure:
    """An estimator that failed during the run; the others go on.

    Attributes
    ----------
    label : str
        Its name in the results.
    message : str
        One line: ``estimator 'NAME' failed at spoke S: ValueError: ...``.
    """

    label: str
    message: str


@dataclass(frozen=True)
class RunInputs:
    """What every estimator of a run shares: phantom, sampling, truth, tracker, reconstructor."""

    scenario: Scenario
    phantom: Phantom | Phantom3D
    physics: SpokePhysics
    trajectory: RadialTrajectory
    kx: NDArray[np.float64]
    ky: NDArray[np.float64]
    spoke_times_s: NDArray[np.float64]
    motion: Motion
    true_rotations: NDArray[np.float64]
    true_translations_mm: NDArray[np.float64]
    setup: TrackerSetup
    samples: list[TrackerSample]
    reconstructor: Reconstructor
    receive: ReceiveChain = field(default_factory=ReceiveChain)
    extra_samples: list[TrackerSample] = field(default_factory=list)

    @property
    def all_samples(self) -> list[TrackerSample]:
        """The scan's samples, then those after its last spoke (for reacquisition)."""
        return [*self.samples, *self.extra_samples]


@dataclass(frozen=True)
class NoiseFloor:
    """The gold standard's k-space plus the shared noise realisation, reconstructed."""

    image: NDArray
    nrmse: float
    ssim: float


@dataclass(frozen=True)
class RunResult:
    """A finished run."""

    inputs: RunInputs
    gold_kspace: NDArray[np.complex128]
    gold_image: NDArray[np.complex128]
    estimators: dict[str, EstimatorResult] = field(default_factory=dict)
    failures: dict[str, EstimatorFailure] = field(default_factory=dict)
    version: str = __version__
    noise_sigma: float = 0.0
    noise_floor: NoiseFloor | None = None

    def metrics_json(self) -> dict:
        """The content of ``metrics.json``: a failed estimator's entry is ``{"error": ...}``;
        ``noise`` and ``noise_floor`` with thermal noise."""
        sc = self.inputs.scenario
        entries = {}
        for spec in sc.estimators:
            if spec.label in self.estimators:
                entries[spec.label] = self.estimators[spec.label].metrics.to_json()
            elif spec.label in self.failures:
                entries[spec.label] = {"error": self.failures[spec.label].message}
        out = {"scenario": sc.name, "seed": sc.seed, "estimators": entries}
        if self.noise_floor is not None:
            out["noise"] = {
                "sigma": self.noise_sigma,
                "snr": sc.acquisition.snr,
                "pairing": sc.acquisition.noise_pairing,
                "coils": self.inputs.receive.n_coils,
            }
            out["noise_floor"] = {"nrmse": self.noise_floor.nrmse, "ssim": self.noise_floor.ssim}
        return out


def prepare(scenario: Scenario) -> RunInputs:
    """Build the phantom, trajectory, truth, tracker samples and reconstructor.

    The run's :class:`numpy.random.Generator` is seeded from ``scenario.seed``;
    the motion draws from it first, then the tracker, so the same seed gives the
    same numbers.
    """
    rng = np.random.default_rng(scenario.seed)
    acq = scenario.acquisition
    phantom = _load_phantom(scenario)
    traj = RadialTrajectory(
        n_spokes=acq.n_spokes,
        n=scenario.image.n,
        fov_mm=scenario.image.fov_mm,
        oversampling=acq.oversampling,
        ordering=acq.ordering,
        tiny_golden_n=acq.tiny_golden_n,
    )
    kx, ky = traj.kspace_nominal()
    spoke_times_s = np.arange(acq.n_spokes) * acq.tr_ms / 1e3
    motion = _build_motion(scenario, rng)
    rot, d = motion.rotations_translations(spoke_times_s)
    setup, samples = simulate_tracking(
        motion, scenario.tracker.to_config(acq.tr_ms), scenario.duration_s, rng
    )
    recon = Reconstructor(
        kx,
        ky,
        n=scenario.image.n,
        fov_mm=scenario.image.fov_mm,
        method=scenario.recon.method,
        density=scenario.recon.density,
        cg_iterations=scenario.recon.cg_iterations,
    )
    receive = build_receive_chain(
        acq,
        combination=scenario.recon.coil_combination,
        n=scenario.image.n,
        fov_mm=scenario.image.fov_mm,
        rng=rng,
    )
    return RunInputs(
        scenario,
        phantom,
        build_physics(scenario, phantom),
        traj,
        kx,
        ky,
        spoke_times_s,
        motion,
        rot,
        d,
        setup,
        samples,
        recon,
        receive=receive,
        extra_samples=_reacquisition_samples(scenario, motion, rng),
    )


def build_physics(scenario: Scenario, phantom: Phantom | Phantom3D) -> SpokePhysics:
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
    is_3d = isinstance(phantom, Phantom3D)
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


def _load_phantom(scenario: Scenario) -> Phantom | Phantom3D:
    """The scenario's phantom; errors name the scenario file and its ``phantom`` key."""
    try:
        return load_phantom(scenario.phantom_file())
    except MrisimInputError as exc:
        raise MrisimInputError(f"{scenario.source or '<scenario>'}: phantom: {exc}") from None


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


def check_scenario(scenario: Scenario, *, output_dir: Path | None = None) -> None:
    """Everything ``run`` would reject, without simulating; :func:`run_scenario` calls it first.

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
    build_physics(scenario, _load_phantom(scenario))
    motion = _build_motion(scenario, np.random.default_rng(scenario.seed))
    check_reach(motion, scenario.duration_s, where=f"{scenario.source or '<scenario>'}: motion")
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


def run_scenario(scenario: Scenario, *, progress: bool = False) -> RunResult:
    """Simulate every estimator of a scenario and score it against the gold standard.

    An estimator that fails (raises in its constructor, ``reset``, ``update``
    or ``predict``, or returns an invalid pose) is recorded in
    :attr:`RunResult.failures` and costs only itself: the others are run and
    scored as usual. With coils, each estimator's acquisition goes through
    every coil and the images are combined; with thermal noise each gets its
    realisation (:mod:`mrisim.scanner.noise`; the gold standard stays noise-free, and
    the noise floor is the gold standard's k-space with the shared
    realisation); with ``retrospective.enabled`` each also gets the hybrid
    pass (:mod:`mrisim.run.hybrid`).

    Raises
    ------
    MrisimInputError
        Whatever :func:`check_scenario` rejects, before anything is simulated.
    """
    check_scenario(scenario)
    prep = prepare(scenario)
    chain = prep.receive
    # The acquisition with zero residual motion (with one coil the oracle's, bit for bit).
    gold_kspace = chain.signal(
        prep.physics, np.stack([prep.kx, prep.ky]), Pose.identity(), Pose.identity()
    )
    gold_image = chain.reconstruct(prep.reconstructor, gold_kspace)
    sigma, noise, floor = _noise(prep, gold_kspace, gold_image)
    retro = _retrospective_inputs(prep, gold_image)
    results: dict[str, EstimatorResult] = {}
    failures: dict[str, EstimatorFailure] = {}
    source = scenario.source or "<scenario>"
    for i, spec in enumerate(scenario.estimators):
        label = spec.label
        try:
            try:
                estimator = build_estimator(
                    spec,
                    truth=prep.motion,
                    where=f"{source}: estimators[{i}]",
                    search_dir=scenario.base_dir,
                )
            except MrisimInputError:
                raise
            except Exception as exc:  # a plug-in's constructor: it costs only itself
                raise EstimatorFailed(label, None, exc) from exc
            results[label] = _score(prep, gold_image, label, i, estimator, noise, retro, progress)
        except EstimatorFailed as exc:
            failures[label] = EstimatorFailure(label, exc.message)
    return RunResult(
        prep,
        gold_kspace,
        gold_image,
        results,
        failures,
        noise_sigma=sigma,
        noise_floor=floor,
    )


def _score(
    prep: RunInputs,
    gold_image: NDArray[np.complex128],
    label: str,
    index: int,
    estimator: Estimator,
    noise: ThermalNoise | None,
    retro: RetrospectiveInputs | None,
    progress: bool,
) -> EstimatorResult:
    """One estimator's acquisition (through the coils, with its noise), reconstruction,
    scores and hybrid pass."""
    chain = prep.receive
    scan = ProspectiveScan(
        prep.physics,
        estimator,
        prep.setup,
        prep.all_samples,
        label=label,
        coils=chain.coils,
        progress=progress,
    )
    acq = scan.record(
        prep.kx, prep.ky, prep.spoke_times_s, prep.true_rotations, prep.true_translations_mm
    )
    noise_index = 0 if noise is None else noise.index_for(index)
    if noise is not None:
        acq = replace(acq, kspace=chain.add_noise(acq.kspace, noise, noise_index))
    image = chain.reconstruct(prep.reconstructor, acq.kspace)
    rot_err, trans_err = pose_errors(
        acq.rotation_hat, acq.translation_hat_mm, prep.true_rotations, prep.true_translations_mm
    )
    hybrid = None
    if retro is not None:
        try:
            hybrid = hybrid_pass(retro, scan, acq, estimator, noise=noise, noise_index=noise_index)
        except EstimatorFailed:
            raise
        except Exception as exc:  # its smooth step is the estimator's own code too
            raise EstimatorFailed(label, None, exc) from exc
    return EstimatorResult(
        acquisition=acq,
        image=image,
        nrmse=nrmse(image, gold_image),
        ssim=ssim(image, gold_image),
        rot_err_deg=rot_err,
        trans_err_mm=trans_err,
        hybrid=hybrid,
    )


def _noise(
    prep: RunInputs, gold_kspace: NDArray[np.complex128], gold_image: NDArray
) -> tuple[float, ThermalNoise | None, NoiseFloor | None]:
    """The noise sigma, the run's noise and its floor (zeros and None without noise)."""
    sc = prep.scenario
    if not sc.acquisition.has_noise:
        return 0.0, None, None
    chain = prep.receive
    rendered = prep.phantom.image(sc.image.n, sc.image.fov_mm) if sc.acquisition.snr else None
    sigma = chain.noise_sigma(sc.acquisition, prep.reconstructor, gold_kspace, rendered)
    noise = chain.thermal_noise(sigma)
    floor_image = chain.reconstruct(prep.reconstructor, chain.add_noise(gold_kspace, noise, 0))
    floor = NoiseFloor(floor_image, nrmse(floor_image, gold_image), ssim(floor_image, gold_image))
    return sigma, noise, floor


def _retrospective_inputs(prep: RunInputs, gold_image: NDArray) -> RetrospectiveInputs | None:
    sc = prep.scenario
    if not sc.retrospective.enabled:
        return None
    return RetrospectiveInputs(
        config=sc.retrospective,
        physics=prep.physics,
        kx=prep.kx,
        ky=prep.ky,
        spoke_times_s=prep.spoke_times_s,
        tr_s=sc.acquisition.tr_ms / 1e3,
        motion=prep.motion,
        setup=prep.setup,
        samples=prep.all_samples,
        reconstructor=prep.reconstructor,
        receive=prep.receive,
        density=sc.recon.density,
        n=sc.image.n,
        fov_mm=sc.image.fov_mm,
        gold_image=gold_image,
    )
