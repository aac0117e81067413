"""A run: every estimator's scan, reconstruction and scores, from plain inputs.

:func:`simulate` takes a :class:`RunInputs` (built from a scenario by
:mod:`mrisim.run.builder`, the one place that reads scenarios) and records
each estimator's scan with the run's :class:`~mrisim.scanner.scanner.Scanner`.
The gold standard is the acquisition with zero residual motion (the oracle's):
every spoke at its nominal coordinates. Every estimator's k-space goes through
the same :class:`~mrisim.recon.nufft.Reconstructor` and
:class:`~mrisim.recon.coil_combination.CoilCombiner` as the gold standard and the
noise floor, and the hybrid pass's moved reconstruction keeps their method and
settings (:meth:`~mrisim.recon.nufft.Reconstructor.with_samples`): every NRMSE
compares images of one reconstruction.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mrisim import __version__
from mrisim.errors import MrisimInputError
from mrisim.estimators import Estimator
from mrisim.motion.model import Motion
from mrisim.phantom.phantom2d import Phantom
from mrisim.phantom.phantom3d import Phantom3D
from mrisim.recon.coil_combination import CoilCombiner
from mrisim.recon.nufft import Reconstructor
from mrisim.run.hybrid import HybridOptions, HybridResult, hybrid_pass
from mrisim.run.metrics import EstimatorMetrics, ImageScorer, ScoreMask, pose_errors
from mrisim.scanner.noise import ThermalNoise
from mrisim.scanner.prospective import AcquisitionResult, EstimatorFailed, ProspectiveScan
from mrisim.scanner.receive import ReceiveChain
from mrisim.scanner.scanner import Scanner
from mrisim.scanner.spoke_physics import SpokePhysics
from mrisim.scanner.trajectory import RadialTrajectory
from mrisim.tracker.samples import TrackerSample, TrackerSetup

__all__ = [
    "EstimatorEntry",
    "EstimatorResult",
    "EstimatorFailure",
    "GoldStandard",
    "NoiseFloor",
    "Outcome",
    "RunInfo",
    "RunResult",
    "RunInputs",
    "gold_standard",
    "run_result",
    "score_estimator",
    "simulate",
    "with_noise_floor",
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
    regions: dict[str, dict[str, float]] = field(default_factory=dict)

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
            regions=self.regions,
        )


@dataclass(frozen=True)
class EstimatorFailure:
    """An estimator that failed during the run; the others go on.

    Attributes
    ----------
    label : str
        Its name in the results.
    message : str
        One line naming the stage: ``estimator 'NAME' failed at spoke S in update:
        ValueError: ...`` (:data:`~mrisim.scanner.prospective.STAGES`).
    """

    label: str
    message: str


@dataclass(frozen=True)
class EstimatorEntry:
    """One estimator of a run, built when its turn comes.

    Attributes
    ----------
    label : str
        Its name in the results.
    kind : str
        Its registered name.
    build : callable
        Makes the estimator; raises :class:`~mrisim.errors.MrisimInputError`
        for bad input, anything else is the estimator's own failure.
    """

    label: str
    kind: str
    build: Callable[[], Estimator]


@dataclass(frozen=True)
class RunInfo:
    """What a run's records say about where it came from.

    Attributes
    ----------
    name : str
        The run's name.
    seed : int
        Its seed.
    resolved_yaml : str
        The scenario it was built from, every default filled in.
    input_files : dict of str to Path
        The files it read, by the field that named them.
    tr_ms : float
        Time between spokes (ms).
    snr, noise_sigma : float or None
        The thermal noise asked for (an image SNR or a k-space sigma; at most one).
    ismrmrd, nifti : bool
        Whether the results include ISMRMRD files and NIfTI images.
    coil_kspace : bool
        Whether ``results.h5`` keeps every coil's k-space (with coils).
    """

    name: str
    seed: int
    resolved_yaml: str = ""
    input_files: dict[str, Path] = field(default_factory=dict)
    tr_ms: float = 5.0
    snr: float | None = None
    noise_sigma: float | None = None
    ismrmrd: bool = False
    nifti: bool = False
    coil_kspace: bool = False


@dataclass(frozen=True)
class RunInputs:
    """What every estimator of a run shares: phantom, scanner, truth, tracker, reconstruction.

    Attributes
    ----------
    info : RunInfo
        Name, seed and the records' facts.
    phantom : Phantom or Phantom3D
        The object.
    scanner : Scanner
        Trajectory, signal model, receive chain and spoke times.
    motion : Motion
        The true motion.
    true_rotations, true_translations_mm : ndarray
        The truth at the spoke times, (n_spokes, 3, 3) and (n_spokes, 3).
    setup : TrackerSetup
        The tracker's reference geometry, noise and timing.
    samples : list of TrackerSample
        The tracker samples of the scan.
    reconstructor : Reconstructor
        Of the nominal spokes, for the gold standard and every estimator.
    combiner : CoilCombiner
        How coil images are combined.
    estimators : tuple of EstimatorEntry
        In the order of the results.
    hybrid : HybridOptions or None
        The retrospective pass; None: none.
    extra_samples : list of TrackerSample
        The tracker samples after the last spoke (for reacquisition).
    score_mask : ScoreMask
        Where the images are scored (default the whole FOV) and the named
        regions scored apart.
    """

    info: RunInfo
    phantom: Phantom | Phantom3D
    scanner: Scanner
    motion: Motion
    true_rotations: NDArray[np.float64]
    true_translations_mm: NDArray[np.float64]
    setup: TrackerSetup
    samples: list[TrackerSample]
    reconstructor: Reconstructor
    combiner: CoilCombiner = field(default_factory=CoilCombiner)
    estimators: tuple[EstimatorEntry, ...] = ()
    hybrid: HybridOptions | None = None
    extra_samples: list[TrackerSample] = field(default_factory=list)
    score_mask: ScoreMask = field(default_factory=ScoreMask)

    @property
    def all_samples(self) -> list[TrackerSample]:
        """The scan's samples, then those after its last spoke (for reacquisition)."""
        return [*self.samples, *self.extra_samples]

    @property
    def physics(self) -> SpokePhysics:
        """The scanner's signal model."""
        return self.scanner.physics

    @property
    def trajectory(self) -> RadialTrajectory | None:
        """The scanner's trajectory."""
        return self.scanner.trajectory

    @property
    def kx(self) -> NDArray[np.float64]:
        """Nominal kx of the spokes, (n_spokes, n_readout), cycles/mm."""
        return self.scanner.kx

    @property
    def ky(self) -> NDArray[np.float64]:
        """Nominal ky of the spokes, (n_spokes, n_readout), cycles/mm."""
        return self.scanner.ky

    @property
    def spoke_times_s(self) -> NDArray[np.float64]:
        """Time of each spoke (s)."""
        return self.scanner.spoke_times_s

    @property
    def receive(self) -> ReceiveChain:
        """The scanner's receive chain."""
        return self.scanner.receive

    @property
    def n(self) -> int:
        """Image matrix size."""
        return self.reconstructor.operator.n

    @property
    def fov_mm(self) -> float:
        """Field of view (mm)."""
        return self.reconstructor.operator.fov_mm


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
        ``noise`` and ``noise_floor`` with thermal noise; ``score_mask`` when the
        images are scored inside a mask."""
        info = self.inputs.info
        entries = {}
        for entry in self.inputs.estimators:
            if entry.label in self.estimators:
                entries[entry.label] = self.estimators[entry.label].metrics.to_json()
            elif entry.label in self.failures:
                entries[entry.label] = {"error": self.failures[entry.label].message}
        out = {"scenario": info.name, "seed": info.seed, "estimators": entries}
        if self.inputs.score_mask.rule != "none":
            out["score_mask"] = self.inputs.score_mask.rule
        if self.noise_floor is not None:
            out["noise"] = {
                "sigma": self.noise_sigma,
                "snr": info.snr,
                "pairing": self.inputs.receive.noise_pairing,
                "coils": self.inputs.receive.n_coils,
            }
            out["noise_floor"] = {"nrmse": self.noise_floor.nrmse, "ssim": self.noise_floor.ssim}
        return out


@dataclass(frozen=True)
class GoldStandard:
    """What every estimator of a run is scored against.

    Attributes
    ----------
    kspace, image : ndarray
        The motion-free acquisition and its reconstruction.
    scorer : ImageScorer
        NRMSE and SSIM inside the run's mask.
    noise_sigma : float
        The thermal noise's sigma (0 without noise).
    noise : ThermalNoise or None
        The run's noise, drawn per estimator by its index.
    noise_floor : NoiseFloor or None
        The gold standard's k-space with the shared realisation, reconstructed.
    """

    kspace: NDArray[np.complex128]
    image: NDArray[np.complex128]
    scorer: ImageScorer
    noise_sigma: float
    noise: ThermalNoise | None
    noise_floor: NoiseFloor | None


#: One estimator's outcome: its result, or what made it fail.
Outcome = EstimatorResult | EstimatorFailure


def gold_standard(inputs: RunInputs, *, noise_floor: bool = True) -> GoldStandard:
    """The run's gold standard, scorer and noise (the same in every process that builds it).

    ``noise_floor=False`` leaves out the noise floor's reconstruction, which
    scoring an estimator does not need (a worker's copy; :func:`with_noise_floor`
    adds it).
    """
    gold_kspace = inputs.scanner.motion_free()
    gold_image = inputs.combiner.reconstruct(inputs.reconstructor, gold_kspace)
    scorer = inputs.score_mask.scorer(gold_image)
    sigma, noise = _noise(inputs, gold_kspace)
    gold = GoldStandard(gold_kspace, gold_image, scorer, sigma, noise, None)
    return with_noise_floor(inputs, gold) if noise_floor else gold


def with_noise_floor(inputs: RunInputs, gold: GoldStandard) -> GoldStandard:
    """``gold`` with the noise floor: its k-space with the shared realisation, reconstructed
    and scored (none without thermal noise)."""
    if inputs.receive.noise_entropy is None:  # drawn exactly when there is noise
        return gold
    noisy = inputs.receive.add_noise(gold.kspace, gold.noise, 0)
    image = inputs.combiner.reconstruct(inputs.reconstructor, noisy)
    floor = NoiseFloor(
        image, gold.scorer.nrmse(image, gold.image), gold.scorer.ssim(image, gold.image)
    )
    return replace(gold, noise_floor=floor)


def simulate(inputs: RunInputs, *, progress: bool = False) -> RunResult:
    """Scan every estimator of a run, reconstruct and score it against the gold standard.

    An estimator that fails (raises in its constructor, ``reset``, ``update``,
    ``predict`` or ``smooth``, or returns an invalid pose) is recorded, with the
    stage it failed in, in
    :attr:`RunResult.failures` and costs only itself: the others are run and
    scored as usual. With coils, each estimator's acquisition goes through
    every coil and the images are combined; with thermal noise each gets its
    realisation (:mod:`mrisim.scanner.noise`; the gold standard stays noise-free, and
    the noise floor is the gold standard's k-space with the shared
    realisation); with :attr:`RunInputs.hybrid` each also gets the hybrid
    pass (:mod:`mrisim.run.hybrid`).

    Each estimator depends only on the inputs and its own index
    (:func:`score_estimator`), so the estimators may as well be scored in
    other processes and gathered with :func:`run_result`
    (:func:`mrisim.run.builder.run_scenario` with ``workers``): the same
    result, bit for bit.

    Raises
    ------
    MrisimInputError
        An estimator's constructor rejected its input.
    """
    gold = gold_standard(inputs)
    outcomes = {
        i: score_estimator(inputs, gold, i, progress=progress)
        for i in range(len(inputs.estimators))
    }
    return run_result(inputs, gold, outcomes)


def score_estimator(
    inputs: RunInputs, gold: GoldStandard, index: int, *, progress: bool = False
) -> Outcome:
    """Estimator ``index`` of the run: built, scanned, reconstructed and scored, or its failure.

    Raises
    ------
    MrisimInputError
        Its constructor rejected its input.
    """
    entry = inputs.estimators[index]
    label = entry.label
    try:
        try:
            estimator = entry.build()
        except MrisimInputError:
            raise
        except Exception as exc:  # a plug-in's constructor: it costs only itself
            raise EstimatorFailed(label, None, exc, stage="construction") from exc
        return _score(inputs, gold, label, index, estimator, progress)
    except EstimatorFailed as exc:
        return EstimatorFailure(label, exc.message)


def run_result(inputs: RunInputs, gold: GoldStandard, outcomes: dict[int, Outcome]) -> RunResult:
    """The finished run from every estimator's outcome (keyed by its index), in the run's order."""
    results: dict[str, EstimatorResult] = {}
    failures: dict[str, EstimatorFailure] = {}
    for i, entry in enumerate(inputs.estimators):
        outcome = outcomes[i]
        if isinstance(outcome, EstimatorFailure):
            failures[entry.label] = outcome
        else:
            results[entry.label] = outcome
    return RunResult(
        inputs,
        gold.kspace,
        gold.image,
        results,
        failures,
        noise_sigma=gold.noise_sigma,
        noise_floor=gold.noise_floor,
    )


def _score(
    inputs: RunInputs,
    gold: GoldStandard,
    label: str,
    index: int,
    estimator: Estimator,
    progress: bool,
) -> EstimatorResult:
    """One estimator's acquisition (through the coils, with its noise), reconstruction,
    scores against ``gold`` and hybrid pass."""
    scanner, noise, scorer, gold_image = inputs.scanner, gold.noise, gold.scorer, gold.image
    scan = ProspectiveScan(
        estimator, inputs.setup, inputs.all_samples, label=label, progress=progress
    )
    acq = scanner.record(scan, inputs.true_rotations, inputs.true_translations_mm)
    noise_index = 0 if noise is None else noise.index_for(index)
    if noise is not None:
        acq = replace(acq, kspace=scanner.receive.add_noise(acq.kspace, noise, noise_index))
    image = inputs.combiner.reconstruct(inputs.reconstructor, acq.kspace)
    rot_err, trans_err = pose_errors(
        acq.rotation_hat,
        acq.translation_hat_mm,
        inputs.true_rotations,
        inputs.true_translations_mm,
    )
    hybrid = None
    if inputs.hybrid is not None:
        try:
            hybrid = hybrid_pass(
                inputs.hybrid,
                scanner,
                scan,
                acq,
                estimator,
                setup=inputs.setup,
                samples=inputs.all_samples,
                truth=inputs.motion,
                reconstructor=inputs.reconstructor,
                combiner=inputs.combiner,
                gold_image=gold_image,
                noise=noise,
                noise_index=noise_index,
                scorer=scorer,
            )
        except EstimatorFailed:
            raise
        except Exception as exc:  # its smooth step is the estimator's own code too
            raise EstimatorFailed(label, None, exc, stage="smooth") from exc
    return EstimatorResult(
        acquisition=acq,
        image=image,
        nrmse=scorer.nrmse(image, gold_image),
        ssim=scorer.ssim(image, gold_image),
        rot_err_deg=rot_err,
        trans_err_mm=trans_err,
        hybrid=hybrid,
        regions=scorer.by_region(image, gold_image),
    )


def _noise(
    inputs: RunInputs, gold_kspace: NDArray[np.complex128]
) -> tuple[float, ThermalNoise | None]:
    """The noise sigma and the run's noise (0 and None without noise)."""
    chain, combiner, info = inputs.receive, inputs.combiner, inputs.info
    if chain.noise_entropy is None:  # drawn exactly when there is noise
        return 0.0, None
    rendered = None
    if info.snr and isinstance(inputs.phantom, Phantom3D):  # the slice's own reference image
        rendered = np.abs(combiner.reference_image(inputs.reconstructor, gold_kspace))
    elif info.snr:
        rendered = inputs.phantom.image(inputs.n, inputs.fov_mm)
    sigma = combiner.noise_sigma(
        inputs.reconstructor,
        gold_kspace,
        snr=info.snr,
        noise_sigma=info.noise_sigma,
        rendered_phantom=rendered,
    )
    return sigma, chain.thermal_noise(sigma)
