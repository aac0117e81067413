"""ISMRMRD (version 1 HDF5) raw data of a run: one file per estimator and the gold standard.

Each file ``NAME.h5`` holds the group ``dataset`` with the XML header and one
acquisition per spoke (read by the ``ismrmrd`` package, BART, Gadgetron and
mrpro):

- **XML header:** encoded space = the readout-oversampled matrix
  ``(n_readout, N, 1)`` over ``(oversampling FOV, FOV, D)`` mm, recon space
  ``(N, N, 1)`` over ``(FOV, FOV, D)`` mm (D = FOV / N; the planar model has
  no slice thickness, D stands in for it), trajectory ``radial``, encoding
  limits over the spokes, ``sequenceParameters.TR`` the spoke time in ms, and
  user parameters ``ordering``, ``trajectory_scaling``, ``estimator``.
- **Acquisitions** (one channel, ``number_of_samples = n_readout``,
  ``center_sample = n_readout / 2``, ``idx.kspace_encode_step_1`` = spoke
  index): ``data`` the spoke's k-space as mrisim recorded it (complex64, the
  values of results.h5 to single precision); ``traj`` (n_readout, 2) the
  nominal sample coordinates in **cycles per pixel**, ``k D`` with k in
  cycles/mm, so they run over ``[-0.5, 0.5)`` (the normalisation Gadgetron's
  non-Cartesian gadgets and mrpro's KTrajectory expect; multiply by N for
  BART's units of 1/FOV); ``acquisition_time_stamp`` the spoke time in ticks
  of 2.5 ms (the ISMRMRD/Siemens clock; the exact time in seconds is also in
  ``user_float[0]``); and the FOV update the scanner applied before the
  spoke: ``read_dir``, ``phase_dir``, ``slice_dir`` the columns of the
  estimator's ``R_hat`` (the rotated x, y, z gradient axes) and ``position``
  its ``d_hat`` in mm (identity and zero for the gold standard). The planar
  model applies only the in-plane part of that update; the full 3D pose the
  estimator returned is what is stored.
"""

from __future__ import annotations

from pathlib import Path

import ismrmrd
import ismrmrd.xsd as xsd
import numpy as np
from numpy.typing import NDArray

__all__ = ["TIME_STAMP_TICK_S", "write_ismrmrd", "header"]

#: One tick of ``acquisition_time_stamp`` (s).
TIME_STAMP_TICK_S = 2.5e-3


def header(
    *,
    n: int,
    fov_mm: float,
    oversampling: int,
    n_spokes: int,
    tr_ms: float,
    ordering: str,
    label: str,
) -> xsd.ismrmrdHeader:
    """The XML header of a run's file."""
    d_mm = fov_mm / n
    n_read = oversampling * n
    encoded = xsd.encodingSpaceType(
        matrixSize=xsd.matrixSizeType(x=n_read, y=n, z=1),
        fieldOfView_mm=xsd.fieldOfViewMm(x=oversampling * fov_mm, y=fov_mm, z=d_mm),
    )
    recon = xsd.encodingSpaceType(
        matrixSize=xsd.matrixSizeType(x=n, y=n, z=1),
        fieldOfView_mm=xsd.fieldOfViewMm(x=fov_mm, y=fov_mm, z=d_mm),
    )
    limits = xsd.encodingLimitsType(
        kspace_encoding_step_0=xsd.limitType(minimum=0, maximum=n_read - 1, center=n_read // 2),
        kspace_encoding_step_1=xsd.limitType(minimum=0, maximum=n_spokes - 1, center=0),
    )
    encoding = xsd.encodingType(
        encodedSpace=encoded,
        reconSpace=recon,
        encodingLimits=limits,
        trajectory=xsd.trajectoryType.RADIAL,
    )
    params = xsd.userParametersType(
        userParameterString=[
            xsd.userParameterStringType(name="ordering", value=ordering),
            xsd.userParameterStringType(name="trajectory_scaling", value="cycles_per_pixel"),
            xsd.userParameterStringType(name="estimator", value=label),
        ]
    )
    return xsd.ismrmrdHeader(
        experimentalConditions=xsd.experimentalConditionsType(H1resonanceFrequency_Hz=63_870_000),
        encoding=[encoding],
        sequenceParameters=xsd.sequenceParametersType(TR=[float(tr_ms)]),
        userParameters=params,
    )


def write_ismrmrd(
    path: Path,
    *,
    kspace: NDArray[np.complex128],
    kx: NDArray[np.float64],
    ky: NDArray[np.float64],
    spoke_times_s: NDArray[np.float64],
    rotation_hat: NDArray[np.float64],
    translation_hat_mm: NDArray[np.float64],
    n: int,
    fov_mm: float,
    oversampling: int,
    tr_ms: float,
    ordering: str,
    label: str,
) -> None:
    """Write one acquisition per spoke to ``path`` (see the module docstring)."""
    n_spokes, n_read = kspace.shape
    d_mm = fov_mm / n
    dset = ismrmrd.Dataset(str(path), "dataset", create_if_needed=True)
    try:
        hdr = header(
            n=n, fov_mm=fov_mm, oversampling=oversampling, n_spokes=n_spokes, tr_ms=tr_ms,
            ordering=ordering, label=label,
        )  # fmt: skip
        dset.write_xml_header(xsd.ToXML(hdr))
        for s in range(n_spokes):
            traj = np.column_stack([kx[s], ky[s]]) * d_mm
            acq = ismrmrd.Acquisition.from_array(
                kspace[s].astype(np.complex64)[None, :], traj.astype(np.float32)
            )
            acq.version = 1
            acq.center_sample = n_read // 2
            acq.scan_counter = s
            acq.idx.kspace_encode_step_1 = s
            acq.acquisition_time_stamp = int(round(spoke_times_s[s] / TIME_STAMP_TICK_S))
            acq.user_float[0] = float(spoke_times_s[s])
            r = rotation_hat[s]
            acq.read_dir[:] = r[:, 0]
            acq.phase_dir[:] = r[:, 1]
            acq.slice_dir[:] = r[:, 2]
            acq.position[:] = translation_hat_mm[s]
            if s == 0:
                acq.set_flag(ismrmrd.ACQ_FIRST_IN_SLICE)
            if s == n_spokes - 1:
                acq.set_flag(ismrmrd.ACQ_LAST_IN_SLICE)
                acq.set_flag(ismrmrd.ACQ_LAST_IN_MEASUREMENT)
            dset.append_acquisition(acq)
    finally:
        dset.close()
