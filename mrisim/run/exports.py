"""A run's exports: its records handed to :mod:`mrisim.export`, each export costing only itself.

:func:`write_exports` is called by :func:`mrisim.run.folder.write_run` after
``results.h5``, ``metrics.json`` and the figures are written. Each export
(ISMRMRD, NIfTI) is written whole or not at all: one that fails leaves no
part of itself, the other still runs, and the failures come back as one line
each, naming the export. The file names are :mod:`mrisim.export.layout`'s.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mrisim.export.ismrmrd import MrdEncoding, write_ismrmrd
from mrisim.export.layout import ismrmrd_file, nifti_folder
from mrisim.export.nifti import write_nifti
from mrisim.geometry.pose import Pose
from mrisim.run.simulation import RunResult
from mrisim.scanner.slice_physics import MotionFreeSlice, SlicePhysics
from mrisim.scanner.spoke_physics import PlanarPhysics, SpokePhysics

__all__ = ["write_exports"]


def write_exports(run: RunResult, folder: Path, *, ismrmrd: bool, nifti: bool) -> list[str]:
    """Write the asked-for exports of ``run`` into ``folder``; return one line per failed one.

    The gold standard and every estimator that did not fail are exported
    (:mod:`mrisim.export.layout` has the file names).
    """
    failures = []
    for wanted, name, subfolder, write in (
        (ismrmrd, "ISMRMRD", "ismrmrd", _write_ismrmrd),
        (nifti, "NIfTI", "nifti", _write_nifti),
    ):
        if not wanted:
            continue
        try:
            write(run, folder)
        except Exception as exc:  # an export costs only itself, never the run
            shutil.rmtree(folder / subfolder, ignore_errors=True)
            text = " ".join(str(exc).split())
            failures.append(
                f"{name} export failed ({type(exc).__name__}: {text}); the run's results.h5, "
                f"metrics.json and figures are complete, without {subfolder}/"
            )
    return failures


def slab_of(physics: SpokePhysics) -> tuple[float, float | None]:
    """``(z0, thickness)`` of the slab the signal model excites; ``(0, None)`` for a 2D object."""
    if isinstance(physics, PlanarPhysics) and isinstance(physics.phantom, MotionFreeSlice):
        physics = physics.phantom.physics
    if isinstance(physics, SlicePhysics):
        return physics.position_mm, physics.profile.thickness_mm
    return 0.0, None


def _fov_frames(
    physics: SpokePhysics, rotation_hat: NDArray, translation_hat_mm: NDArray
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The FOV frame the scanner applied for each estimate (``SpokePhysics.fov_frame``)."""
    pairs = zip(rotation_hat, translation_hat_mm, strict=True)
    frames = [physics.fov_frame(Pose(r, d)) for r, d in pairs]
    return np.array([f[0] for f in frames]), np.array([f[1] for f in frames])


def _encoding(run: RunResult) -> MrdEncoding:
    prep = run.inputs
    trajectory = prep.trajectory
    if trajectory is None:
        raise ValueError("a run's exports need the scanner's trajectory")
    z0, thickness = slab_of(prep.physics)
    chain = prep.receive
    coils = chain.coils
    correlation = np.eye(1) if chain.correlation is None else chain.correlation
    sigma = float(run.noise_sigma)
    covariance = None  # E[n n^H] = 2 sigma^2 C; C itself for a noise-free coil array
    if sigma > 0:
        covariance = 2 * sigma**2 * correlation
    elif coils is not None:
        covariance = correlation
    return MrdEncoding(
        run_name=prep.info.name,
        n=prep.n,
        fov_mm=prep.fov_mm,
        oversampling=trajectory.oversampling,
        tr_ms=prep.info.tr_ms,
        ordering=trajectory.ordering,
        slab_position_mm=z0,
        slab_thickness_mm=thickness,
        coil_names=("uniform",) if coils is None else _coil_names(coils.positions_mm),
        noise_covariance=covariance,
        noise_sigma=sigma,
        maps=None if coils is None else coils.maps(prep.n, prep.fov_mm),
        seed=prep.info.seed,
    )


def _coil_names(positions_mm: NDArray) -> tuple[str, ...]:
    """``rung J at A deg``: each element and its angle from +x in the scanner frame."""
    return tuple(
        f"rung {j} at {math.degrees(math.atan2(p[1], p[0])) % 360:.1f} deg"
        for j, p in enumerate(positions_mm)
    )


def _write_ismrmrd(run: RunResult, folder: Path) -> None:
    prep = run.inputs
    encoding = _encoding(run)
    n = prep.kx.shape[0]
    shared = {"kx": prep.kx, "ky": prep.ky, "spoke_times_s": prep.spoke_times_s}
    ismrmrd_file(folder, None).parent.mkdir()
    write_ismrmrd(
        ismrmrd_file(folder, None),
        encoding,
        label="gold",
        kspace=run.gold_kspace,
        fov_rotation=np.broadcast_to(np.eye(3), (n, 3, 3)),
        fov_translation_mm=np.zeros((n, 3)),
        **shared,
    )
    for label, result in run.estimators.items():
        acq = result.acquisition
        rotation, translation = _fov_frames(prep.physics, acq.rotation_hat, acq.translation_hat_mm)
        path = ismrmrd_file(folder, label)
        path.parent.mkdir(exist_ok=True)
        write_ismrmrd(
            path,
            encoding,
            label=label,
            kspace=acq.kspace,
            fov_rotation=rotation,
            fov_translation_mm=translation,
            **shared,
        )


def _write_nifti(run: RunResult, folder: Path) -> None:
    prep = run.inputs
    z0, thickness = slab_of(prep.physics)
    images = {None: run.gold_image, **{k: v.image for k, v in run.estimators.items()}}
    for label, image in images.items():
        write_nifti(
            nifti_folder(folder, label),
            image,
            fov_mm=prep.fov_mm,
            slab_thickness_mm=thickness,
            slab_position_mm=z0,
            description=f"mrisim {prep.info.name} {'gold' if label is None else label}",
        )
