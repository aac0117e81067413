"""Cost of the receive chain and of the retrospective (hybrid) pass, per spoke.

Usage::

    python benchmarks/bench_receive.py [SCENARIO] [--spokes N] [--repeats 3] [--json]

On the scenario (default ``scenarios/receive_chain.yaml``; ``--spokes`` shortens
it, the motion left as it is) it prints, as medians of ``--repeats`` runs in ms
per spoke:

- ``acquire:1 coil`` and ``acquire:N coils``: recording every spoke with the
  ``static`` estimator through one uniform coil and through the scenario's
  coil array, and their ratio (the coil identity evaluates the signal model
  once per harmonic of the series);
- for every estimator of the scenario, the retrospective pass split into
  ``smooth`` (the estimator's smooth step, or the generic one), ``correct``
  (residual, moved coordinates and phase), ``density`` (weights of the moved
  spokes) and ``recon`` (the moved reconstruction of every coil and their
  combination), and ``pass`` (all of it).

BLAS runs single-threaded (``OPENBLAS_NUM_THREADS=1`` unless already set), as
the ``mrisim`` command runs it.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from mrisim.recon.nufft import Reconstructor  # noqa: E402
from mrisim.recon.spoke_correction import move_spokes, moved_density, residual_motion  # noqa: E402
from mrisim.run.builder import build_estimators, hybrid_options, prepare  # noqa: E402
from mrisim.run.hybrid import HybridOptions, smooth_poses  # noqa: E402
from mrisim.scanner.scanner import acquire  # noqa: E402
from mrisim.scenario import load_scenario, parse_scenario  # noqa: E402

DEFAULT = Path(__file__).resolve().parents[1] / "scenarios" / "receive_chain.yaml"


def _scenario(path: Path, spokes: int | None):
    scenario = load_scenario(path)
    if spokes is None:
        return scenario
    data = scenario.model_dump(mode="json")
    data["acquisition"]["n_spokes"] = spokes
    return parse_scenario(data, source=str(path), base_dir=path.resolve().parent)


def one_run(path: Path, spokes: int | None) -> dict[str, float]:
    """ms per spoke of each phase, one run."""
    scenario = _scenario(path, spokes)
    prep = prepare(scenario)
    n = prep.kx.shape[0]
    out: dict[str, float] = {}
    estimators = build_estimators(scenario, prep.motion)
    static = build_estimators(
        parse_scenario({**scenario.model_dump(mode="json"), "estimators": ["static"]}),
        prep.motion,
    )["static"]
    args = (prep.kx, prep.ky, prep.spoke_times_s, prep.true_rotations, prep.true_translations_mm)
    t = time.perf_counter()
    acquire(prep.physics, *args, static, prep.setup, prep.samples, label="static")
    out["acquire:1 coil"] = (time.perf_counter() - t) * 1e3 / n
    chain = prep.receive
    if chain.coils is not None:
        t = time.perf_counter()
        acquire(prep.physics, *args, static, prep.setup, prep.samples, label="s", coils=chain.coils)
        out[f"acquire:{chain.n_coils} coils"] = (time.perf_counter() - t) * 1e3 / n
    recon = prep.reconstructor
    retro = hybrid_options(scenario.retrospective) or HybridOptions()
    for label, est in estimators.items():
        acq = acquire(
            prep.physics, *args, est, prep.setup, prep.samples, label=label, coils=chain.coils
        )
        t0 = time.perf_counter()
        rot, trans, _ = smooth_poses(
            est, prep.setup, prep.samples, prep.spoke_times_s, options=retro, label=label
        )
        t1 = time.perf_counter()
        res = residual_motion(prep.physics, acq.rotation_hat, acq.translation_hat_mm, rot, trans)
        kx_m, ky_m, data = move_spokes(prep.kx, prep.ky, acq.kspace, res)
        t2 = time.perf_counter()
        w = moved_density(
            prep.kx,
            prep.ky,
            kx_m,
            ky_m,
            recon.weights,
            method=scenario.recon.density,
            n=scenario.image.n,
            fov_mm=scenario.image.fov_mm,
        )
        t3 = time.perf_counter()
        moved = Reconstructor(
            kx_m, ky_m, n=scenario.image.n, fov_mm=scenario.image.fov_mm, weights=w
        )
        prep.combiner.reconstruct(moved, data)
        t4 = time.perf_counter()
        for phase, dt in (
            ("smooth", t1 - t0),
            ("correct", t2 - t1),
            ("density", t3 - t2),
            ("recon", t4 - t3),
            ("pass", t4 - t0),
        ):
            out[f"{label}:{phase}"] = dt * 1e3 / n
    return out


def main() -> None:
    """Run the benchmark and print the medians."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenario", nargs="?", type=Path, default=DEFAULT)
    p.add_argument("--spokes", type=int, default=None, help="shorten the scenario")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--json", action="store_true")
    args = p.parse_args()
    runs = [one_run(args.scenario, args.spokes) for _ in range(args.repeats)]
    med = {k: float(np.median([r[k] for r in runs])) for k in runs[0]}
    if args.json:
        print(json.dumps(med, indent=2))
        return
    coils = [k for k in med if k.startswith("acquire:") and k != "acquire:1 coil"]
    print(f"{'phase':<28}{'ms/spoke':>10}")
    for key, value in med.items():
        print(f"{key:<28}{value:>10.3f}")
    if coils:
        ratio = med[coils[0]] / med["acquire:1 coil"]
        print(f"coil array / one coil: {ratio:.1f} x")


if __name__ == "__main__":
    main()
