"""Timings of the physics pieces: phantom k-space, rendering, density weights, recon.

Run: ``python benchmarks/bench_physics.py [--n 256] [--repeats 5]``. Prints the
median wall time of each step over the repeats (after one warm-up) for the
ACR slice on a Nyquist-sampled sequential radial trajectory, and the
reconstruction error against the rendered phantom inside the eroded water.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import numpy as np
from scipy import ndimage

from mrisim.phantom.files import load_phantom
from mrisim.recon.nufft import Reconstructor
from mrisim.scanner.trajectory import RadialTrajectory, nyquist_spokes


def _median_s(fn: Callable[[], object], repeats: int) -> float:
    fn()  # warm-up (imports, plan caches)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=256)
    parser.add_argument("--fov-mm", type=float, default=250.0)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    n, fov, reps = args.n, args.fov_mm, args.repeats

    ph = load_phantom("acr_slice1")
    traj = RadialTrajectory(n_spokes=nyquist_spokes(n), n=n, fov_mm=fov)
    kx, ky = traj.kspace_nominal()
    print(
        f"ACR slice 1, {len(ph.shapes)} shape entries; n={n}, FOV={fov} mm, "
        f"{traj.n_spokes} spokes x {traj.n_readout} samples = {kx.size} points"
    )

    rows = [
        ("phantom.kspace (all points)", _median_s(lambda: ph.kspace(kx, ky), reps)),
        ("phantom.image(512, supersample=4)", _median_s(lambda: ph.image(512, fov), reps)),
        (
            "Reconstructor setup, ramp",
            _median_s(lambda: Reconstructor(kx, ky, n=n, fov_mm=fov), reps),
        ),
        (
            "Reconstructor setup, pipe_menon",
            _median_s(lambda: Reconstructor(kx, ky, n=n, fov_mm=fov, density="pipe_menon"), reps),
        ),
    ]
    data = ph.kspace(kx, ky)
    ref = ph.image(n, fov, supersample=8)
    mask = ndimage.binary_erosion(np.isclose(ref, 1.0), iterations=3)
    scores = []
    for label, kw in [
        ("adjoint, ramp", {}),
        ("cg (5 it), ramp", {"method": "cg", "cg_iterations": 5}),
        ("adjoint, pipe_menon", {"density": "pipe_menon"}),
    ]:
        rec = Reconstructor(kx, ky, n=n, fov_mm=fov, **kw)
        rows.append((f"reconstruct, {label}", _median_s(lambda r=rec: r.reconstruct(data), reps)))
        img = rec.reconstruct(data)
        nrmse = np.linalg.norm((img - ref)[mask]) / np.linalg.norm(ref[mask])
        scores.append((label, nrmse, float(img.real[mask].mean())))

    width = max(len(r[0]) for r in rows)
    print(f"\n{'step':<{width}}  median s")
    for name, sec in rows:
        print(f"{name:<{width}}  {sec:8.3f}")
    print("\nreconstruction vs rendered phantom (water eroded 3 px)")
    for label, nrmse, mean in scores:
        print(f"  {label:<22s} NRMSE {nrmse:.4f}   mean water {mean:.4f}")


if __name__ == "__main__":
    main()
