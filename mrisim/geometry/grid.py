"""The one image-grid convention of mrisim.

An image is ``N x N`` pixels over a square field of view ``fov_mm``; the pixel
size is ``D = fov_mm / N`` and ``N`` is even. Arrays are stored ``img[i, j]`` =
``img[y, x]`` (row, column), and pixel ``(i, j)`` has its centre at::

    x = (j - N/2) D,        y = (N/2 - 1 - i) D.

Row 0 is the top of the image (largest y), so matplotlib's default
``imshow(img)`` (``origin="upper"``) shows y up (``docs/conventions.md``). The point
``(0, 0)`` is the centre of pixel ``(N/2 - 1, N/2)``.

This choice makes both axis index ranges equal finufft's centred mode range
``-N/2 .. N/2 - 1``: the x mode of column ``j`` is ``j - N/2`` and the y mode of
row ``i`` is ``N/2 - 1 - i``. The mapping between an image and a finufft mode
array ``f[x_mode, y_mode]`` is therefore a flip and a transpose and needs no
phase correction (:func:`image_to_modes`, :func:`modes_to_image`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "check_matrix_size",
    "pixel_size_mm",
    "pixel_centres_mm",
    "pixel_grid_mm",
    "image_to_modes",
    "modes_to_image",
]


def check_matrix_size(n: int) -> int:
    """Return ``n`` as an int if it is a positive even matrix size, else raise ValueError."""
    if int(n) != n or n < 2 or int(n) % 2:
        raise ValueError(f"image matrix size must be a positive even integer, got {n!r}")
    return int(n)


def pixel_size_mm(n: int, fov_mm: float) -> float:
    """Pixel size ``D = fov_mm / n`` in mm."""
    n = check_matrix_size(n)
    if not fov_mm > 0:
        raise ValueError(f"fov_mm must be positive, got {fov_mm!r}")
    return float(fov_mm) / n


def pixel_centres_mm(n: int, fov_mm: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Pixel-centre coordinates of the grid.

    Parameters
    ----------
    n : int
        Matrix size (even).
    fov_mm : float
        Field of view (mm).

    Returns
    -------
    x_mm : ndarray, shape (n,)
        x of column ``j``: ``(j - n/2) D``, increasing.
    y_mm : ndarray, shape (n,)
        y of row ``i``: ``(n/2 - 1 - i) D``, decreasing (row 0 is the top).
    """
    d = pixel_size_mm(n, fov_mm)
    idx = np.arange(n, dtype=np.float64)
    x_mm = (idx - n / 2) * d
    y_mm = (n / 2 - 1 - idx) * d
    return x_mm, y_mm


def pixel_grid_mm(n: int, fov_mm: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Full ``(n, n)`` coordinate arrays ``x_mm[i, j]``, ``y_mm[i, j]`` of the pixel centres."""
    x_mm, y_mm = pixel_centres_mm(n, fov_mm)
    xx, yy = np.meshgrid(x_mm, y_mm, indexing="xy")
    return xx, yy


def image_to_modes(img: ArrayLike) -> NDArray:
    """Map ``img[y, x]`` to finufft's mode array ``f[x_mode, y_mode]`` (centred, modeord=0).

    ``f[a, b]`` holds x mode ``a - N/2`` and y mode ``b - N/2``; with this
    module's convention that is ``img[N - 1 - b, a]``, i.e. ``img[::-1, :].T``.
    The result is C-contiguous, as finufft wants.
    """
    arr = np.asarray(img)
    return np.ascontiguousarray(arr[::-1, :].T)


def modes_to_image(modes: ArrayLike) -> NDArray:
    """Inverse of :func:`image_to_modes`: ``f[x_mode, y_mode]`` to ``img[y, x]``."""
    arr = np.asarray(modes)
    return np.ascontiguousarray(arr.T[::-1, :])
