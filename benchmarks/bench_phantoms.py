"""Cost per spoke of the anatomical phantoms' slice physics against the ACR phantom's.

Run: ``python benchmarks/bench_phantoms.py [--spokes N] [--n N]``. Times
:meth:`mrisim.scanner.slice_physics.SlicePhysics.signal` spoke by spoke, for
``acr`` (slice 1), ``shepp_logan3d`` (slice1) and ``mni152`` (slice1), 5 mm
rectangular slab, on the same golden-angle trajectory (``n`` x ``n`` image,
250 mm FOV, readout oversampling 2) and the same poses: a residual of 1.5 deg
about x, 0.8 deg about y and 0.6 mm along z with a 1 mm in-plane shift, so
that every spoke takes the general (moved) path. Prints the median and 95th
percentile per spoke (ms), each phantom's ratio to ``acr``, and the
extrapolated cost of a Fig. 2-sized run's recording (six estimators x 402
spokes; the oracle's spokes take the motion-free path, which is no cheaper
for the voxel phantom). The first spoke of each phantom (loading, caches) is
excluded. BLAS is set to one thread unless already set.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from mrisim.geometry.pose import Pose  # noqa: E402
from mrisim.phantom.files import load_phantom  # noqa: E402
from mrisim.phantom.slice_profile import SliceProfile  # noqa: E402
from mrisim.scanner.slice_physics import SlicePhysics  # noqa: E402
from mrisim.scanner.trajectory import RadialTrajectory  # noqa: E402

PHANTOMS = ("acr", "shepp_logan3d", "mni152")


def time_phantom(name: str, trajectory: RadialTrajectory, n_spokes: int) -> list[float]:
    """Per-spoke times (ms) of the moved slice signal, first spoke excluded."""
    phantom = load_phantom(name)
    physics = SlicePhysics(
        phantom, SliceProfile(thickness_mm=5.0), phantom.slice_position_mm("slice1")
    )
    true = Pose.from_euler_deg([1.5, 0.8, 0.0], [1.0, 0.0, 0.6])
    estimate = Pose.identity()
    kx, ky = trajectory.kspace_nominal()
    times = []
    for s in range(n_spokes + 1):
        k = np.stack([kx[s], ky[s]])
        start = time.perf_counter()
        physics.signal(k, true, estimate)
        times.append(1e3 * (time.perf_counter() - start))
    return times[1:]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spokes", type=int, default=10, help="spokes timed per phantom")
    parser.add_argument("--n", type=int, default=256, help="image matrix size")
    args = parser.parse_args()
    trajectory = RadialTrajectory(
        n_spokes=args.spokes + 1, n=args.n, fov_mm=250.0, oversampling=2, ordering="golden"
    )
    medians = {}
    print(f"{'phantom':<16}{'median ms':>11}{'p95 ms':>9}{'x acr':>8}{'Fig.2 rec. s':>14}")
    for name in PHANTOMS:
        times = time_phantom(name, trajectory, args.spokes)
        medians[name] = statistics.median(times)
        p95 = float(np.percentile(times, 95))
        ratio = medians[name] / medians["acr"]
        fig2_s = 6 * 402 * medians[name] / 1e3
        print(f"{name:<16}{medians[name]:>11.2f}{p95:>9.2f}{ratio:>8.1f}{fig2_s:>14.0f}")


if __name__ == "__main__":
    main()
