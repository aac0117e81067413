"""Image and pose scores: NRMSE, SSIM, per-spoke pose errors, step times."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation
from skimage.metrics import structural_similarity

__all__ = ["nrmse", "ssim", "pose_errors", "summary", "step_time_summary"]


def nrmse(image: ArrayLike, gold: ArrayLike, *, mask: ArrayLike | None = None) -> float:
    """``||x - x_gold||_2 / ||x_gold||_2`` over complex values.

    Parameters
    ----------
    image, gold : array_like
        Reconstructions of the same shape (complex allowed).
    mask : array_like of bool, optional
        Restrict both norms to these pixels; default the whole image.
    """
    x = np.asarray(image)
    g = np.asarray(gold)
    if x.shape != g.shape:
        raise ValueError(f"shape mismatch: {x.shape} vs {g.shape}")
    if mask is not None:
        m = np.asarray(mask, dtype=bool)
        x, g = x[m], g[m]
    denom = np.linalg.norm(g)
    if denom == 0:
        raise ValueError("the gold standard is zero: NRMSE is undefined")
    return float(np.linalg.norm(x - g) / denom)


def ssim(image: ArrayLike, gold: ArrayLike) -> float:
    """SSIM of the magnitude images (scikit-image), data range from the gold standard."""
    x = np.abs(np.asarray(image))
    g = np.abs(np.asarray(gold))
    data_range = float(g.max() - g.min()) or 1.0
    return float(structural_similarity(x, g, data_range=data_range))


def pose_errors(
    rotation_hat: NDArray[np.float64],
    translation_hat_mm: NDArray[np.float64],
    rotation_true: NDArray[np.float64],
    translation_true_mm: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Per-spoke pose errors.

    Parameters
    ----------
    rotation_hat, rotation_true : ndarray, shape (n, 3, 3)
    translation_hat_mm, translation_true_mm : ndarray, shape (n, 3)

    Returns
    -------
    rot_err_deg : ndarray, shape (n,)
        Angle of ``R_hat^T R`` (degrees).
    trans_err_mm : ndarray, shape (n,)
        ``|d - d_hat|`` (mm).
    """
    rel = np.einsum("nji,njk->nik", rotation_hat, rotation_true)
    # The rotation vector's norm, not arccos of the trace: arccos loses half the
    # digits near zero, where the errors of interest are.
    rot_err_deg = np.degrees(Rotation.from_matrix(rel).magnitude())
    trans_err_mm = np.linalg.norm(translation_true_mm - translation_hat_mm, axis=1)
    return rot_err_deg, trans_err_mm


def summary(values: ArrayLike) -> dict[str, float]:
    """``{"mean": ..., "max": ...}`` of a per-spoke error."""
    v = np.asarray(values, dtype=np.float64)
    return {"mean": float(v.mean()), "max": float(v.max())}


def step_time_summary(step_ms: ArrayLike) -> dict[str, float]:
    """``{"median": ..., "p95": ...}`` of per-spoke estimator times (ms)."""
    v = np.asarray(step_ms, dtype=np.float64)
    return {"median": float(np.median(v)), "p95": float(np.percentile(v, 95))}
