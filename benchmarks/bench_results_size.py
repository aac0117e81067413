"""Size of the ``receive_chain`` scenario's ``results.h5``, from a shortened run.

Usage::

    python benchmarks/bench_results_size.py [--spokes 100] [--coil-kspace] [--check] [--json]

Runs ``scenarios/receive_chain.yaml`` with ``--spokes`` spokes and three of its
estimators (``oracle``, ``static``, ``none``: the cheap ones) into a temporary
folder, measures the storage of every dataset of its ``results.h5`` and
extrapolates to the whole scenario: the datasets with a spoke axis scale with
the spoke count, those under ``estimators/`` with the number of estimators,
and the rest stays. One row of issue 27's table (goal: at most 50 MB);
``--coil-kspace`` also stores every coil's k-space (``output.coil_kspace:
true``); ``--check`` exits 1 over the goal.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import h5py
import yaml

from mrisim.cli import main as mrisim_main
from mrisim.scenario import load_scenario

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "receive_chain.yaml"
RUN_ESTIMATORS = ["oracle", "static", "none"]

#: Goal of issue 27's table (MB).
GOAL_MB = 50.0


def _storage(path: Path, n_spokes: int) -> dict[str, float]:
    """Bytes stored, split by (shared or per estimator) x (with a spoke axis or not)."""
    out = {"shared": 0.0, "shared_per_spoke": 0.0, "estimator": 0.0, "estimator_per_spoke": 0.0}

    def visit(name: str, obj: object) -> None:
        if isinstance(obj, h5py.Dataset):
            group = "estimator" if name.startswith("estimators/") else "shared"
            key = f"{group}_per_spoke" if n_spokes in obj.shape else group
            out[key] += obj.id.get_storage_size()

    with h5py.File(path, "r") as f:
        f.visititems(visit)
    return out


def run(spokes: int, *, coil_kspace: bool) -> dict[str, float]:
    """The shortened run's file size and the extrapolated size of the whole scenario (MB)."""
    full = load_scenario(SCENARIO)
    data = full.model_dump(mode="json")
    data["acquisition"]["n_spokes"] = spokes
    data["estimators"] = RUN_ESTIMATORS
    data["output"]["coil_kspace"] = coil_kspace
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "scenario.yaml"
        path.write_text(yaml.safe_dump(data))
        if mrisim_main(["run", str(path), "--out", str(Path(tmp) / "out"), "--no-progress"]):
            raise SystemExit("the shortened run failed")
        results = Path(tmp) / "out" / "results.h5"
        parts = _storage(results, spokes)
        measured = results.stat().st_size
    scale = full.acquisition.n_spokes / spokes
    per_estimator = len(full.estimators) / len(RUN_ESTIMATORS)
    whole = (
        parts["shared"]
        + parts["shared_per_spoke"] * scale
        + per_estimator * (parts["estimator"] + parts["estimator_per_spoke"] * scale)
    )
    return {"measured_mb": measured / 1e6, "receive_chain_mb": whole / 1e6}


def main() -> None:
    """Run, print, and with ``--check`` exit 1 over the goal."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--spokes", type=int, default=100)
    p.add_argument("--coil-kspace", action="store_true", help="output.coil_kspace: true")
    p.add_argument("--check", action="store_true", help="exit 1 when over the goal")
    p.add_argument("--json", action="store_true")
    args = p.parse_args()
    out = run(args.spokes, coil_kspace=args.coil_kspace)
    if args.json:
        print(json.dumps(out))
    else:
        print(
            f"results.h5: {out['measured_mb']:.1f} MB at {args.spokes} spokes and "
            f"{len(RUN_ESTIMATORS)} estimators; receive_chain (extrapolated): "
            f"{out['receive_chain_mb']:.0f} MB (goal <= {GOAL_MB:g})"
        )
    if args.check and out["receive_chain_mb"] > GOAL_MB:
        sys.exit(1)


if __name__ == "__main__":
    main()
