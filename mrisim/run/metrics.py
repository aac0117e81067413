"""Image and pose scores: NRMSE, SSIM, per-spoke pose errors, step times, and the
one record of an estimator's scores (:class:`EstimatorMetrics`) that
``metrics.json``, the sweep tables and every printed table are written from."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from mrisim.geometry.so3 import relative_angles_deg

__all__ = [
    "nrmse",
    "ssim",
    "pose_errors",
    "summary",
    "step_time_summary",
    "EstimatorMetrics",
    "HybridMetrics",
    "METRIC_COLUMNS",
    "HYBRID_COLUMNS",
    "metrics_table",
    "PAPER_NRMSE",
    "object_support",
    "ScoreMask",
    "ImageScorer",
    "OBJECT_THRESHOLD",
]

#: The object's support: gold-standard magnitude above this fraction of its maximum,
#: holes filled (:func:`object_support`).
OBJECT_THRESHOLD = 0.1

#: NRMSE reported by Erem et al. for their simulated Experiment 2: the reference the
#: reports (results/README.md, the robustness study's ranking) compare with.
PAPER_NRMSE = {"hankel": 0.08, "static": 0.10, "ukf": 0.13}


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


def ssim(image: ArrayLike, gold: ArrayLike, *, mask: ArrayLike | None = None) -> float:
    """SSIM of the magnitude images (scikit-image), data range from the gold standard.

    With ``mask``, the mean of scikit-image's SSIM map over the masked pixels
    (the map is computed on the whole image, so each pixel's window sees its
    neighbours); without, scikit-image's mean over the image.
    """
    from skimage.metrics import structural_similarity  # imported when scoring, not to validate

    x = np.abs(np.asarray(image))
    g = np.abs(np.asarray(gold))
    data_range = float(g.max() - g.min()) or 1.0
    if mask is None:
        return float(structural_similarity(x, g, data_range=data_range))
    _, smap = structural_similarity(x, g, data_range=data_range, full=True)
    m = np.asarray(mask, dtype=bool)
    if not m.any():
        raise ValueError("the score mask is empty: SSIM is undefined")
    return float(smap[m].mean())


def object_support(gold: ArrayLike, *, threshold: float = OBJECT_THRESHOLD) -> NDArray[np.bool_]:
    """Pixels of the object: ``|gold| > threshold * max |gold|``, with enclosed holes filled."""
    g = np.abs(np.asarray(gold))
    return ndimage.binary_fill_holes(g > threshold * g.max())


@dataclass(frozen=True)
class ImageScorer:
    """NRMSE and SSIM inside a mask (None: the whole FOV), and per named region.

    Attributes
    ----------
    mask : ndarray of bool or None
    regions : dict of str to ndarray of bool
        Region masks (intersected with ``mask`` when scoring).
    """

    mask: NDArray[np.bool_] | None = None
    regions: Mapping[str, NDArray[np.bool_]] = field(default_factory=dict)

    def nrmse(self, image: ArrayLike, gold: ArrayLike) -> float:
        """:func:`nrmse` inside the mask."""
        return nrmse(image, gold, mask=self.mask)

    def ssim(self, image: ArrayLike, gold: ArrayLike) -> float:
        """:func:`ssim` inside the mask."""
        return ssim(image, gold, mask=self.mask)

    def by_region(self, image: ArrayLike, gold: ArrayLike) -> dict[str, dict[str, float]]:
        """``{region: {"nrmse": ..., "ssim": ...}}`` inside each region (and the mask)."""
        out = {}
        for name, region in self.regions.items():
            m = region if self.mask is None else region & self.mask
            if m.any():
                out[name] = {"nrmse": nrmse(image, gold, mask=m), "ssim": ssim(image, gold, mask=m)}
        return out


@dataclass(frozen=True)
class ScoreMask:
    """Where a run scores its images (``metrics.mask`` of a scenario).

    Attributes
    ----------
    rule : {"none", "object", "file"}
        The whole FOV; the gold standard's :func:`object_support`; or ``file_mask``.
    file_mask : ndarray of bool, optional
        The mask read from a file (``rule == "file"``).
    regions : dict of str to ndarray of bool
        Named region masks scored separately (the tissue classes of ``mni152``).
    """

    rule: str = "none"
    file_mask: NDArray[np.bool_] | None = None
    regions: Mapping[str, NDArray[np.bool_]] = field(default_factory=dict)

    def scorer(self, gold: ArrayLike) -> ImageScorer:
        """The :class:`ImageScorer` of this rule for the run's gold standard."""
        if self.rule == "object":
            mask = object_support(gold)
        elif self.rule == "file":
            mask = self.file_mask
        else:
            mask = None
        return ImageScorer(mask=mask, regions=dict(self.regions))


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
    rot_err_deg = relative_angles_deg(rotation_hat, rotation_true)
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


@dataclass(frozen=True)
class HybridMetrics:
    """The scores of an estimator's hybrid (prospective + retrospective) correction.

    Attributes
    ----------
    nrmse, ssim : float
        Image scores of the hybrid reconstruction against the gold standard.
    rot_err_mean_deg, trans_err_mean_mm : float
        Mean over spokes of the retrospective pose's error against the truth
        (angle of ``R_s^T R`` in deg, ``|d - d_s|`` in mm, 3D).
    through_plane_mean_deg, through_plane_max_deg : float
        Mean and maximum over spokes of the estimated residual through-plane
        rotation left uncorrected (deg; :mod:`mrisim.recon.spoke_correction`).
    through_plane_mean_mm, through_plane_max_mm : float
        The same for the through-plane shift (mm).
    reacquired_spokes : int
        Spokes reacquired at the end of the scan.
    added_scan_time_s : float
        The scan time they added (s).
    smooth_ms_per_spoke, pass_ms_per_spoke : float
        Wall time of the smoothing, and of the whole retrospective pass
        (smoothing, correction, density weights, reconstruction; reacquired
        spokes excluded), divided by the number of spokes (ms).
    smoother : str
        ``"estimator"`` (its own ``smooth``), ``"generic"`` or ``"truth"``.
    """

    nrmse: float
    ssim: float
    rot_err_mean_deg: float
    trans_err_mean_mm: float
    through_plane_mean_deg: float
    through_plane_max_deg: float
    through_plane_mean_mm: float
    through_plane_max_mm: float
    reacquired_spokes: int
    added_scan_time_s: float
    smooth_ms_per_spoke: float
    pass_ms_per_spoke: float
    smoother: str

    def to_json(self) -> dict[str, Any]:
        """The ``"hybrid"`` entry of ``metrics.json`` (docs/results.md)."""
        return {
            "nrmse": self.nrmse,
            "ssim": self.ssim,
            "rot_err_deg": {"mean": self.rot_err_mean_deg},
            "trans_err_mm": {"mean": self.trans_err_mean_mm},
            "through_plane_residual": {
                "mean_deg": self.through_plane_mean_deg,
                "max_deg": self.through_plane_max_deg,
                "mean_mm": self.through_plane_mean_mm,
                "max_mm": self.through_plane_max_mm,
            },
            "reacquired_spokes": self.reacquired_spokes,
            "added_scan_time_s": self.added_scan_time_s,
            "ms_per_spoke": {"smooth": self.smooth_ms_per_spoke, "pass": self.pass_ms_per_spoke},
            "smoother": self.smoother,
        }

    @classmethod
    def from_json(cls, entry: Mapping[str, Any]) -> HybridMetrics:
        """Inverse of :meth:`to_json`."""
        tp = entry["through_plane_residual"]
        return cls(
            nrmse=entry["nrmse"],
            ssim=entry["ssim"],
            rot_err_mean_deg=entry["rot_err_deg"]["mean"],
            trans_err_mean_mm=entry["trans_err_mm"]["mean"],
            through_plane_mean_deg=tp["mean_deg"],
            through_plane_max_deg=tp["max_deg"],
            through_plane_mean_mm=tp["mean_mm"],
            through_plane_max_mm=tp["max_mm"],
            reacquired_spokes=entry["reacquired_spokes"],
            added_scan_time_s=entry["added_scan_time_s"],
            smooth_ms_per_spoke=entry["ms_per_spoke"]["smooth"],
            pass_ms_per_spoke=entry["ms_per_spoke"]["pass"],
            smoother=entry["smoother"],
        )

    def to_row(self) -> dict[str, float]:
        """The :data:`HYBRID_COLUMNS` of a flat row."""
        return {
            f"hybrid_{f.name}": getattr(self, f.name) for f in fields(self) if f.name != "smoother"
        }


#: Columns a flat row gains with a hybrid record (:meth:`HybridMetrics.to_row`).
HYBRID_COLUMNS: tuple[str, ...] = tuple(
    f"hybrid_{f.name}" for f in fields(HybridMetrics) if f.name != "smoother"
)


@dataclass(frozen=True)
class EstimatorMetrics:
    """The scores of one estimator in one run.

    Attributes
    ----------
    nrmse, ssim : float
        Image scores against the gold standard.
    rot_err_mean_deg, rot_err_max_deg : float
        Mean and maximum over spokes of the angle of ``R_hat^T R`` (deg).
    trans_err_mean_mm, trans_err_max_mm : float
        Mean and maximum of ``|d - d_hat|`` (mm).
    step_median_ms, step_p95_ms : float
        Median and 95th percentile of the estimator's time per spoke (ms).
    hybrid : HybridMetrics or None
        The hybrid correction's scores, when the run had a retrospective pass.
    regions : dict or None
        ``{region: {"nrmse", "ssim"}}`` per named region (the tissue classes of
        ``mni152``), when the phantom has regions.
    """

    nrmse: float
    ssim: float
    rot_err_mean_deg: float
    rot_err_max_deg: float
    trans_err_mean_mm: float
    trans_err_max_mm: float
    step_median_ms: float
    step_p95_ms: float
    hybrid: HybridMetrics | None = None
    regions: Mapping[str, Mapping[str, float]] | None = None

    @classmethod
    def from_run(
        cls,
        *,
        nrmse: float,
        ssim: float,
        rot_err_deg: ArrayLike,
        trans_err_mm: ArrayLike,
        step_ms: ArrayLike,
        hybrid: HybridMetrics | None = None,
        regions: Mapping[str, Mapping[str, float]] | None = None,
    ) -> EstimatorMetrics:
        """The record of per-spoke errors and step times."""
        rot, trans, step = summary(rot_err_deg), summary(trans_err_mm), step_time_summary(step_ms)
        return cls(
            hybrid=hybrid,
            regions=regions or None,
            nrmse=float(nrmse),
            ssim=float(ssim),
            rot_err_mean_deg=rot["mean"],
            rot_err_max_deg=rot["max"],
            trans_err_mean_mm=trans["mean"],
            trans_err_max_mm=trans["max"],
            step_median_ms=step["median"],
            step_p95_ms=step["p95"],
        )

    def to_json(self) -> dict[str, Any]:
        """The ``metrics.json`` entry: ``{"nrmse", "ssim", "rot_err_deg": {"mean", "max"},
        "trans_err_mm": {"mean", "max"}, "step_ms": {"median", "p95"}}``, and
        ``"hybrid"`` (:meth:`HybridMetrics.to_json`) when there is one."""
        out: dict[str, Any] = {
            "nrmse": self.nrmse,
            "ssim": self.ssim,
            "rot_err_deg": {"mean": self.rot_err_mean_deg, "max": self.rot_err_max_deg},
            "trans_err_mm": {"mean": self.trans_err_mean_mm, "max": self.trans_err_max_mm},
            "step_ms": {"median": self.step_median_ms, "p95": self.step_p95_ms},
        }
        if self.hybrid is not None:
            out["hybrid"] = self.hybrid.to_json()
        if self.regions:
            out["regions"] = {k: dict(v) for k, v in self.regions.items()}
        return out

    @classmethod
    def from_json(cls, entry: Mapping[str, Any]) -> EstimatorMetrics:
        """Inverse of :meth:`to_json`."""
        return cls(
            nrmse=entry["nrmse"],
            ssim=entry["ssim"],
            rot_err_mean_deg=entry["rot_err_deg"]["mean"],
            rot_err_max_deg=entry["rot_err_deg"]["max"],
            trans_err_mean_mm=entry["trans_err_mm"]["mean"],
            trans_err_max_mm=entry["trans_err_mm"]["max"],
            step_median_ms=entry["step_ms"]["median"],
            step_p95_ms=entry["step_ms"]["p95"],
            hybrid=HybridMetrics.from_json(entry["hybrid"]) if "hybrid" in entry else None,
            regions=entry.get("regions"),
        )

    def to_row(self) -> dict[str, float]:
        """A flat row with the :data:`METRIC_COLUMNS` as keys (a sweep table's columns),
        then the :data:`HYBRID_COLUMNS` when there is a hybrid record."""
        row = {name: getattr(self, name) for name in METRIC_COLUMNS}
        if self.hybrid is not None:
            row.update(self.hybrid.to_row())
        return row


#: Columns of a flat metrics row, in order (:meth:`EstimatorMetrics.to_row`), without
#: the optional hybrid record.
METRIC_COLUMNS: tuple[str, ...] = tuple(
    f.name for f in fields(EstimatorMetrics) if f.name not in ("hybrid", "regions")
)


def _table_number(value: float, decimals: int) -> str:
    """A table cell: ``decimals`` fixed digits, scientific notation from 1e4 up."""
    if np.isfinite(value) and abs(value) >= 1e4:
        return f"{value:.3e}"
    return f"{value:.{decimals}f}"


def metrics_table(records: Mapping[str, EstimatorMetrics], *, markdown: bool = False) -> str:
    """The records as a table, one line per estimator.

    The plain-text table (the one ``mrisim run`` prints) shows the means and
    the median step time; the Markdown one (``results/README.md``) shows
    means, maxima and the 95th percentile too. When any record has a hybrid
    part, both gain its NRMSE and SSIM as the last columns.
    """
    hybrid = any(m.hybrid is not None for m in records.values())

    def hyb(m: EstimatorMetrics, fmt: str) -> tuple[str, str]:
        if m.hybrid is None:
            return "-", "-"
        return format(m.hybrid.nrmse, fmt), format(m.hybrid.ssim, fmt)

    if markdown:
        head = (
            "| estimator | NRMSE | SSIM | rot. error mean / max (deg) "
            "| transl. error mean / max (mm) | step median / p95 (ms) |"
        )
        rule = "|---|---|---|---|---|---|"
        if hybrid:
            head += " hybrid NRMSE | hybrid SSIM |"
            rule += "---|---|"
        lines = [head, rule]
        for name, m in records.items():
            line = (
                f"| {name} | {m.nrmse:.4f} | {m.ssim:.4f} "
                f"| {m.rot_err_mean_deg:.3f} / {m.rot_err_max_deg:.3f} "
                f"| {m.trans_err_mean_mm:.3f} / {m.trans_err_max_mm:.3f} "
                f"| {m.step_median_ms:.3f} / {m.step_p95_ms:.3f} |"
            )
            if hybrid:
                h_nrmse, h_ssim = hyb(m, ".4f")
                line += f" {h_nrmse} | {h_ssim} |"
            lines.append(line)
        return "\n".join(lines)
    columns = [("NRMSE", 8, 4), ("SSIM", 8, 4), ("rot deg", 10, 4), ("trans mm", 10, 4)]
    columns.append(("step ms", 10, 3))
    if hybrid:
        columns += [("hyb NRMSE", 11, 4), ("hyb SSIM", 10, 4)]
    rows = []
    for name, m in records.items():
        values: list[float | None] = [
            m.nrmse,
            m.ssim,
            m.rot_err_mean_deg,
            m.trans_err_mean_mm,
            m.step_median_ms,
        ]
        if hybrid:
            values += [None, None] if m.hybrid is None else [m.hybrid.nrmse, m.hybrid.ssim]
        cells = [
            "-" if v is None else _table_number(v, decimals)
            for v, (_, _, decimals) in zip(values, columns, strict=True)
        ]
        rows.append((name, cells))
    # Each column at least as wide as its default, and two spaces wider than its widest cell.
    name_width = max([16] + [len(name) + 2 for name, _ in rows])
    widths = [
        max([width] + [len(cells[j]) + 2 for _, cells in rows])
        for j, (_, width, _) in enumerate(columns)
    ]
    head = f"{'estimator':<{name_width}}" + "".join(
        f"{title:>{w}}" for (title, _, _), w in zip(columns, widths, strict=True)
    )
    lines = [head]
    for name, cells in rows:
        line = f"{name:<{name_width}}" + "".join(
            f"{c:>{w}}" for c, w in zip(cells, widths, strict=True)
        )
        lines.append(line)
    return "\n".join(lines)
