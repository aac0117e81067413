"""ISMRMRD (MRD version 1, HDF5) raw data of a run: one file per estimator and the gold standard.

Each file holds the group ``dataset`` with (field by field, with its source
in the MRD specification, in ``docs/exports.md``):

- **the XML header**: encoded space ``(n_readout, N, 1)`` over
  ``(oversampling FOV, FOV, T)`` mm and recon space ``(N, N, 1)`` over
  ``(FOV, FOV, T)`` mm, ``T`` the slab thickness with slice physics (the
  pixel size ``D`` for a planar 2D object, which has none); trajectory
  ``radial``; encoding limits over the readout and the spokes;
  ``sequenceParameters.TR`` the spoke time (ms);
  ``acquisitionSystemInformation`` with ``receiverChannels`` and one
  ``coilLabel`` per channel; ``measurementInformation.patientPosition``
  ``HFS`` (:data:`mrisim.export.frames.PATIENT_POSITION`, the position the
  frame map assumes); user parameters ``ordering``, ``trajectory_scaling``,
  ``estimator``, ``frame``, ``sensitivity_maps`` (strings) and
  ``slab_position_mm``, ``slab_thickness_mm``, ``noise_sigma`` (doubles);
- **a noise scan** first, with coils or thermal noise:
  :data:`NOISE_READOUTS` acquisitions flagged ``ACQ_IS_NOISE_MEASUREMENT``, all
  channels, no trajectory, whose samples have the sample covariance
  ``N N^H / m`` (``N`` the channels x samples of all of them, ``m`` the sample
  count) equal to the receive chain's noise covariance ``2 sigma^2 C``
  exactly (``C`` the channels' correlation, the one the SENSE combination
  uses; ``C`` itself for a noise-free run, ``noise_sigma`` 0): drawn at
  random and then whitened and coloured (:func:`noise_scan`);
- **one acquisition per spoke**, every channel (``active_channels =
  available_channels`` = the coil count, ``channel_mask`` their bits):
  ``data`` the spoke's k-space as recorded (complex64, results.h5's values
  to single precision); ``traj`` (n_readout, 2) the nominal sample
  coordinates along ``read_dir`` and ``phase_dir`` in **cycles per pixel**
  (``k D``, in ``[-0.5, 0.5)``); ``center_sample = n_readout / 2``;
  ``idx.kspace_encode_step_1`` the spoke index; ``acquisition_time_stamp``
  the spoke time in ticks of :data:`TIME_STAMP_TICK_S` (exact seconds in
  ``user_float[0]``); ``position`` the centre of the slab the scanner
  excited for the spoke and ``read_dir``/``phase_dir``/``slice_dir`` the axes
  of its FOV frame, in patient LPS (:func:`mrisim.export.frames.mrd_geometry`);
  first and last in slice, last in measurement flags;
- with coils, **the reference sensitivity maps** of the SENSE combination as
  one MRD image ``dataset/sensitivity_maps`` (complex, one channel per coil,
  ``data[c, 0, v, u]`` the map of coil ``c`` at the pixel ``u`` along
  ``read_dir`` and ``v`` along ``phase_dir``, at the reference FOV).

An image pixel ``(u, v)`` of the recon space lies at ``position + (u - N/2)
D read_dir + (v - N/2) D phase_dir``: the k-space centre sample's convention
(the MRD does not say which pixel of an even matrix is at ``position``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import ismrmrd
import ismrmrd.xsd as xsd
import numpy as np
from numpy.typing import ArrayLike, NDArray

from mrisim.export.frames import PATIENT_POSITION, MrdGeometry, mrd_geometry

__all__ = [
    "FRAME_NOTE",
    "MAPS_IMAGE",
    "NOISE_READOUTS",
    "TIME_STAMP_TICK_S",
    "MrdEncoding",
    "header",
    "noise_scan",
    "write_ismrmrd",
]

#: One tick of ``acquisition_time_stamp`` (s).
TIME_STAMP_TICK_S = 2.5e-3

#: Readouts of the noise scan (each ``n_readout`` samples of every channel).
NOISE_READOUTS = 8

#: The MRD image that holds the reference sensitivity maps.
MAPS_IMAGE = "sensitivity_maps"

#: The ``frame`` user parameter: what the geometry fields are in.
FRAME_NOTE = (
    "position and directions in patient LPS relative to isocentre; "
    "mrisim scanner frame x = right, y = anterior, z = superior (head-first supine): "
    "LPS = (-x, -y, z)"
)

#: 1.5 T, the proton frequency the header states (mrisim models no field).
_LARMOR_HZ = 63_870_000
_FIELD_T = 1.5


@dataclass(frozen=True)
class MrdEncoding:
    """What every file of a run shares: matrix, FOV, timing, slab and receiver.

    Attributes
    ----------
    run_name : str
        The run's name (``measurementInformation.protocolName``).
    n : int
        Image matrix size N.
    fov_mm : float
        Field of view (mm).
    oversampling : int
        Readout oversampling.
    tr_ms : float
        Time between spokes (ms).
    ordering : str
        Spoke ordering.
    slab_position_mm : float
        ``z0``: the slab centre along the FOV frame's z (0 for a planar 2D object).
    slab_thickness_mm : float or None
        The slab's thickness; None: a planar 2D object (the pixel size stands in).
    coil_names : tuple of str
        One label per receive channel.
    noise_covariance : ndarray, shape (n_coils, n_coils), or None
        ``E[n n^H]`` that the noise scan reproduces; None: no noise scan.
    noise_sigma : float
        The k-space noise of the imaging data, per real component (0: noise-free).
    maps : ndarray, shape (n_coils, n, n), or None
        The reference sensitivity maps on the image grid (``img[y, x]``); None: one coil.
    seed : int
        Seed of the noise scan's draw.
    """

    run_name: str
    n: int
    fov_mm: float
    oversampling: int
    tr_ms: float
    ordering: str
    slab_position_mm: float = 0.0
    slab_thickness_mm: float | None = None
    coil_names: tuple[str, ...] = ("uniform",)
    noise_covariance: NDArray[np.complex128] | None = None
    noise_sigma: float = 0.0
    maps: NDArray[np.complex128] | None = None
    seed: int = 0

    @property
    def n_coils(self) -> int:
        """Receive channels."""
        return len(self.coil_names)

    @property
    def n_readout(self) -> int:
        """Samples per spoke."""
        return self.oversampling * self.n

    @property
    def pixel_mm(self) -> float:
        """Pixel size D (mm)."""
        return self.fov_mm / self.n

    @property
    def thickness_mm(self) -> float:
        """The FOV in z: the slab thickness, or the pixel size for a planar 2D object."""
        return self.pixel_mm if self.slab_thickness_mm is None else self.slab_thickness_mm


def header(encoding: MrdEncoding, *, n_spokes: int, label: str) -> xsd.ismrmrdHeader:
    """The XML header of one file (see the module docstring)."""
    e = encoding
    z_mm = e.thickness_mm
    space = xsd.encodingSpaceType(
        matrixSize=xsd.matrixSizeType(x=e.n_readout, y=e.n, z=1),
        fieldOfView_mm=xsd.fieldOfViewMm(x=e.oversampling * e.fov_mm, y=e.fov_mm, z=z_mm),
    )
    recon = xsd.encodingSpaceType(
        matrixSize=xsd.matrixSizeType(x=e.n, y=e.n, z=1),
        fieldOfView_mm=xsd.fieldOfViewMm(x=e.fov_mm, y=e.fov_mm, z=z_mm),
    )
    limits = xsd.encodingLimitsType(
        kspace_encoding_step_0=xsd.limitType(
            minimum=0, maximum=e.n_readout - 1, center=e.n_readout // 2
        ),
        kspace_encoding_step_1=xsd.limitType(minimum=0, maximum=n_spokes - 1, center=0),
    )
    strings = {
        "ordering": e.ordering,
        "trajectory_scaling": "cycles_per_pixel",
        "estimator": label,
        "frame": FRAME_NOTE,
        "sensitivity_maps": MAPS_IMAGE if e.maps is not None else "none (one uniform coil)",
    }
    doubles = {
        "slab_position_mm": e.slab_position_mm,
        "slab_thickness_mm": z_mm,
        "noise_sigma": e.noise_sigma,
    }
    params = xsd.userParameterStringType
    return xsd.ismrmrdHeader(
        measurementInformation=xsd.measurementInformationType(
            patientPosition=xsd.patientPositionType(PATIENT_POSITION),
            protocolName=e.run_name,
            seriesDescription=label,
        ),
        acquisitionSystemInformation=xsd.acquisitionSystemInformationType(
            systemVendor="mrisim (simulated)",
            systemFieldStrength_T=_FIELD_T,
            relativeReceiverNoiseBandwidth=1.0,
            receiverChannels=e.n_coils,
            coilLabel=[
                xsd.coilLabelType(coilNumber=i, coilName=name)
                for i, name in enumerate(e.coil_names)
            ],
        ),
        experimentalConditions=xsd.experimentalConditionsType(H1resonanceFrequency_Hz=_LARMOR_HZ),
        encoding=[
            xsd.encodingType(
                encodedSpace=space,
                reconSpace=recon,
                encodingLimits=limits,
                trajectory=xsd.trajectoryType.RADIAL,
            )
        ],
        sequenceParameters=xsd.sequenceParametersType(TR=[float(e.tr_ms)]),
        userParameters=xsd.userParametersType(
            userParameterString=[params(name=k, value=v) for k, v in strings.items()],
            userParameterDouble=[
                xsd.userParameterDoubleType(name=k, value=float(v)) for k, v in doubles.items()
            ],
        ),
    )


def noise_scan(
    covariance: ArrayLike, n_samples: int, rng: np.random.Generator
) -> NDArray[np.complex128]:
    """Noise samples (n_coils, n_samples) whose sample covariance ``N N^H / m`` is ``covariance``.

    Complex Gaussian draws ``X``, whitened by their own sample covariance ``S``
    and coloured by ``covariance``: ``N = L_cov L_S^-1 X`` (``L`` Cholesky
    factors), so ``N N^H / m = L_cov L_cov^H`` exactly.
    """
    cov = np.asarray(covariance, dtype=np.complex128)
    n_coils = cov.shape[0]
    if n_samples < n_coils:
        raise ValueError(f"a noise scan of {n_coils} channels needs at least {n_coils} samples")
    x = rng.standard_normal((n_coils, n_samples)) + 1j * rng.standard_normal((n_coils, n_samples))
    sample = x @ x.conj().T / n_samples
    white = np.linalg.solve(np.linalg.cholesky(sample), x)
    return np.linalg.cholesky(cov) @ white


def write_ismrmrd(
    path: Path,
    encoding: MrdEncoding,
    *,
    label: str,
    kspace: ArrayLike,
    kx: ArrayLike,
    ky: ArrayLike,
    spoke_times_s: ArrayLike,
    fov_rotation: ArrayLike,
    fov_translation_mm: ArrayLike,
) -> None:
    """Write one file (see the module docstring).

    Parameters
    ----------
    path : Path
        The new file.
    encoding : MrdEncoding
        What the run's files share.
    label : str
        The estimator (``gold`` for the gold standard), as the header names it.
    kspace : array_like
        (n_spokes, n_readout) with one coil, (n_coils, n_spokes, n_readout) with coils.
    kx, ky : array_like, shape (n_spokes, n_readout)
        Nominal sample coordinates in the FOV frame (cycles/mm).
    spoke_times_s : array_like, shape (n_spokes,)
        Spoke times (s).
    fov_rotation, fov_translation_mm : array_like, shapes (n_spokes, 3, 3), (n_spokes, 3)
        The FOV frame the scanner applied before each spoke (scanner frame).
    """
    k = np.asarray(kspace)
    k = k[None] if k.ndim == 2 else k
    n_coils, n_spokes, n_read = k.shape
    if n_coils != encoding.n_coils:
        raise ValueError(f"k-space has {n_coils} channels, the encoding {encoding.n_coils}")
    geometry = mrd_geometry(fov_rotation, fov_translation_mm, encoding.slab_position_mm)
    reference = mrd_geometry(np.eye(3), np.zeros(3), encoding.slab_position_mm)
    traj = np.stack([np.asarray(kx), np.asarray(ky)], axis=-1) * encoding.pixel_mm
    times = np.asarray(spoke_times_s, dtype=np.float64)
    dset = ismrmrd.Dataset(str(path), "dataset", create_if_needed=True)
    try:
        dset.write_xml_header(xsd.ToXML(header(encoding, n_spokes=n_spokes, label=label)))
        counter = 0
        if encoding.noise_covariance is not None:
            rng = np.random.default_rng(encoding.seed)
            noise = noise_scan(encoding.noise_covariance, NOISE_READOUTS * n_read, rng)
            for block in np.split(noise, NOISE_READOUTS, axis=1):
                acq = _acquisition(block, None, reference, 0, counter)
                acq.set_flag(ismrmrd.ACQ_IS_NOISE_MEASUREMENT)
                dset.append_acquisition(acq)
                counter += 1
        for s in range(n_spokes):
            acq = _acquisition(k[:, s, :], traj[s], geometry, s, counter)
            acq.idx.kspace_encode_step_1 = s
            acq.acquisition_time_stamp = int(round(times[s] / TIME_STAMP_TICK_S))
            acq.user_float[0] = float(times[s])
            if s == 0:
                acq.set_flag(ismrmrd.ACQ_FIRST_IN_SLICE)
            if s == n_spokes - 1:
                acq.set_flag(ismrmrd.ACQ_LAST_IN_SLICE)
                acq.set_flag(ismrmrd.ACQ_LAST_IN_MEASUREMENT)
            dset.append_acquisition(acq)
            counter += 1
        if encoding.maps is not None:
            dset.append_image(MAPS_IMAGE, _maps_image(encoding, reference))
    finally:
        dset.close()


def _acquisition(
    data: NDArray, traj: NDArray | None, geometry: MrdGeometry, index: int, counter: int
) -> ismrmrd.Acquisition:
    """One readout of every channel, with its geometry (row ``index`` of ``geometry``)."""
    n_coils, n_read = data.shape
    acq = ismrmrd.Acquisition.from_array(
        data.astype(np.complex64),
        None if traj is None else np.asarray(traj, dtype=np.float32),
    )
    acq.version = 1
    acq.center_sample = n_read // 2
    acq.scan_counter = counter
    for c in range(n_coils):
        acq.channel_mask[c // 64] |= 1 << (c % 64)
    acq.position[:] = geometry.position_mm[index]
    acq.read_dir[:] = geometry.read_dir[index]
    acq.phase_dir[:] = geometry.phase_dir[index]
    acq.slice_dir[:] = geometry.slice_dir[index]
    return acq


def _maps_image(encoding: MrdEncoding, reference: MrdGeometry) -> ismrmrd.Image:
    """The reference maps as one complex MRD image, a channel per coil, at the reference FOV."""
    maps = np.asarray(encoding.maps)
    data = maps[:, ::-1, :][:, None].astype(np.complex64)  # [c, 0, v, u] = maps[c, N-1-v, u]
    image = ismrmrd.Image.from_array(np.ascontiguousarray(data))
    image.image_type = ismrmrd.IMTYPE_COMPLEX
    image.image_series_index = 1
    image.field_of_view[:] = (encoding.fov_mm, encoding.fov_mm, encoding.thickness_mm)
    image.position[:] = reference.position_mm[0]
    image.read_dir[:] = reference.read_dir[0]
    image.phase_dir[:] = reference.phase_dir[0]
    image.slice_dir[:] = reference.slice_dir[0]
    image.meta = {"ImageComment": "mrisim reference coil sensitivity maps (SENSE)"}
    return image
