"""Slice physics: accuracy against brute force, quadrature convergence, cost per spoke, wall time.

Run: ``python benchmarks/bench_slice.py [--quick] [--json]``. Prints

1. the largest error of the prisms' 3D transforms and slab signals against
   brute-force sums over a 0.03 mm grid (seeded random prisms, poses and
   slabs, as in ``tests/phantom/test_shapes3d.py``), relative to ``F(0)``;
2. the convergence of every quadrature: the change from the default node
   rule (scale 1) to scales 0.5, 2 and 4, relative to a scale-8 result, for
   the cases that need one (a disk cut by the slab's edge near its rim, a
   hole array and a block whose end faces cross the slab, k-points where the
   mixed closed form loses digits, the Gaussian and windowed-sinc profiles);
3. the signal model's cost per spoke, slice (``acr``, 5 mm, rectangular)
   against planar (``acr_slice1``), both timed spoke by spoke in the same
   loop on the same 402-spoke trajectory and poses (each estimator's of the
   run below), and their ratio;
4. the wall time of a Fig. 2-sized run with slice physics (six estimators,
   256 x 256, 402 spokes; ``scenarios/through_plane.yaml`` cut to 402
   spokes), after a warm-up that loads the Hankel kernels, and of the same
   run with planar physics on ``acr_slice1`` for comparison.

``--quick`` uses fewer brute-force cases. BLAS is set to one thread unless
already set (the figures then do not depend on how busy the machine's other
cores are).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import copy  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

from mrisim.config import load_yaml  # noqa: E402
from mrisim.geometry.pose import Pose  # noqa: E402
from mrisim.phantom.files import load_phantom  # noqa: E402
from mrisim.phantom.shapes2d import Disk, DiskArray, Polygon, Rectangle  # noqa: E402
from mrisim.phantom.shapes3d import Prism  # noqa: E402
from mrisim.phantom.slice_profile import SliceProfile  # noqa: E402
from mrisim.run.builder import run_scenario  # noqa: E402
from mrisim.scanner.spoke_physics import PlanarPhysics  # noqa: E402
from mrisim.scenario import parse_scenario  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
H_MM = 0.03


# ----------------------------------------------------------------------------- 1. brute force


def _section(rng: np.random.Generator, kind: str):
    if kind == "disk":
        return Disk(radius_mm=rng.uniform(0.6, 1.1), intensity=1.0)
    if kind == "rectangle":
        return Rectangle(
            size_mm=rng.uniform(0.8, 2.0, 2), angle_deg=rng.uniform(0, 180), intensity=1.0
        )
    if kind == "polygon":
        a = np.sort(rng.uniform(0, 2 * np.pi, 5))
        pts = np.column_stack(
            [rng.uniform(0.7, 1.1) * np.cos(a), rng.uniform(0.7, 1.1) * np.sin(a)]
        )
        return Polygon(vertices_mm=tuple(map(tuple, pts)), intensity=1.0)
    return DiskArray(
        radius_mm=0.3, pitch_mm=0.8, n_x=2, n_y=2, intensity=1.0, angle_deg=rng.uniform(0, 90)
    )


def _brute_force(n_cases: int) -> dict[str, float]:
    rng = np.random.default_rng(20261216)
    worst = {"3d transform": 0.0, "slab rectangular": 0.0, "slab gaussian": 0.0}
    kinds = ["disk", "rectangle", "polygon", "disk_array"]
    for case in range(n_cases):
        kind = kinds[case % 4]
        prism = Prism(
            section=_section(rng, kind),
            length_mm=rng.uniform(1.2, 2.5),
            centre_mm=rng.uniform(-0.5, 0.5, 3),
            matrix=Rotation.random(random_state=rng.integers(2**31)).as_matrix(),
            intensity=1.0,
        )
        axes = [np.arange(c - 2.6, c + 2.6, H_MM) + H_MM / 2 for c in prism.centre_mm]
        x, y, z = np.meshgrid(*axes, indexing="ij")
        inside = prism.contains(x, y, z)
        pts = np.stack([x[inside], y[inside], z[inside]])
        k = rng.uniform(-0.4, 0.4, (3, 6))
        phase = np.exp(-2j * np.pi * (k.T @ pts))
        scale = abs(prism.kspace(0.0, 0.0, 0.0))
        ref = phase.sum(axis=1) * H_MM**3
        err = np.max(np.abs(prism.kspace(*k) - ref)) / scale
        worst["3d transform"] = max(worst["3d transform"], float(err))
        normal = Rotation.random(random_state=rng.integers(2**31)).as_matrix()[:, 2]
        lo, hi = prism.height_range(normal)
        for name in ("rectangular", "gaussian"):
            profile = SliceProfile(kind=name, thickness_mm=rng.uniform(0.3, 0.8) * (hi - lo))
            z0 = rng.uniform(lo, hi)
            ref = (phase * profile.weight(normal @ pts - z0)).sum(axis=1) * H_MM**3
            err = np.max(np.abs(prism.slab_transform(k, normal, z0, profile) - ref)) / scale
            worst[f"slab {name}"] = max(worst[f"slab {name}"], float(err))
    return worst


# ----------------------------------------------------------------------------- 2. convergence


def _convergence() -> list[tuple[str, dict[float, float]]]:
    acr = load_phantom("acr")
    shapes = {p.label: p for p in acr.shapes}
    rng = np.random.default_rng(3)
    phi = rng.uniform(0, np.pi, 24)
    r = rng.uniform(-0.512, 0.512, 24)
    k = np.stack([r * np.cos(phi), r * np.sin(phi), np.zeros(24)])
    k[:, 0] = 0.0  # the k-space centre: the mixed closed form divides by kappa3 there
    rect = SliceProfile(kind="rectangular", thickness_mm=5.0)
    cases = [
        ("water cylinder, 14 deg tilt: its end face crosses the slab at the rim",
         shapes["water"], Rotation.from_euler("x", 14, degrees=True), 0.0, rect),
        ("hole array 1.1 mm, slab 3.5 mm up, tilted 2 deg: the holes end in the slab",
         shapes["row 1.1 mm"], Rotation.from_euler("xy", [2, 1], degrees=True), 3.5, rect),
        ("resolution block, the same slab", shapes["resolution block"],
         Rotation.from_euler("xy", [2, 1], degrees=True), 3.5, rect),
        ("slice-thickness ramp, slab 4 mm up: the ramp ends in the slab",
         shapes["slice-thickness ramp top (rising with x)"],
         Rotation.from_euler("y", 1, degrees=True), 4.0, rect),
        ("hole array 1.1 mm, Gaussian 5 mm (k-space quadrature)", shapes["row 1.1 mm"],
         Rotation.from_euler("xy", [2, 1], degrees=True), 1.0,
         SliceProfile(kind="gaussian", thickness_mm=5.0)),
        ("water cylinder, windowed sinc TBW 4 (k-space quadrature)", shapes["water"],
         Rotation.from_euler("xy", [3, 1], degrees=True), 0.5,
         SliceProfile(kind="windowed_sinc", thickness_mm=5.0)),
    ]  # fmt: skip
    out = []
    for label, prism, rot, z0, profile in cases:
        q = rot.as_matrix()
        kk = q.T @ k
        vals = {
            s: prism.slab_transform(kk, q[2], z0, profile, quadrature_scale=s)
            for s in (0.5, 1.0, 2.0, 4.0, 8.0)
        }
        ref = vals[8.0]
        norm = np.max(np.abs(ref))
        out.append(
            (label, {s: float(np.max(np.abs(vals[s] - ref)) / norm) for s in (0.5, 1, 2, 4)})
        )
    return out


# ----------------------------------------------------------------------------- 3-4. runs


def _fig2_sized(physics: str) -> dict:
    data = copy.deepcopy(load_yaml(ROOT / "scenarios/through_plane.yaml", what="scenario"))
    data["acquisition"]["n_spokes"] = 402
    if physics == "planar":
        data["phantom"] = "acr_slice1"
        data["acquisition"]["physics"] = "planar"
    return data


def _timed_run(data: dict) -> tuple[float, object]:
    scenario = parse_scenario(data, base_dir=ROOT / "scenarios")
    t0 = time.perf_counter()
    run = run_scenario(scenario)
    return time.perf_counter() - t0, run


def _per_spoke(run) -> dict[str, dict[str, float]]:
    """Planar and slice model timed spoke by spoke, interleaved, on each estimator's poses."""
    planar = PlanarPhysics(load_phantom("acr_slice1"))
    sliced = run.inputs.physics
    prep = run.inputs
    out = {}
    for label, res in run.estimators.items():
        t_planar, t_slice = [], []
        for s in range(prep.kx.shape[0]):
            k = np.stack([prep.kx[s], prep.ky[s]])
            true_pose = Pose(prep.true_rotations[s], prep.true_translations_mm[s])
            est = Pose(res.acquisition.rotation_hat[s], res.acquisition.translation_hat_mm[s])
            t0 = time.perf_counter()
            planar.signal(k, true_pose, est)
            t1 = time.perf_counter()
            sliced.signal(k, true_pose, est)
            t2 = time.perf_counter()
            t_planar.append(t1 - t0)
            t_slice.append(t2 - t1)
        out[label] = {
            "planar_ms": 1e3 * statistics.fmean(t_planar),
            "slice_ms": 1e3 * statistics.fmean(t_slice),
            "ratio": sum(t_slice) / sum(t_planar),
        }
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer brute-force cases")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    report: dict = {}
    report["brute_force"] = _brute_force(8 if args.quick else 24)
    report["convergence"] = _convergence()
    _timed_run({**_fig2_sized("slice"), "estimators": ["oracle", "hankel"],
                "acquisition": {"n_spokes": 60}})  # fmt: skip  # warm-up: numba caches
    wall_slice, run = _timed_run(_fig2_sized("slice"))
    wall_planar, _ = _timed_run(_fig2_sized("planar"))
    report["wall_s"] = {"slice": wall_slice, "planar": wall_planar}
    report["per_spoke"] = _per_spoke(run)
    total_slice = sum(v["slice_ms"] for v in report["per_spoke"].values())
    total_planar = sum(v["planar_ms"] for v in report["per_spoke"].values())
    report["ratio_all"] = total_slice / total_planar
    if args.json:
        print(json.dumps(report, indent=2))
        return
    print("1. against brute-force sums over a 0.03 mm grid (largest error / |F(0)|)")
    for name, err in report["brute_force"].items():
        print(f"   {name:<20s} {err:.2e}")
    print("\n2. quadrature convergence: max |I(scale) - I(8)| / max |I(8)|")
    print(f"   {'case':<76s} {'0.5':>8} {'1 (default)':>11} {'2':>8} {'4':>8}")
    for label, errs in report["convergence"]:
        print(f"   {label:<76s} {errs[0.5]:8.1e} {errs[1]:11.1e} {errs[2]:8.1e} {errs[4]:8.1e}")
    print("\n3. signal model per spoke (ms, mean over 402 spokes, timed in one loop)")
    print(f"   {'poses of':<10s} {'planar':>8} {'slice':>8} {'ratio':>6}")
    for label, v in report["per_spoke"].items():
        print(f"   {label:<10s} {v['planar_ms']:8.3f} {v['slice_ms']:8.3f} {v['ratio']:6.2f}")
    print(f"   all six: slice / planar = {report['ratio_all']:.2f}")
    print("\n4. Fig. 2-sized run (6 estimators, 256 x 256, 402 spokes)")
    print(f"   slice physics, acr:         {wall_slice:6.1f} s")
    print(f"   planar physics, acr_slice1: {wall_planar:6.1f} s")


if __name__ == "__main__":
    main()
