"""Retrospective correction of recorded spokes: residual motion, moved coordinates, weights.

A spoke recorded with the FOV at ``(R_a, d_a)`` (the frame the scanner
applied for its prospective estimate, :meth:`SpokePhysics.fov_frame`) saw
the physical k-space point ``R_a k`` and was demodulated at ``d_a``. If the
FOV should have been ``(R_p, d_p)`` (the frame of the retrospective
estimate), the residual in the FOV frame is::

    Q = R_a^T R_p,        delta = R_a^T (d_p - d_a),

and the sample at nominal ``k`` is the sample the FOV ``(R_p, d_p)`` would have
recorded at ``k' = Q^T k``, times ``exp(-i 2 pi k . delta)``. So the spoke is
corrected by moving its coordinates to ``k'`` and multiplying by ``exp(+i 2 pi
k . delta)`` (``docs/conventions.md``, "Retrospective correction"). A 2D
reconstruction can only take the in-plane part: ``Q = Rz(theta) Q_tilt``
(``theta = atan2(Q[1, 0], Q[0, 0])``, the z angle of the extrinsic x-y-z
decomposition) gives the in-plane rotation ``theta``, and ``delta_xy`` the
in-plane shift. The residual is taken between FOV frames, the way the signal
model sees poses: for the planar model both frames are in-plane, so ``Q`` is
a rotation about z and ``delta_z = 0``; for a slice-selective model the tilt
and ``delta_z`` are through-plane and stay uncorrected.

The residual through-plane motion reported is that of the re-estimated pose
itself against the applied FOV (``R_a^T R_p`` and ``R_a^T (d_p - d_a)`` with
the whole pose ``(R_p, d_p)``, its tilt angle and z shift): what the slice
was left with. For the planar model, whose FOV follows only in-plane motion
and whose image does not see the rest, it is the through-plane motion a
slice-selective scan would have suffered.

Density weights of the moved spokes: ``pipe_menon`` and ``voronoi`` are
recomputed on the moved coordinates (where nothing moved, the nominal weights,
bit for bit). ``ramp``
assumes evenly spread angles (each spoke the width ``pi / n_spokes``), which
moved spokes are not; each moved spoke's ramp gets its own angular width
instead, half the gaps to its two neighbours in the moved set (the angular
Voronoi cell; ``|k| dk width``, with the ramp's centre sample). For an evenly
spread ordering that is the nominal ramp where nothing moved; for a golden-angle
ordering it is not (its gaps take two or three sizes), so a golden-angle hybrid
with ``ramp`` differs from the prospective image even with no residual: use
``pipe_menon`` to compare the two.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mrisim.geometry.pose import Pose
from mrisim.geometry.so3 import relative_angles_deg
from mrisim.recon.density import DENSITY_METHODS, density_weights
from mrisim.scanner.spoke_physics import SpokePhysics

__all__ = [
    "ResidualMotion",
    "residual_motion",
    "move_spokes",
    "spoke_angles_rad",
    "angular_widths_rad",
    "moved_density",
    "SHRINK_CHI2",
    "supported_correction",
]

#: Default ``chi2`` of :func:`supported_correction`: the 99 % quantile of a chi-square with
#: 3 degrees of freedom.
SHRINK_CHI2 = 11.345


@dataclass(frozen=True)
class ResidualMotion:
    """Per-spoke residual of the applied FOV against a re-estimated pose.

    Attributes
    ----------
    in_plane_rad : ndarray, shape (n_spokes,)
        ``theta``: the in-plane rotation of the FOV-frame residual (rad).
    shift_mm : ndarray, shape (n_spokes, 3)
        ``delta`` between the FOV frames (mm); ``[:, :2]`` is corrected.
    rotation_deg : ndarray, shape (n_spokes,)
        Angle of the whole FOV-frame residual rotation ``Q`` (deg).
    through_plane_deg : ndarray, shape (n_spokes,)
        Tilt angle of the re-estimated pose against the applied FOV (deg).
    through_plane_mm : ndarray, shape (n_spokes,)
        ``|z|`` of its shift in the applied FOV's frame (mm).
    """

    in_plane_rad: NDArray[np.float64]
    shift_mm: NDArray[np.float64]
    rotation_deg: NDArray[np.float64]
    through_plane_deg: NDArray[np.float64]
    through_plane_mm: NDArray[np.float64]

    @property
    def translation_mm(self) -> NDArray[np.float64]:
        """``|delta|`` between the FOV frames (mm)."""
        return np.linalg.norm(self.shift_mm, axis=1)


def _rot_z(angles_rad: NDArray[np.float64]) -> NDArray[np.float64]:
    c, s = np.cos(angles_rad), np.sin(angles_rad)
    out = np.zeros((angles_rad.size, 3, 3))
    out[:, 0, 0], out[:, 0, 1], out[:, 1, 0], out[:, 1, 1] = c, -s, s, c
    out[:, 2, 2] = 1.0
    return out


def _tilt_deg(q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Angle of ``Rz(theta)^T Q`` with ``theta = atan2(Q[1, 0], Q[0, 0])`` (deg)."""
    theta = np.arctan2(q[:, 1, 0], q[:, 0, 0])
    tilt = np.einsum("nji,njk->nik", _rot_z(theta), q)
    return relative_angles_deg(np.broadcast_to(np.eye(3), q.shape), tilt)


def residual_motion(
    physics: SpokePhysics,
    applied_rotations: NDArray[np.float64],
    applied_translations_mm: NDArray[np.float64],
    estimated_rotations: NDArray[np.float64],
    estimated_translations_mm: NDArray[np.float64],
) -> ResidualMotion:
    """The residual of the module docstring, spoke by spoke.

    Parameters
    ----------
    physics : SpokePhysics
        Maps a pose to the FOV frame the scanner applies for it.
    applied_rotations, applied_translations_mm : ndarray, (n, 3, 3) and (n, 3)
        The poses the FOV was updated with (the prospective estimates).
    estimated_rotations, estimated_translations_mm : ndarray, (n, 3, 3) and (n, 3)
        The re-estimated poses.
    """
    n = applied_rotations.shape[0]
    q = np.empty((n, 3, 3))
    delta = np.empty((n, 3))
    q_pose = np.empty((n, 3, 3))
    z_pose = np.empty(n)
    for s in range(n):
        r_a, d_a = physics.fov_frame(Pose(applied_rotations[s], applied_translations_mm[s]))
        estimate = Pose(estimated_rotations[s], estimated_translations_mm[s])
        r_p, d_p = physics.fov_frame(estimate)
        q[s] = r_a.T @ r_p
        delta[s] = r_a.T @ (d_p - d_a)
        q_pose[s] = r_a.T @ estimate.rotation
        z_pose[s] = (r_a.T @ (estimate.translation_mm - d_a))[2]
    eye = np.broadcast_to(np.eye(3), (n, 3, 3))
    return ResidualMotion(
        in_plane_rad=np.arctan2(q[:, 1, 0], q[:, 0, 0]),
        shift_mm=delta,
        rotation_deg=relative_angles_deg(eye, q),
        through_plane_deg=_tilt_deg(q_pose),
        through_plane_mm=np.abs(z_pose),
    )


def move_spokes(
    kx: NDArray[np.float64],
    ky: NDArray[np.float64],
    kspace: NDArray[np.complex128],
    residual: ResidualMotion,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.complex128]]:
    """In-plane correction: ``k' = rot(-theta) k`` and ``exp(+i 2 pi k . delta_xy)`` per spoke.

    Parameters
    ----------
    kx, ky : ndarray, shape (n_spokes, n_readout)
        Nominal coordinates of the recorded spokes (cycles/mm).
    kspace : ndarray, shape (..., n_spokes, n_readout)
        The recorded spokes (a leading coil axis allowed).
    residual : ResidualMotion
        From :func:`residual_motion`.

    Returns
    -------
    kx_moved, ky_moved : ndarray, shape (n_spokes, n_readout)
    kspace_corrected : ndarray, the shape of ``kspace``
    """
    c = np.cos(residual.in_plane_rad)[:, None]
    s = np.sin(residual.in_plane_rad)[:, None]
    kx_moved = c * kx + s * ky
    ky_moved = -s * kx + c * ky
    dx = residual.shift_mm[:, 0:1]
    dy = residual.shift_mm[:, 1:2]
    phase = np.exp(2j * np.pi * (kx * dx + ky * dy))
    return kx_moved, ky_moved, kspace * phase


def spoke_angles_rad(kx: NDArray[np.float64], ky: NDArray[np.float64]) -> NDArray[np.float64]:
    """The angle in ``[0, pi)`` of each full-line spoke (row), from its outermost sample."""
    ends = np.argmax(np.hypot(kx, ky), axis=1)
    rows = np.arange(kx.shape[0])
    return np.mod(np.arctan2(ky[rows, ends], kx[rows, ends]), math.pi)


def angular_widths_rad(angles_rad: ArrayLike) -> NDArray[np.float64]:
    """Half the gaps to each neighbour of full lines at ``angles_rad`` (mod pi): Voronoi widths.

    They sum to pi. A single line covers all of it.
    """
    a = np.mod(np.asarray(angles_rad, dtype=np.float64), math.pi)
    if a.size == 1:
        return np.array([math.pi])
    order = np.argsort(a, kind="stable")
    sorted_a = a[order]
    gaps = np.diff(np.concatenate([sorted_a, sorted_a[:1] + math.pi]))  # gap after each line
    widths_sorted = 0.5 * (gaps + np.roll(gaps, 1))
    out = np.empty_like(a)
    out[order] = widths_sorted
    return out


def moved_density(
    kx: NDArray[np.float64],
    ky: NDArray[np.float64],
    kx_moved: NDArray[np.float64],
    ky_moved: NDArray[np.float64],
    nominal_weights: NDArray[np.float64],
    *,
    method: str,
    n: int,
    fov_mm: float,
) -> NDArray[np.float64]:
    """Density weights of the moved spokes (module docstring), shape of ``kx``.

    Parameters
    ----------
    kx, ky : ndarray, shape (n_spokes, n_readout)
        Nominal coordinates.
    kx_moved, ky_moved : ndarray, shape (n_spokes, n_readout)
        Moved coordinates.
    nominal_weights : ndarray, size n_spokes * n_readout
        The weights of the nominal spokes (the reconstructor's; for ``ramp``
        the radial profile the moved spokes' widths scale).
    method : {"ramp", "pipe_menon", "voronoi"}
        The scenario's density compensation.
    n, fov_mm : int, float
        Image grid (for Pipe-Menon).
    """
    if method in ("pipe_menon", "voronoi"):
        return density_weights(kx_moved, ky_moved, method=method, n=n, fov_mm=fov_mm)
    if method != "ramp":
        raise ValueError(f"density method must be one of {DENSITY_METHODS}, got {method!r}")
    even = math.pi / kx.shape[0]  # the ramp's width of every spoke
    widths = angular_widths_rad(spoke_angles_rad(kx_moved, ky_moved))
    return np.asarray(nominal_weights).reshape(kx.shape) * (widths / even)[:, None]


def supported_correction(
    residual: ResidualMotion, covariance: NDArray[np.float64], *, chi2: float = SHRINK_CHI2
) -> NDArray[np.float64]:
    """``f = max(0, 1 - chi2 / m^2)`` per spoke, ``m^2 = r^T S^-1 r`` (:mod:`mrisim.run.hybrid`).

    Parameters
    ----------
    residual : ResidualMotion
        Its in-plane part ``r = (theta, dx, dy)``.
    covariance : ndarray, shape (n_spokes, 3, 3)
        ``S`` (:func:`mrisim.run.hybrid.residual_covariance`).
    chi2 : float
        Where the correction starts.
    """
    r = np.column_stack([residual.in_plane_rad, residual.shift_mm[:, :2]])
    # a tiny ridge keeps S invertible where a component has no noise at all
    ridge = 1e-24 * np.eye(3)
    m2 = np.einsum("ni,ni->n", r, np.linalg.solve(covariance + ridge, r[..., None])[..., 0])
    with np.errstate(divide="ignore"):
        factor = 1.0 - chi2 / m2
    return np.where(m2 > 0, np.maximum(factor, 0.0), 0.0)
