"""The plug-in kit: one import, few dependencies, and the checks' data against the simulator.

``mrisim.estimators`` gives an estimator author everything in one import, and it
imports nothing of mrisim but ``geometry``, ``tracker.samples``, ``config``,
``errors`` and itself; the data :func:`check_estimator` runs on, made in closed
form, equal what the tracker simulator makes of the same nod (an independent
reference: ``motion`` and ``tracker.model``). The rules it checks are in
``test_testing.py``.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

REPO = Path(__file__).resolve().parents[2]
ALLOWED = ("mrisim.estimators", "mrisim.geometry", "mrisim.tracker.samples")
ALLOWED_MODULES = ("mrisim", "mrisim.config", "mrisim.errors", "mrisim.tracker")


def _allowed(module: str) -> bool:
    return module in ALLOWED_MODULES or any(
        module == room or module.startswith(room + ".") for room in ALLOWED
    )


def test_the_plugin_kit_is_one_import():
    from mrisim.estimators import (
        Estimator,
        EstimatorParams,
        Pose,
        TrackerSample,
        TrackerSetup,
        check_estimator,
    )
    from mrisim.estimators.contract import Estimator as ContractEstimator
    from mrisim.estimators.params import EstimatorParams as ParamsBase
    from mrisim.geometry.pose import Pose as GeometryPose
    from mrisim.testing import check_estimator as alias
    from mrisim.testing import generated_tracker_data as alias_data
    from mrisim.tracker import samples

    assert Estimator is ContractEstimator and EstimatorParams is ParamsBase
    assert Pose is GeometryPose
    assert TrackerSample is samples.TrackerSample and TrackerSetup is samples.TrackerSetup
    from mrisim.estimators.check import generated_tracker_data

    assert check_estimator is alias and generated_tracker_data is alias_data


#: Packages whose ``from P import name`` may name a submodule: the submodule is what counts.
PACKAGES = ("mrisim", "mrisim.tracker")


def _mrisim_imports(path: Path) -> list[tuple[int, str]]:
    """Every mrisim module a file imports, at any depth (functions, TYPE_CHECKING)."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module in PACKAGES:
                found += [(node.lineno, f"{node.module}.{a.name}") for a in node.names]
            else:
                found.append((node.lineno, node.module))
    return [(line, m) for line, m in found if m == "mrisim" or m.startswith("mrisim.")]


def test_the_estimators_import_nothing_of_mrisim_outside_the_kit():
    files = sorted((REPO / "mrisim" / "estimators").rglob("*.py"))
    assert len(files) > 20
    bad = [
        f"{path.relative_to(REPO)}:{line}: {module}"
        for path in files
        for line, module in _mrisim_imports(path)
        if module in PACKAGES or not _allowed(module)
    ]
    assert not bad, bad


def test_the_import_rule_catches_a_function_level_import(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text(
        "from mrisim.config import Int\nfrom mrisim import errors\n"
        "def f():\n    from mrisim.tracker.model import simulate_tracking\n"
        "    import mrisim.motion.model\n    from mrisim.tracker import samples\n"
    )
    found = _mrisim_imports(bad)
    outside = [m for _, m in found if not _allowed(m)]
    assert outside == ["mrisim.tracker.model", "mrisim.motion.model"]


def _loaded_after(statement: str) -> set[str]:
    code = f"import sys; {statement}; print(' '.join(sorted(sys.modules)))"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=REPO
    ).stdout.split()
    return {m for m in out if m == "mrisim" or m.startswith("mrisim.")}


def test_importing_the_kit_loads_only_the_kit():
    loaded = _loaded_after(
        "from mrisim.estimators import Estimator, EstimatorParams, Pose, TrackerSample, "
        "TrackerSetup, check_estimator"
    )
    assert loaded and all(_allowed(m) for m in loaded), sorted(loaded)


def test_importing_the_sample_types_loads_nothing_else():
    assert _loaded_after("import mrisim.tracker.samples") == {
        "mrisim",
        "mrisim.tracker",
        "mrisim.tracker.samples",
    }


def test_the_nod_by_hand():
    from mrisim.estimators.check import NodShift

    nod = NodShift()
    middle = nod.onset_s + nod.duration_s / 2
    rot, d = nod.rotations_translations(np.array([0.0, nod.onset_s, middle, 1.0]))
    np.testing.assert_array_equal(rot[[0, 1, 3]], np.broadcast_to(np.eye(3), (3, 3, 3)))
    np.testing.assert_array_equal(d[[0, 1, 3]], np.zeros((3, 3)))
    np.testing.assert_allclose(d[2], nod.translation_mm, rtol=1e-15)
    rotvec = Rotation.from_matrix(rot[2]).as_rotvec()
    axis = np.array(nod.axis) / np.linalg.norm(nod.axis)
    np.testing.assert_allclose(rotvec, np.radians(nod.amplitude_deg) * axis, atol=1e-15)


@pytest.mark.parametrize(("seed", "dropout"), [(0, 0.05), (4, 0.05), (7, 0.0)])
def test_the_generated_data_are_the_simulated_tracker_of_the_same_nod(seed, dropout):
    from mrisim.estimators.check import generated_tracker_data
    from mrisim.motion.components import NodMotion
    from mrisim.motion.model import build_motion
    from mrisim.tracker.model import TrackerConfig, simulate_tracking

    data = generated_tracker_data(dropout_probability=dropout, seed=seed)
    n, period = len(data.samples), 0.005
    rng = np.random.default_rng(seed)
    nod = NodMotion(
        axis=(0.3, 0.2, 1.0),
        amplitude_deg=4.0,
        onset_s=0.05,
        duration_s=0.3,
        translation_mm=(2.0, -1.0, 0.5),
    )
    motion = build_motion([nod], duration_s=(n - 1) * period, rng=rng)
    config = TrackerConfig(
        sigma_points_mm=0.1,
        sigma_vectors=0.01,
        period_s=period,
        latency_s=period,
        dropout_probability=dropout,
    )
    setup, samples = simulate_tracking(motion, config, (n - 1) * period, rng)
    assert len(samples) == n == 90
    y = np.array([s.y for s in samples])
    y[40:45] = np.nan
    mine = np.array([s.y for s in data.samples])
    np.testing.assert_array_equal(np.isnan(mine), np.isnan(y))
    np.testing.assert_allclose(mine, y, rtol=0, atol=1e-12)
    assert [(s.t_s, s.arrival_s) for s in data.samples] == [(s.t_s, s.arrival_s) for s in samples]
    np.testing.assert_allclose(data.setup.points_mm, setup.points_mm, rtol=0, atol=1e-12)
    np.testing.assert_allclose(data.setup.vectors, setup.vectors, rtol=0, atol=1e-12)
    for key in ("sigma_points_mm", "sigma_vectors", "period_s", "latency_s"):
        assert getattr(data.setup, key) == getattr(setup, key)
    np.testing.assert_array_equal(data.setup.noise_sigma, setup.noise_sigma)
    times = np.linspace(-0.1, 0.6, 141)
    for mine_part, ref_part in zip(
        data.motion.rotations_translations(times), motion.rotations_translations(times), strict=True
    ):
        np.testing.assert_allclose(mine_part, ref_part, rtol=0, atol=1e-14)
