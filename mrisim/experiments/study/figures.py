"""A study's figures: the trade-off of the two criteria, and estimates through a movement.

Drawn on :class:`matplotlib.figure.Figure` objects and saved directly, never
through pyplot's global state (as :mod:`mrisim.run.figures`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from mrisim.estimators.static import static_fit
from mrisim.experiments.study.criteria import Estimates
from mrisim.experiments.study.spec import (
    EstimatorVariant,
    ResultKey,
    StudySpec,
    match_value,
    short_number,
)
from mrisim.experiments.study.traces import SimulatedTrace

__all__ = ["tradeoff_figure", "tracking_figures", "plot_window"]

_AXIS_NAMES = ["tx (mm)", "ty (mm)", "tz (mm)", "rx (deg)", "ry (deg)", "rz (deg)"]


def tradeoff_figure(
    path: Path,
    spec: StudySpec,
    variants: Sequence[EstimatorVariant],
    rows: Mapping[ResultKey, dict],
) -> None:
    """Criterion 1 against criterion 2 (translation and rotation) for every trace and variant."""
    names = [t.name for t in spec.traces]
    fig = Figure(figsize=(5.5 * len(names), 8.0), layout="constrained")
    axes = fig.subplots(2, len(names), squeeze=False)
    labels = list(dict.fromkeys(v.label for v in variants))
    cycle = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
    colours = dict(zip(labels, cycle, strict=False))
    for col, trace in enumerate(names):
        for row_i, (xkey, xunit) in enumerate([("crit2_std_mm", "mm"), ("crit2_std_deg", "deg")]):
            ax = axes[row_i, col]
            for label in labels:
                pts = [rows[(trace, v.label, v.value)] for v in variants if v.label == label]
                x = [r[xkey] for r in pts]
                y = [r["crit1_mae_mm"] for r in pts]
                if pts[0]["param"] == "":
                    ax.plot(x, y, "*", ms=14, color=colours.get(label), label=label)
                    continue
                ax.plot(x, y, "o-", color=colours.get(label), label=f"{label} ({pts[0]['param']})")
                for r, xi, yi in zip(pts, x, y, strict=True):
                    ax.annotate(
                        short_number(r["value"]),
                        (xi, yi),
                        textcoords="offset points",
                        xytext=(4, 3),
                        fontsize=7,
                        color=colours.get(label),
                    )
            ax.set_xscale("log")
            ax.set_xlabel(f"criterion 2: std of the estimates in the MFT ({xunit})")
            ax.set_ylabel("criterion 1: MAE |B x_hat - y| in the MFT (mm)")
            ax.set_title(f"{trace}: {'translation' if xunit == 'mm' else 'rotation'} spread")
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=8)
    fig.suptitle(f"{spec.name}: parameter sensitivity (criterion 1 vs criterion 2)")
    fig.savefig(path, dpi=90)


def plot_window(data: SimulatedTrace, span_s: float = 10.0) -> tuple[int, int, int]:
    """Indices ``(start, end_of_movement, stop)`` of a readable window.

    The largest movement (peak excursion from the pose before it, mm plus deg)
    among those followed by at least ``span_s`` of still time (all of them if
    none is), from 1 s before it to ``span_s`` after it ends. A movement that
    runs to the end of the trace has ``end_of_movement == stop == n``.
    """
    seg, t = data.seg, data.t_s
    if not seg.movements:
        return 0, 0, t.size
    params = _euler_params(data.rot_true, data.d_true_mm)
    sizes = []
    for (m_a, _), (s_a, s_b) in zip(seg.movements, seg.still_after, strict=True):
        before = params[max(m_a - 1, 0)]
        size = float(np.max(np.abs(params[m_a:s_a] - before).sum(axis=1)))
        long_enough = t[s_b - 1] - t[s_a] >= span_s - 1e-9 if s_b > s_a else False
        sizes.append((long_enough, size))
    k = max(range(len(sizes)), key=lambda i: sizes[i])
    (m_a, _), (s_a, s_b) = seg.movements[k], seg.still_after[k]
    start = int(np.searchsorted(t, t[m_a] - 1.0))
    if s_a >= t.size:  # the movement runs to the end: no still time after it
        return start, s_a, t.size
    stop = int(min(s_b, np.searchsorted(t, t[s_a] + span_s)))
    return start, s_a, stop


def tracking_figures(
    out: Path,
    spec: StudySpec,
    scored: Mapping[str, Mapping[int, SimulatedTrace]],
    results: Mapping[ResultKey, Estimates],
    rows: Mapping[ResultKey, dict],
) -> list[str]:
    """One figure per trace and plotted sweep; the names of the files written.

    ``scored[name][n]`` is the trace ``name`` scored at one sample in ``n``;
    ``results`` and ``rows`` are keyed by ``(trace, label, value)``.
    """
    written = []
    for trace in spec.traces:
        by_stride = scored[trace.name]
        data = by_stride[min(by_stride)]  # the finest sampling of the trace
        start, end_i, stop = plot_window(data)
        sl = slice(start, stop)
        t = data.t_s[sl]
        meas = _static_fits(data, sl)
        truth = _euler_params(data.rot_true[sl], data.d_true_mm[sl])
        span = np.ptp(truth, axis=0)
        tr_axis, rot_axis = int(np.argmax(span[:3])), 3 + int(np.argmax(span[3:]))
        for label, values in spec.tracking_plots.items():
            sweep = spec.sweep(label)
            every = spec.predict_every if sweep.predict_every is None else sweep.predict_every
            picks = [sweep.values[match_value(v, sweep.values)] for v in values]
            fig = Figure(figsize=(12, 3.2 * len(picks)), layout="constrained")
            axes = fig.subplots(len(picks), 2, squeeze=False)
            for r_i, value in enumerate(picks):
                key = (trace.name, label, value)
                rot_hat, d_hat, _ = results[key]
                own = by_stride[every]
                own_sl = _time_slice(own.t_s, t[0], t[-1])
                t_est = own.t_s[own_sl]
                est = _euler_params(rot_hat[own_sl], d_hat[own_sl])
                conv = _conv_after(rows[key], own, data.t_s[min(end_i, data.t_s.size - 1)])
                setting = f"{sweep.param}={short_number(value)}"
                for c_i, axis in enumerate([tr_axis, rot_axis]):
                    ax = axes[r_i, c_i]
                    ax.plot(t, meas[:, axis], ".", ms=2, color="0.6", label="static fit of y(t)")
                    ax.plot(t, truth[:, axis], "k-", lw=1.2, label="truth")
                    ax.plot(
                        t_est, est[:, axis], "-", lw=1.2, color="C1", label=f"{label} {setting}"
                    )
                    if end_i < data.t_s.size:
                        ax.axvline(data.t_s[end_i], color="k", ls=":", lw=1)
                    if conv is not None and math.isfinite(conv):
                        ax.axvline(data.t_s[end_i] + conv, color="C1", ls="--", lw=1)
                    text = "not converged" if conv is None or math.isinf(conv) else f"{conv:.2f} s"
                    ax.set_title(
                        f"{setting}: {_AXIS_NAMES[axis]}; convergence after motion stops: {text}",
                        fontsize=9,
                    )
                    ax.set_xlabel("t (s)")
                    ax.set_ylabel(_AXIS_NAMES[axis])
                    ax.grid(True, alpha=0.3)
                    if r_i == 0 and c_i == 0:
                        ax.legend(fontsize=7, loc="best")
            fig.suptitle(
                f"{spec.name} / {trace.name}: {label} through a movement and the MFT after it "
                "(dotted: motion stops; dashed: converged)",
                fontsize=10,
            )
            name = f"tracking_{trace.name}_{label}.png"
            fig.savefig(out / name, dpi=90)
            written.append(name)
    return written


def _time_slice(t_s: NDArray, first_s: float, last_s: float) -> slice:
    """The samples of ``t_s`` in ``[first_s, last_s]``."""
    a = int(np.searchsorted(t_s, first_s - 1e-9))
    return slice(a, int(np.searchsorted(t_s, last_s + 1e-9)))


def _conv_after(row: dict, data: SimulatedTrace, end_s: float) -> float | None:
    """This run's convergence time after the movement that ends at ``end_s``.

    ``data`` is the trace as the run was scored; its still run after the
    movement starts at the first scored sample from ``end_s`` on.
    """
    for k, (a, _) in enumerate(data.seg.still_after):
        if a >= data.t_s.size:  # a movement that runs to the end has no convergence time
            continue
        if k < len(row["convergence_each_s"]) and abs(data.t_s[a] - end_s) < _stride_s(data):
            return row["convergence_each_s"][k]
    return None


def _stride_s(data: SimulatedTrace) -> float:
    """Time between scored samples (s)."""
    return float(np.median(np.diff(data.t_s))) if data.t_s.size > 1 else math.inf


def _euler_params(rot: NDArray, d_mm: NDArray) -> NDArray:
    """``[tx, ty, tz]`` (mm) and extrinsic x-y-z Euler angles (deg), as the motion models."""
    return np.concatenate([d_mm, Rotation.from_matrix(rot).as_euler("xyz", degrees=True)], axis=1)


def _static_fits(data: SimulatedTrace, sl: slice) -> NDArray:
    """The static least-squares pose of each measured sample in ``sl``, as parameters."""
    b, w = data.setup.observation_matrix, 1.0 / data.setup.noise_sigma
    rots, ds = [], []
    for y in data.y[sl]:
        pose = static_fit(y, b, weights=w)
        rots.append(np.eye(3) if pose is None else pose.rotation)
        ds.append(np.full(3, np.nan) if pose is None else pose.translation_mm)
    return _euler_params(np.array(rots), np.array(ds))
