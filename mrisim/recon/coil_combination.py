"""Coil combination: one image from the images of every coil.

- ``sense``: SENSE at full sampling (Roemer's optimal combination) with the
  reference maps ``s`` and the noise correlation ``C``::

      x(r) = s(r)^H C^-1 x_c(r) / (s(r)^H C^-1 s(r)),

  which returns the object itself (complex, its intensity units) where the
  maps are right, and has the least noise of any unbiased linear combination.
  The maps are the coils' sensitivities at the reference pose, as a
  calibration scan before the motion would measure them: a head that moves
  through the coils makes them wrong, which no correction of the FOV undoes.
- ``rss``: the root sum of squares ``sqrt(sum_c |x_c|^2)``, magnitude only,
  weighted by the coils' combined sensitivity ``sqrt(sum_c |s_c|^2)``; it needs
  no maps.

Both are per pixel; with one coil and no maps, ``sense`` returns the image
unchanged.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["CombinationMethod", "combine_coils", "sense_weights"]

CombinationMethod = Literal["sense", "rss"]


def sense_weights(maps: ArrayLike, correlation: ArrayLike | None = None) -> NDArray[np.complex128]:
    """``u(r) = C^-1 s(r) / (s^H C^-1 s)``, (n_coils, ...): ``x = sum_c conj(u_c) x_c``."""
    s = np.asarray(maps, dtype=np.complex128)
    c = np.eye(s.shape[0]) if correlation is None else np.asarray(correlation, np.float64)
    cinv_s = np.tensordot(np.linalg.inv(c), s, axes=(1, 0))
    gain = np.real(np.sum(np.conj(s) * cinv_s, axis=0))
    return cinv_s / gain[None]


def combine_coils(
    coil_images: ArrayLike,
    *,
    method: CombinationMethod = "sense",
    weights: ArrayLike | None = None,
) -> NDArray:
    """One image from coil images (n_coils, n, n).

    Parameters
    ----------
    coil_images : array_like, shape (n_coils, n, n)
        Each coil's reconstruction.
    method : {"sense", "rss"}
        See the module docstring.
    weights : array_like, shape (n_coils, n, n), optional
        :func:`sense_weights` (required by ``sense``).

    Returns
    -------
    ndarray, shape (n, n)
        Complex for ``sense``, real for ``rss``.
    """
    x = np.asarray(coil_images)
    if method == "rss":
        return np.sqrt(np.sum(np.abs(x) ** 2, axis=0))
    if method == "sense":
        if weights is None:
            raise ValueError("SENSE combination needs the weights of the reference maps")
        return np.sum(np.conj(np.asarray(weights)) * x, axis=0)
    raise ValueError(f"coil combination must be 'sense' or 'rss', got {method!r}")
