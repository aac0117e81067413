"""Reading the exports with the field's own readers only (ismrmrd, numpy), for the export tests.

Nothing here imports mrisim: the files are read, and reconstructed, from what
the MRD specification (``ismrmrd`` repository, ``doc/mrd_raw_data.md``) and
docs/exports.md say they hold.
"""

from __future__ import annotations

from dataclasses import dataclass

import ismrmrd
import ismrmrd.xsd
import numpy as np

#: LPS from RAS (and back): flip the first two axes.
FLIP_XY = np.diag([-1.0, -1.0, 1.0])


@dataclass
class MrdFile:
    """One file: its header, noise readouts, imaging readouts and image groups."""

    header: object
    noise: list
    spokes: list
    maps: np.ndarray | None  # (n_coils, n, n) as img[y, x], or None
    maps_image: object | None

    def user_double(self, name: str) -> float:
        return next(
            p.value for p in self.header.userParameters.userParameterDouble if p.name == name
        )

    def user_string(self, name: str) -> str:
        return next(
            p.value for p in self.header.userParameters.userParameterString if p.name == name
        )

    @property
    def noise_covariance(self) -> np.ndarray:
        """``N N^H / m`` over every sample of every noise readout (channels x channels)."""
        samples = np.concatenate([a.data for a in self.noise], axis=1).astype(np.complex128)
        return samples @ samples.conj().T / samples.shape[1]


def read_mrd(path) -> MrdFile:
    """Every acquisition and the ``sensitivity_maps`` image (if any) of an ISMRMRD file."""
    dset = ismrmrd.Dataset(str(path), "dataset", create_if_needed=False)
    try:
        hdr = ismrmrd.xsd.CreateFromDocument(dset.read_xml_header())
        acqs = [dset.read_acquisition(i) for i in range(dset.number_of_acquisitions())]
        maps = image = None
        if "sensitivity_maps" in dset.list():
            image = dset.read_image("sensitivity_maps", 0)
            data = np.asarray(image.data)  # [c, 0, v, u]: u along read_dir, v along phase_dir
            maps = data[:, 0, ::-1, :].astype(np.complex128)  # img[y, x], row 0 the top
    finally:
        dset.close()
    noise = [a for a in acqs if a.is_flag_set(ismrmrd.ACQ_IS_NOISE_MEASUREMENT)]
    spokes = [a for a in acqs if not a.is_flag_set(ismrmrd.ACQ_IS_NOISE_MEASUREMENT)]
    return MrdFile(hdr, noise, spokes, maps, image)


def ramp_weights(kx, ky, n_spokes):
    """docs/conventions.md's ramp: |k| dk pi / n_spokes, the centre sample with |k| -> dk/6."""
    dk = np.hypot(kx[0, 1] - kx[0, 0], ky[0, 1] - ky[0, 0])
    kr = np.hypot(kx, ky)
    return np.where(kr < dk / 2, dk / 6, kr) * dk * np.pi / n_spokes


def nudft_adjoint(kx, ky, data, weights, n, d_mm):
    """Brute-force sum_p w_p y_p exp(+i 2 pi k_p . r) at the pixel centres, as img[y, x].

    Pixel (i, j) is at x = (j - n/2) D, y = (n/2 - 1 - i) D (docs/conventions.md).
    """
    idx = np.arange(n)
    x = (idx - n / 2) * d_mm
    y = (n / 2 - 1 - idx) * d_mm
    kx, ky, wy = kx.ravel(), ky.ravel(), (weights * data).ravel()
    ex = np.exp(2j * np.pi * np.outer(x, kx))  # (n_x, p)
    ey = np.exp(2j * np.pi * np.outer(y, ky))  # (n_y, p)
    return (ey * wy) @ ex.T  # [i, j] = sum_p ey[i, p] w_p y_p ex[j, p]


def sense(coil_images, maps, covariance):
    """x = s^H C^-1 x_c / (s^H C^-1 s) per pixel."""
    cinv = np.linalg.inv(covariance)
    cinv_s = np.tensordot(cinv, maps, axes=(1, 0))
    num = np.sum(np.conj(cinv_s) * coil_images, axis=0)  # C^-1 Hermitian: (C^-1 s)^H x
    den = np.real(np.sum(np.conj(maps) * cinv_s, axis=0))
    return num / den


def lps_axcode(direction) -> str:
    """The patient axis a direction cosine (LPS) points along most: L/R, P/A, S/I."""
    v = np.asarray(direction, dtype=float)
    i = int(np.argmax(np.abs(v)))
    return ("LPS" if v[i] > 0 else "RAI")[i]
