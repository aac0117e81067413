"""NRMSE per unit of residual motion, per degree of freedom, for acr, shepp_logan3d and mni152.

Run: ``python benchmarks/sensitivity_phantoms.py [--n 64] [--spokes 100] [--mm 1] [--deg 1]``.
For each phantom (slice1, 5 mm rectangular slab, slice physics), the image of
a scan in which every spoke sees the same residual pose (the object moved by
``--mm`` along x, y or z, or turned by ``--deg`` about x, y or z, with the
FOV left at the reference) is scored against the motion-free gold standard
(same trajectory and reconstruction), inside the phantom's default score mask
(``object`` for shepp_logan3d and mni152, the whole FOV for acr). A constant
residual is the simplest probe of which degrees of freedom reach the image:
an in-plane shift is a pure phase ramp that the image shows as a shift, a
through-plane one changes what the slab cuts. Prints NRMSE per mm and per
degree (the NRMSE at the given size divided by it). Small grid by default
(64 x 64, 100 golden-angle spokes, adjoint NUFFT with ramp weights).

``--residuals FILE.h5 [FILE.h5 ...]`` instead reads runs' ``results.h5`` and
prints, per estimator, the mean absolute residual of the slice per degree of
freedom over the spokes: with ``Q = R_hat^T R`` and ``delta = R_hat^T (d -
d_hat)`` (the object's pose in the FOV frame the scanner applied), the shift
``delta`` (mm) and the rotation vector of ``Q`` (deg), each component in the
FOV frame (x, y in-plane; z through the slab).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402

import numpy as np  # noqa: E402

from mrisim.geometry.pose import Pose  # noqa: E402
from mrisim.phantom.files import load_phantom  # noqa: E402
from mrisim.phantom.slice_profile import SliceProfile  # noqa: E402
from mrisim.recon.nufft import Reconstructor  # noqa: E402
from mrisim.run.metrics import ScoreMask  # noqa: E402
from mrisim.scanner.slice_physics import SlicePhysics  # noqa: E402
from mrisim.scanner.trajectory import RadialTrajectory  # noqa: E402

PHANTOMS = ("acr", "shepp_logan3d", "mni152")
DOFS = ("x", "y", "z", "rx", "ry", "rz")


def residual(dof: str, mm: float, deg: float) -> Pose:
    """The object's pose for one degree of freedom's residual."""
    rot, shift = np.zeros(3), np.zeros(3)
    if dof.startswith("r"):
        rot["xyz".index(dof[1])] = deg
    else:
        shift["xyz".index(dof)] = mm
    return Pose.from_euler_deg(rot, shift)


def print_residuals(path: str) -> None:
    """Per estimator of a run's results.h5, the mean |residual| per degree of freedom."""
    import h5py
    from scipy.spatial.transform import Rotation

    with h5py.File(path, "r") as f:
        r_true = f["truth/rotation"][()]
        d_true = f["truth/translation_mm"][()]
        print(path)
        print(
            f"{'estimator':<12}"
            + "".join(f"{d + (' deg' if d[0] == 'r' else ' mm'):>10}" for d in DOFS)
        )
        for label, g in f["estimators"].items():
            r_hat, d_hat = g["rotation"][()], g["translation_mm"][()]
            q = np.einsum("sji,sjk->sik", r_hat, r_true)
            delta = np.einsum("sji,sj->si", r_hat, d_true - d_hat)
            rotvec = np.degrees(Rotation.from_matrix(q).as_rotvec())
            row = np.concatenate([np.abs(delta).mean(0), np.abs(rotvec).mean(0)])
            print(f"{label:<12}" + "".join(f"{v:>10.4f}" for v in row))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=64)
    parser.add_argument("--spokes", type=int, default=100)
    parser.add_argument("--mm", type=float, default=1.0)
    parser.add_argument("--deg", type=float, default=1.0)
    parser.add_argument("--residuals", nargs="+", metavar="RESULTS_H5", help="runs to read")
    args = parser.parse_args()
    if args.residuals:
        for path in args.residuals:
            print_residuals(path)
        return
    traj = RadialTrajectory(
        n_spokes=args.spokes, n=args.n, fov_mm=250.0, oversampling=2, ordering="golden"
    )
    kx, ky = traj.kspace_nominal()
    recon = Reconstructor(kx, ky, n=args.n, fov_mm=250.0, method="adjoint", density="ramp")
    k = np.stack([kx.ravel(), ky.ravel()])
    print(
        f"{'phantom':<16}"
        + "".join(f"{d + (' /deg' if d[0] == 'r' else ' /mm'):>11}" for d in DOFS)
    )
    for name in PHANTOMS:
        phantom = load_phantom(name)
        physics = SlicePhysics(
            phantom, SliceProfile(thickness_mm=5.0), phantom.slice_position_mm("slice1")
        )
        ident = Pose.identity()
        gold = recon.reconstruct(physics.signal(k, ident, ident).reshape(kx.shape))
        scorer = ScoreMask(rule=getattr(phantom, "score_mask", "none")).scorer(gold)
        row = []
        for dof in DOFS:
            pose = residual(dof, args.mm, args.deg)
            image = recon.reconstruct(physics.signal(k, pose, ident).reshape(kx.shape))
            size = args.deg if dof[0] == "r" else args.mm
            row.append(scorer.nrmse(image, gold) / size)
        print(f"{name:<16}" + "".join(f"{v:>11.4f}" for v in row), flush=True)


if __name__ == "__main__":
    main()
