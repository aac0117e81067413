"""Running one scenario point into metric rows: the worker of sweeps and robustness studies.

A point is a validated scenario, sent to a worker as its JSON mapping with
its folder and source (:func:`run_point`). A failure costs only its point: it
comes back as :attr:`PointResult.error`, not as an exception, so that the
other jobs of a sweep go on; a robustness study, which needs every point,
raises it (:meth:`PointResult.raise_error`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mrisim.run.builder import parse_scenario, run_scenario

__all__ = ["PointResult", "run_point"]


@dataclass(frozen=True)
class PointResult:
    """One scenario run's metrics, estimator by estimator.

    Attributes
    ----------
    labels : tuple of str
        Every estimator of the scenario, in its order.
    metrics : dict
        Label -> metrics row (:meth:`~mrisim.run.metrics.EstimatorMetrics.to_row`)
        of each estimator that ran, in the order they ran.
    failures : dict
        Label -> one-line message of each estimator that failed.
    noise_floor_nrmse : float or None
        The run's noise floor (scenarios with thermal noise).
    error : str
        Why the whole point failed ("" when it ran).
    """

    labels: tuple[str, ...] = ()
    metrics: dict[str, dict[str, float]] = field(default_factory=dict)
    failures: dict[str, str] = field(default_factory=dict)
    noise_floor_nrmse: float | None = None
    error: str = ""

    def raise_error(self) -> None:
        """Raise the point's failure, if it failed (a study that needs every point)."""
        if self.error:
            raise RuntimeError(self.error)


def run_point(scenario_data: dict[str, Any], base_dir: str, source: str) -> PointResult:
    """Worker: run one scenario; its estimators' metrics, or why it failed.

    Parameters
    ----------
    scenario_data : dict
        The validated scenario's JSON mapping (``model_dump(mode="json")``).
    base_dir : str
        The folder its relative paths are relative to.
    source : str
        Where it came from, for messages.
    """
    try:
        scenario = parse_scenario(scenario_data, source=source, base_dir=Path(base_dir))
        run = run_scenario(scenario, progress=False)
    except Exception as exc:  # this point costs only itself
        return PointResult(error=" ".join(f"{type(exc).__name__}: {exc}".split()))
    return PointResult(
        labels=tuple(spec.label for spec in scenario.estimators),
        metrics={label: res.metrics.to_row() for label, res in run.estimators.items()},
        failures={label: f.message for label, f in run.failures.items()},
        noise_floor_nrmse=None if run.noise_floor is None else run.noise_floor.nrmse,
    )
