"""Results on disk: a run's folder (``results.h5``, ``metrics.json``, figures).

The folder is written atomically and only where :mod:`mrisim.output` allows.
``results.h5`` describes itself: every dataset carries ``units`` and
``description`` attributes, images carry their pixel size and orientation
(and the grid's x and y coordinates as HDF5 dimension scales), large arrays
are compressed, and the inputs the run read (the resolved scenario, the
phantom file, replayed traces) are embedded, so that the file alone is
enough to reproduce the run (:func:`unpack_inputs`).

Layout (lengths in mm, times in s, k in cycles/mm):

- attrs: ``mrisim_version``, ``scenario_name``, ``seed``, ``scenario_yaml``
  (the resolved scenario, every default filled in)
- ``inputs/``: ``scenario_yaml``; ``files/FIELD`` the bytes of each file the
  run read, attribute ``path`` (``phantom``, ``motion[2].file``)
- ``grid/``: ``x_mm`` (n,), ``y_mm`` (n,): pixel centres, the images' scales
- ``trajectory/``: ``kx``, ``ky`` (n_spokes, n_readout), ``angles_rad``,
  ``spoke_times_s``
- ``truth/``: ``rotation`` (n_spokes, 3, 3), ``translation_mm`` (n_spokes, 3)
- ``tracker/``: ``t_s``, ``arrival_s``, ``y`` (n_samples, 3N+3M; NaN = missing),
  ``reference_points_mm`` (3, N), ``reference_vectors`` (3, M), ``observation_matrix``
- ``gold/``: ``kspace``, ``image`` (complex, img[y, x]); k-space is
  (n_spokes, n_readout), or (n_coils, n_spokes, n_readout) with coils. With
  coils every k-space dataset (``gold/kspace``, ``estimators/NAME/kspace``,
  ``hybrid/reacquired_kspace``) and what reconstructs it (``hybrid/kx``,
  ``ky``, ``weights``) is written only when the scenario asks for it
  (``output.coil_kspace: true``): the root attribute ``kspace_stored`` says
  whether it was
- ``estimators/NAME/``: ``kspace``, ``image``, ``rotation``, ``translation_mm``,
  ``step_ms``, ``rot_err_deg``, ``trans_err_mm``; attrs ``nrmse``, ``ssim``; a
  failed estimator has no datasets and an ``error`` attribute
- with coils or noise, ``receive/``: attrs ``n_coils``, ``combination``,
  ``noise_sigma``, ``snr``, ``noise_pairing``; with coils also ``maps``
  (n_coils, n, n), ``noise_correlation``, ``coil_positions_mm``,
  ``frequencies_per_mm``, ``coefficients``; with noise ``noise_floor/image``
  with attrs ``nrmse``, ``ssim``
- with retrospective correction, ``estimators/NAME/hybrid/``: ``image``,
  ``rotation``, ``translation_mm`` (the retrospective poses),
  ``applied_rotation``, ``applied_translation_mm``, ``spoke_times_s``, ``kx``,
  ``ky``, ``weights``, ``residual_in_plane_rad``, ``residual_shift_mm``,
  ``residual_through_plane_deg``, ``residual_through_plane_mm``,
  ``correction_factor``, ``correction_in_plane_deg``, ``correction_shift_mm``
  (what was applied of the residual, per spoke), ``rot_err_deg``,
  ``trans_err_mm``, ``reacquired`` (spoke indices) and, when spokes were
  reacquired, ``reacquired_kspace``; attrs ``nrmse``, ``ssim``, ``smoother``,
  ``added_scan_time_s``, ``smooth_ms``, ``pass_ms``
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from mrisim.config import parse_yaml
from mrisim.export.layout import ExportFailed
from mrisim.geometry.grid import pixel_centres_mm, pixel_size_mm
from mrisim.output import atomic_output_dir, deferred_interrupts
from mrisim.run.exports import write_exports
from mrisim.run.figures import comparison_figure, pose_figure
from mrisim.run.hybrid import HybridResult
from mrisim.run.simulation import RunInfo, RunInputs, RunResult
from mrisim.scanner.slice_physics import SlicePhysics
from mrisim.scanner.trajectory import RadialTrajectory

__all__ = [
    "write_run",
    "write_results_h5",
    "write_exports",
    "write_json",
    "read_results_h5",
    "unpack_inputs",
]

#: Image orientation, as an attribute of every image dataset (mrisim.geometry.grid's convention).
IMAGE_AXES = (
    "img[i, j]: row i is y, column j is x; pixel centre x = (j - n/2) D, y = (n/2 - 1 - i) D, "
    "D = fov_mm / n; row 0 is the top (largest y)"
)

_COMPRESS_ABOVE = 1024  # elements: smaller arrays are stored plainly


def _strict(obj: Any, where: str, reasons: dict[str, str]) -> Any:
    """``obj`` with every non-finite float as None, its place and value noted in ``reasons``."""
    if isinstance(obj, dict):
        return {k: _strict(v, f"{where}.{k}" if where else str(k), reasons) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_strict(v, f"{where}[{i}]", reasons) for i, v in enumerate(obj)]
    if isinstance(obj, float | np.floating) and not math.isfinite(obj):
        reasons[where] = f"{float(obj)} (not a finite number; JSON has none, so it is null)"
        return None
    return obj


def write_json(path: str | Path, data: Any) -> None:
    """Write ``data`` as indented, strict JSON.

    JSON has no NaN or infinity: a non-finite number is written as ``null``
    and, for a mapping, its place and value are listed under ``null_values``.
    """
    reasons: dict[str, str] = {}
    strict = _strict(data, "", reasons)
    if reasons and isinstance(strict, dict):
        strict["null_values"] = reasons
    text = json.dumps(strict, indent=2, allow_nan=False)
    Path(path).write_text(text + "\n", encoding="utf-8")


def _put(group: h5py.Group, name: str, data: Any, units: str, description: str) -> h5py.Dataset:
    """A dataset with its units and meaning; compressed when large."""
    arr = np.asarray(data)
    kwargs: dict[str, Any] = {}
    if arr.size > _COMPRESS_ABOVE:
        kwargs = {"compression": "gzip", "compression_opts": 4, "shuffle": True}
    ds = group.create_dataset(name, data=arr, **kwargs)
    ds.attrs["units"] = units
    ds.attrs["description"] = description
    return ds


def _put_image(
    group: h5py.Group, name: str, image: Any, description: str, grid: h5py.Group, fov_mm: float
) -> None:
    n = np.shape(image)[0]
    ds = _put(group, name, image, "relative intensity (water = 1)", description)
    ds.attrs["pixel_size_mm"] = pixel_size_mm(n, fov_mm)
    ds.attrs["fov_mm"] = fov_mm
    ds.attrs["axes"] = IMAGE_AXES
    ds.dims[0].label, ds.dims[1].label = "y_mm", "x_mm"
    ds.dims[0].attach_scale(grid["y_mm"])
    ds.dims[1].attach_scale(grid["x_mm"])


def write_results_h5(path: str | Path, run: RunResult) -> None:
    """Write everything a run produced, in the layout of this module's docstring."""
    prep = run.inputs
    info = prep.info
    fov_mm, n = prep.fov_mm, prep.n
    with h5py.File(path, "w") as f:
        f.attrs["mrisim_version"] = run.version
        f.attrs["scenario_name"] = info.name
        f.attrs["seed"] = info.seed
        f.attrs["scenario_yaml"] = info.resolved_yaml
        _write_inputs(f.create_group("inputs"), info)
        g = f.create_group("grid")
        x_mm, y_mm = pixel_centres_mm(n, fov_mm)
        _put(g, "x_mm", x_mm, "mm", "x of the pixel centre of each image column")
        _put(g, "y_mm", y_mm, "mm", "y of the pixel centre of each image row (row 0 is the top)")
        g["x_mm"].make_scale("x_mm")
        g["y_mm"].make_scale("y_mm")
        g = f.create_group("trajectory")
        nominal = "nominal spoke coordinates in the FOV frame, acquisition order"
        _put(g, "kx", prep.kx, "cycles/mm", f"kx of the {nominal}")
        _put(g, "ky", prep.ky, "cycles/mm", f"ky of the {nominal}")
        _put(g, "angles_rad", _trajectory(prep).angles_rad, "rad", "nominal angle of each spoke")
        _put(g, "spoke_times_s", prep.spoke_times_s, "s", "acquisition time of each spoke")
        g = f.create_group("truth")
        _put(g, "rotation", prep.true_rotations, "1", "true rotation R of the object per spoke")
        _put(g, "translation_mm", prep.true_translations_mm, "mm", "true translation d per spoke")
        _write_tracker(f.create_group("tracker"), prep)
        g = f.create_group("gold")
        kspace = prep.receive.coils is None or info.coil_kspace
        f.attrs["kspace_stored"] = kspace
        if kspace:
            _put(g, "kspace", run.gold_kspace, "a.u.", "gold-standard spokes (no residual motion)")
        _put_image(g, "image", run.gold_image, "gold-standard reconstruction", f["grid"], fov_mm)
        est_group = f.create_group("estimators")
        for entry in prep.estimators:
            g = est_group.create_group(entry.label)
            g.attrs["kind"] = entry.kind
            if entry.label in run.failures:
                g.attrs["error"] = run.failures[entry.label].message
                continue
            _write_estimator(g, run.estimators[entry.label], f["grid"], fov_mm, kspace=kspace)
        if prep.receive.coils is not None or run.noise_floor is not None:
            _write_receive(f.create_group("receive"), run)


def _write_receive(g: h5py.Group, run: RunResult) -> None:
    """The ``receive/`` group: coils, their maps and noise correlation, the noise and its floor."""
    prep = run.inputs
    chain = prep.receive
    snr = prep.info.snr
    g.attrs["n_coils"] = chain.n_coils
    g.attrs["combination"] = prep.combiner.method if chain.coils is not None else "none"
    g.attrs["noise_sigma"] = run.noise_sigma
    g.attrs["snr"] = np.nan if snr is None else snr
    g.attrs["noise_pairing"] = chain.noise_pairing
    if chain.coils is not None:
        coils = chain.coils
        maps = coils.maps(prep.n, prep.fov_mm)
        _put(g, "maps", maps, "1", "coil sensitivity maps on the image grid (n_coils, n, n)")
        _put(g, "noise_correlation", chain.correlation, "1", "coil noise correlation matrix")
        _put(g, "coil_positions_mm", coils.positions_mm, "mm", "coil centres, scanner frame")
        _put(
            g,
            "frequencies_per_mm",
            coils.frequencies_per_mm,
            "cycles/mm",
            "plane-wave frequencies f_j of the sensitivity series",
        )
        _put(g, "coefficients", coils.coefficients, "1", "series coefficients a_j per coil")
    if run.noise_floor is not None:
        floor = g.create_group("noise_floor")
        grid = g.file["grid"]
        _put_image(
            floor,
            "image",
            run.noise_floor.image,
            "gold standard + the noise",
            grid,
            prep.fov_mm,
        )
        floor.attrs["nrmse"] = run.noise_floor.nrmse
        floor.attrs["ssim"] = run.noise_floor.ssim


def _write_hybrid(
    g: h5py.Group, hybrid: HybridResult, grid: h5py.Group, fov_mm: float, *, kspace: bool
) -> None:
    """An estimator's ``hybrid/`` group (layout in the module docstring); ``kspace``: with the
    reacquired spokes' k-space and the moved spokes' coordinates and weights."""
    _put_image(g, "image", hybrid.image, "hybrid (prospective + retrospective) image", grid, fov_mm)
    _put(g, "rotation", hybrid.rotations, "1", "retrospective rotation estimate per spoke")
    _put(g, "translation_mm", hybrid.translations_mm, "mm", "retrospective translation estimate")
    _put(g, "applied_rotation", hybrid.applied_rotations, "1", "rotation applied prospectively")
    _put(
        g,
        "applied_translation_mm",
        hybrid.applied_translations_mm,
        "mm",
        "shift applied prospectively",
    )
    _put(g, "spoke_times_s", hybrid.spoke_times_s, "s", "times of the spokes reconstructed")
    if kspace:  # what reconstructs the k-space: of no use without it
        _put(g, "kx", hybrid.kx, "cycles/mm", "kx of the corrected (moved) spokes")
        _put(g, "ky", hybrid.ky, "cycles/mm", "ky of the corrected (moved) spokes")
        _put(g, "weights", hybrid.weights, "(cycles/mm)^2", "density weights of the moved spokes")
    res = hybrid.residual
    _put(
        g, "residual_in_plane_rad", res.in_plane_rad, "rad", "in-plane residual rotation estimated"
    )
    _put(g, "residual_shift_mm", res.shift_mm, "mm", "in-plane residual shift estimated")
    _put(
        g,
        "residual_through_plane_deg",
        res.through_plane_deg,
        "deg",
        "residual tilt, not corrected",
    )
    _put(
        g,
        "residual_through_plane_mm",
        res.through_plane_mm,
        "mm",
        "residual z shift, not corrected",
    )
    _put(g, "correction_factor", hybrid.correction_factor, "1", "fraction of the residual applied")
    _put(g, "correction_in_plane_deg", hybrid.correction_in_plane_deg, "deg", "rotation applied")
    _put(g, "correction_shift_mm", hybrid.correction_shift_mm, "mm", "in-plane shift applied")
    _put(g, "rot_err_deg", hybrid.rot_err_deg, "deg", "angle of the retrospective estimate's error")
    _put(g, "trans_err_mm", hybrid.trans_err_mm, "mm", "retrospective translation error")
    _put(g, "reacquired", hybrid.reacquired, "1", "indices of the spokes reacquired at the end")
    if kspace and hybrid.reacquisition is not None:
        _put(g, "reacquired_kspace", hybrid.reacquisition.kspace, "a.u.", "reacquired spokes")
    g.attrs["nrmse"] = hybrid.nrmse
    g.attrs["ssim"] = hybrid.ssim
    g.attrs["smoother"] = hybrid.smoother
    g.attrs["added_scan_time_s"] = hybrid.added_scan_time_s
    g.attrs["smooth_ms"] = hybrid.smooth_ms
    g.attrs["pass_ms"] = hybrid.pass_ms


def _trajectory(prep: RunInputs) -> RadialTrajectory:
    """The run's trajectory (a run built from a scenario always has one)."""
    if prep.trajectory is None:
        raise ValueError("a run's results need the scanner's trajectory")
    return prep.trajectory


def _write_inputs(group: h5py.Group, info: RunInfo) -> None:
    group["scenario_yaml"] = info.resolved_yaml
    group["scenario_yaml"].attrs["description"] = "the resolved scenario, every default filled in"
    files = group.create_group("files")
    for field, path in info.input_files.items():
        ds = files.create_dataset(field, data=np.void(Path(path).read_bytes()))
        ds.attrs["path"] = str(path)
        ds.attrs["description"] = f"the bytes of the file the scenario's {field} named"


def _write_tracker(g: h5py.Group, prep: Any) -> None:
    setup = prep.setup
    _put(g, "t_s", [s.t_s for s in prep.samples], "s", "time each tracker sample was taken")
    _put(g, "arrival_s", [s.arrival_s for s in prep.samples], "s", "time it reached the estimator")
    _put(
        g,
        "y",
        np.array([s.y for s in prep.samples]),
        "mm (point rows), vector units (vector rows)",
        "observations [vec(P); vec(V)] per sample, column-major; NaN = missing",
    )
    _put(g, "reference_points_mm", setup.points_mm, "mm", "reference points P0 (3, N)")
    _put(g, "reference_vectors", setup.vectors, "vector units", "reference vectors V0 (3, M)")
    _put(g, "observation_matrix", setup.observation_matrix, "mixed", "B of y = B [vec(R); d]")
    g.attrs["sigma_points_mm"] = setup.sigma_points_mm
    g.attrs["sigma_vectors"] = setup.sigma_vectors
    g.attrs["period_s"] = setup.period_s
    g.attrs["latency_s"] = setup.latency_s


def _write_estimator(
    g: h5py.Group, res: Any, grid: h5py.Group, fov_mm: float, *, kspace: bool
) -> None:
    acq = res.acquisition
    if kspace:
        _put(g, "kspace", acq.kspace, "a.u.", "recorded spokes at their nominal coordinates")
    _put_image(g, "image", res.image, "reconstruction of the recorded spokes", grid, fov_mm)
    _put(g, "rotation", acq.rotation_hat, "1", "rotation the FOV was updated with, per spoke")
    _put(g, "translation_mm", acq.translation_hat_mm, "mm", "translation of the FOV update")
    _put(g, "step_ms", acq.step_ms, "ms", "wall time of the estimator's updates and predict")
    _put(g, "rot_err_deg", res.rot_err_deg, "deg", "angle of R_hat^T R per spoke")
    _put(g, "trans_err_mm", res.trans_err_mm, "mm", "|d - d_hat| per spoke")
    g.attrs["nrmse"] = res.nrmse
    g.attrs["ssim"] = res.ssim
    if res.hybrid is not None:
        _write_hybrid(g.create_group("hybrid"), res.hybrid, grid, fov_mm, kspace=kspace)


def _slice_residuals(run: RunResult) -> dict[str, str]:
    """Per estimator, the mean through-plane residual of the slice: tilt (deg) and shift (mm).

    With ``Q = R_hat^T R`` and ``delta = R_hat^T (d - d_hat)`` per spoke, the
    tilt is the angle between ``Q z`` and ``z`` and the shift ``|delta_z|``.
    """
    inputs = run.inputs
    notes = {}
    for label, res in run.estimators.items():
        acq = res.acquisition
        q = np.einsum("sji,sjk->sik", acq.rotation_hat, inputs.true_rotations)
        tilt = np.degrees(np.arccos(np.clip(q[:, 2, 2], -1.0, 1.0)))
        d = inputs.true_translations_mm - acq.translation_hat_mm
        shift = np.abs(np.einsum("sji,sj->si", acq.rotation_hat, d)[:, 2])
        notes[label] = f"slice tilt {tilt.mean():.2f}°, shift {shift.mean():.2f} mm"
    return notes


def write_run(
    run: RunResult, out_dir: str | Path, *, ismrmrd: bool = False, nifti: bool = False
) -> None:
    """Write ``results.h5``, ``metrics.json``, ``comparison.png`` (and its vector twin
    ``comparison.pdf``) and ``poses.png``.

    With ``ismrmrd`` (or the scenario's ``output.ismrmrd``) also ISMRMRD raw
    data and with ``nifti`` (or ``output.nifti``) NIfTI images of the gold
    standard and every estimator (:mod:`mrisim.export.layout` has the names),
    written last (:func:`mrisim.run.exports.write_exports`). The folder appears complete or
    not at all, and only where :func:`mrisim.output.check_output_dir` allows
    (a SIGINT or SIGTERM during the HDF5 writes is delivered once they end);
    failed estimators are in ``metrics.json`` (``{"error": ...}``) and
    ``results.h5``, not in the figures or exports. With slice physics the
    comparison figure adds zoomed rows of the slice-thickness ramps and
    slice-position bars (where the phantom names those regions) and each
    panel's mean through-plane residual, and the pose figure has its
    through-plane rows.

    Raises
    ------
    ExportFailed
        After the folder is written without them, when an export failed (one
        line each, naming the export).
    """
    inputs = run.inputs
    sliced = isinstance(inputs.physics, SlicePhysics)
    panels = {k: (v.image, v.nrmse, v.ssim) for k, v in run.estimators.items() if k != "oracle"}
    regions = inputs.phantom.regions
    names = {"slice_thickness_insert": "thickness ramps", "slice_position_bars": "position bars"}
    extra = {v: regions[k] for k, v in names.items() if sliced and k in regions}
    hybrid = {
        k: (v.hybrid.image, v.hybrid.nrmse, v.hybrid.ssim)
        for k, v in run.estimators.items()
        if k != "oracle" and v.hybrid is not None
    }
    floor = run.noise_floor
    with atomic_output_dir(out_dir, kind="run") as tmp:
        with deferred_interrupts():  # h5py would swallow a Ctrl-C raised inside it
            write_results_h5(tmp / "results.h5", run)
        write_json(tmp / "metrics.json", run.metrics_json())
        comparison_figure(
            tmp / "comparison.png",
            run.gold_image,
            panels,
            fov_mm=inputs.fov_mm,
            inset_mm=inputs.phantom.regions.get("resolution_insert"),
            title=inputs.info.name,
            extra_insets=extra,
            notes=_slice_residuals(run) if sliced else None,
            hybrid_panels=hybrid or None,
            hybrid_reference=(
                None if floor is None else ("noise floor", floor.image, floor.nrmse, floor.ssim)
            ),
        )
        estimates = {
            k: (v.acquisition.rotation_hat, v.acquisition.translation_hat_mm)
            for k, v in run.estimators.items()
        }
        pose_figure(
            tmp / "poses.png",
            inputs.spoke_times_s,
            inputs.true_rotations,
            inputs.true_translations_mm,
            estimates,
            title=inputs.info.name,
            through_plane=True if sliced else None,
        )
        with deferred_interrupts():
            failed = write_exports(
                run, tmp, ismrmrd=ismrmrd or inputs.info.ismrmrd, nifti=nifti or inputs.info.nifti
            )
    if failed:
        raise ExportFailed("; ".join(failed))


def read_results_h5(path: str | Path) -> dict[str, Any]:
    """Read a ``results.h5`` back into nested dicts of arrays (attrs under ``"attrs"``)."""

    def visit(group: h5py.Group) -> dict[str, Any]:
        out: dict[str, Any] = {"attrs": dict(group.attrs)}
        for key, item in group.items():
            out[key] = visit(item) if isinstance(item, h5py.Group) else item[()]
        return out

    with h5py.File(path, "r") as f:
        return visit(f)


def unpack_inputs(results_h5: str | Path, dest_dir: str | Path) -> Path:
    """Write the inputs embedded in a ``results.h5`` into ``dest_dir``; return the scenario.

    The scenario (resolved, every default filled in) is written as
    ``scenario.yaml`` with its phantom and replayed traces beside it, under
    the names the run read them by; ``mrisim run`` on it reproduces the run.
    ``dest_dir`` must be new or empty.
    """
    import yaml

    dest = Path(dest_dir)
    if dest.exists() and any(dest.iterdir()):
        raise FileExistsError(f"{dest} is not empty")
    dest.mkdir(parents=True, exist_ok=True)
    with h5py.File(results_h5, "r") as f:
        data = parse_yaml(f["inputs/scenario_yaml"][()].decode(), source=str(results_h5))
        for field, ds in f["inputs/files"].items():
            name = f"{field.replace('[', '_').replace('].', '_').replace(']', '')}_"
            target = dest / (name + Path(ds.attrs["path"]).name)
            target.write_bytes(ds[()].tobytes())
            if field == "phantom":
                data["phantom"] = target.name
            else:  # motion[i].file
                index = int(field.split("[")[1].split("]")[0])
                data["motion"][index]["file"] = target.name
    scenario = dest / "scenario.yaml"
    scenario.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return scenario
