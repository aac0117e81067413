"""Slice-selective 2D acquisition of a 3D object, with the slice tracked in 3D.

The scanner excites a slab (profile ``p`` centred at ``z0`` along the FOV
frame's z, :mod:`mrisim.phantom.slice_profile`) and reads radial spokes in its plane.
Prospective correction applies the estimate ``(R_hat, d_hat)`` to the slab as
well as to the readout: the FOV frame is the full estimated pose. With the
object at ``(R, d)``, ``Q = R_hat^T R`` and ``delta = R_hat^T (d - d_hat)``,
the sample at FOV-frame ``k`` (cycles/mm; the spoke's nominal in-plane ``k``
has ``k_z = 0``) is (``docs/conventions.md``)::

    s(k) = exp(-i 2 pi k.delta) / P(0)
           * integral rho(u) p(z_hat.(Q u + delta) - z0) exp(-i 2 pi (Q^T k).u) du,

``rho`` the phantom's density in its own frame and ``P(0)`` the integral of the
profile (the slice thickness for a rectangular one), so that water
reconstructs to 1 as in the planar model. In the phantom's frame the slab has
normal ``Q^T z_hat`` and centre ``z0 - delta_z`` along it, and ``k`` becomes
``Q^T k``: :meth:`~mrisim.phantom.phantom3d.Phantom3D.slab_signal` evaluates the
integral exactly (closed forms, or quadrature where none exists).

A constant ``p`` (an infinitely thick slab) gives the planar formula of an
object that does not vary along z, and an exact estimate (``Q = I``,
``delta = 0``) the motion-free slice, bit for bit: the gold standard.

``signal`` also accepts ``k`` with a non-zero slice-normal component (3 rows):
a receive coil fixed in the scanner frame evaluates ``s(k - R_fov^T f_j)``
(:mod:`mrisim.scanner.spoke_physics`), and with a 3D ``R_fov`` that shift leaves the slice
plane. The formula holds for any 3D ``k``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mrisim.geometry.pose import Pose
from mrisim.phantom.phantom3d import Phantom3D
from mrisim.phantom.slice_profile import SliceProfile
from mrisim.scanner.spoke_physics import spoke_rows

__all__ = ["SlicePhysics", "MotionFreeSlice"]


class SlicePhysics:
    """The slice-selective signal model (see the module docstring).

    Parameters
    ----------
    phantom : Phantom3D
        The object at the reference pose.
    profile : SliceProfile
        The slice profile and thickness.
    position_mm : float
        ``z0``: the slab centre along the FOV frame's z at the reference pose (mm).
    """

    def __init__(self, phantom: Phantom3D, profile: SliceProfile, position_mm: float) -> None:
        self.phantom = phantom
        self.profile = profile
        self.position_mm = float(position_mm)
        self._norm = 1.0 / profile.integral_mm

    def fov_frame(self, estimated_pose: Pose) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The full estimated pose: the slab and the readout move in 3D with the estimate."""
        return estimated_pose.rotation, estimated_pose.translation_mm

    def signal(
        self, k_fov: ArrayLike, true_pose: Pose, estimated_pose: Pose
    ) -> NDArray[np.complex128]:
        """Signal at FOV-frame ``k`` (2 or 3 rows, cycles/mm, any trailing shape), shape ``k[0]``.

        Two rows mean ``k_z = 0``. When the estimate equals the true pose
        exactly, ``Q`` and ``delta`` are the identity and zero themselves (not
        ``R^T R`` in floating point), so the oracle records the gold standard
        bit for bit.
        """
        k = np.asarray(k_fov, dtype=np.float64)
        slab = self._slab_terms(_three_rows(k.reshape(k.shape[0], -1)), true_pose, estimated_pose)
        values = self.phantom.slab_signal(slab.k, slab.normal, slab.z0_mm, self.profile)
        return (self._norm * slab.finish(values)).reshape(k.shape[1:])

    def signal_spokes(
        self,
        k_fov: ArrayLike,
        true_poses: Sequence[Pose],
        estimated_poses: Sequence[Pose],
    ) -> NDArray[np.complex128]:
        """Every spoke of ``k_fov`` (2 or 3, n_spokes, ...) at its own poses, shape ``k_fov[0]``.

        The slab integral takes one slab (normal and centre) per call: the
        spokes whose slabs are the same (every spoke of an exact estimate, the
        spokes of a still head) share one evaluation; bit for bit
        :meth:`signal` spoke by spoke.
        """
        k = np.asarray(k_fov, dtype=np.float64)
        n_spokes = k.shape[1]
        terms = [
            self._slab_terms(_three_rows(spoke_rows(k, s)), true_poses[s], estimated_poses[s])
            for s in range(n_spokes)
        ]
        groups: dict[bytes, list[int]] = {}
        for s, t in enumerate(terms):
            groups.setdefault(np.append(t.normal, t.z0_mm).tobytes(), []).append(s)
        out = np.empty((n_spokes, terms[0].k.shape[1] if terms else 0), dtype=np.complex128)
        for members in groups.values():
            first = terms[members[0]]
            k_all = np.concatenate([terms[s].k for s in members], axis=1)
            values = self.phantom.slab_signal(k_all, first.normal, first.z0_mm, self.profile)
            for s, part in zip(members, np.split(values, len(members)), strict=True):
                out[s] = self._norm * terms[s].finish(part)
        return out.reshape(k.shape[1:])

    def _slab_terms(
        self, flat: NDArray[np.float64], true_pose: Pose, estimated_pose: Pose
    ) -> _Slab:
        """What the slab integral of one spoke at FOV-frame ``flat`` (3, n) needs.

        When the estimate equals the true pose exactly, ``Q`` and ``delta``
        are the identity and zero themselves (not ``R^T R`` in floating point).
        """
        r, d = true_pose.rotation, true_pose.translation_mm
        r_hat, d_hat = estimated_pose.rotation, estimated_pose.translation_mm
        if np.array_equal(r, r_hat) and np.array_equal(d, d_hat):
            return _Slab(flat, np.array([0.0, 0.0, 1.0]), self.position_mm, None)
        q = r_hat.T @ r
        delta = r_hat.T @ (d - d_hat)
        normal = q[2, :]  # Q^T z_hat
        phase = np.exp(-2j * np.pi * (delta @ flat))
        return _Slab(q.T @ flat, normal, self.position_mm - delta[2], phase)


@dataclass(frozen=True)
class _Slab:
    """One spoke's slab integral: phantom-frame ``k`` (3, n), slab ``normal`` and centre
    ``z0_mm``, and the phase that multiplies it (None: none)."""

    k: NDArray[np.float64]
    normal: NDArray[np.float64]
    z0_mm: float
    phase: NDArray[np.complex128] | None

    def finish(self, slab: NDArray[np.complex128]) -> NDArray[np.complex128]:
        """The spoke's values from its slab integral."""
        return slab if self.phase is None else self.phase * slab


def _three_rows(flat: NDArray[np.float64]) -> NDArray[np.float64]:
    """``flat`` (2 or 3, n) with a zero third row when it has two (``k_z = 0``)."""
    if flat.shape[0] == 2:
        return np.vstack([flat, np.zeros((1, flat.shape[1]))])
    if flat.shape[0] != 3:
        raise ValueError(f"k_fov must have 2 or 3 rows, got {flat.shape[0]}")
    return flat


class MotionFreeSlice:
    """The motion-free slice of a 3D phantom as a 2D object (``kspace(kx, ky)``).

    The planar model applied to a 3D phantom (``physics: planar``) moves this
    slab-integrated slice rigidly in-plane and ignores through-plane motion,
    so its gold standard is the slice model's.
    """

    def __init__(self, physics: SlicePhysics) -> None:
        self.physics = physics

    def kspace(self, kx: NDArray[np.float64], ky: NDArray[np.float64]) -> NDArray[np.complex128]:
        """The motion-free slice's signal at in-plane ``(kx, ky)`` (cycles/mm)."""
        kx, ky = np.broadcast_arrays(np.asarray(kx, float), np.asarray(ky, float))
        identity = Pose.identity()
        return self.physics.signal(np.stack([kx, ky]), identity, identity)
