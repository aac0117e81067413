"""Helpers shared by the study tests (tests/experiments/test_study_*.py), a plain module."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import yaml
from scipy.spatial.transform import Rotation


def rot_z(angle_deg: np.ndarray) -> np.ndarray:
    """Rotations about z by each angle (deg), shape (n, 3, 3)."""
    angles = np.asarray(angle_deg, dtype=float).reshape(-1, 1)
    return Rotation.from_euler("z", angles, degrees=True).as_matrix().reshape(-1, 3, 3)


def tiny_study(tmp_path: Path, **over) -> Path:
    """A 12 s study of one nod (static and two UKFs) written to ``tmp_path/tiny.yaml``."""
    data = {
        "name": "tiny",
        "seed": 5,
        "duration_s": 12.0,
        "tracker": {"period_ms": 20.0, "sigma_mm": 0.1, "sigma_vectors": 0.01},
        "traces": [
            {
                "name": "nod",
                "motion": [
                    {
                        "type": "nod",
                        "axis": "x",
                        "onset_s": 4.0,
                        "duration_s": 1.0,
                        "amplitude_deg": 1.5,
                        "translation_mm": [0.0, 0.8, 0.0],
                    },
                ],
            }
        ],
        "references": ["static"],
        "sweeps": [{"estimator": "ukf", "param": "nu", "values": [1e-6, 1e-2]}],
        "tracking_plots": {"ukf": [1e-6, 1e-2]},
        "criteria": {"warmup_s": 1.0, "settle_s": 1.0, "min_still_s": 1.0},
    }
    data.update(over)
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def criteria_without_timing(path: Path) -> list[list[str]]:
    """The rows of a criteria.csv (header included) without the step_median_ms column."""
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    drop = rows[0].index("step_median_ms")
    return [r[:drop] + r[drop + 1 :] for r in rows]
