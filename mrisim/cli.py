"""The ``mrisim`` command line: ``run``, ``validate``, ``list``, ``sweep``, ``study``,
``figures``, ``trace``, ``robustness``, ``latency``, ``warmup``.

Exit status:

- 0: done;
- 1: done, but an estimator (or a sweep point) failed: it is reported in one
  line and recorded in the results, the others are complete; or an export
  (``--ismrmrd``, ``--nifti``) failed after the run's results were written
  (one line naming it; the run folder is complete without it); or an
  unexpected error (one line; ``--debug`` shows the traceback);
- 2: bad input (a malformed scenario, an unknown estimator, a missing file,
  an impossible value, an output location mrisim may not write): one line to
  stderr, nothing written;
- 130 / 143: interrupted by SIGINT (Ctrl-C) / SIGTERM, handled alike at every
  stage: one line, the temporary output removed, an earlier output left as it
  was, a sweep's worker processes ended.

Run as a program (the ``mrisim`` script, ``python -m mrisim.cli``), the
process ends once its results are written and reported, even if a plug-in
left a thread running.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path

from mrisim import __version__
from mrisim.errors import MrisimInputError

__all__ = ["main"]

EXIT_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 128 + signal.SIGINT  # 130; SIGTERM gives 128 + 15 = 143


def _parser() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "--debug", action="store_true", help="show the traceback of an unexpected error"
    )
    p = argparse.ArgumentParser(
        prog="mrisim",
        description="Simulate 2D radial MRI with prospective motion correction.",
        parents=[common],
    )
    p.add_argument("--version", action="version", version=f"mrisim {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    def command(name: str, help_text: str) -> argparse.ArgumentParser:
        return sub.add_parser(name, help=help_text, parents=[common])

    run = command("run", "simulate a scenario and write its results")
    run.add_argument("scenario", type=Path, help="scenario YAML file")
    run.add_argument("--out", type=Path, help="output folder (default mrisim-runs/NAME)")
    run.add_argument("--no-progress", action="store_true", help="hide the progress bars")
    run.add_argument("--ismrmrd", action="store_true", help="also write ISMRMRD raw data")
    run.add_argument("--nifti", action="store_true", help="also write NIfTI images")
    run.add_argument(
        "--workers",
        type=int,
        help="processes to score the estimators in (default: all cores when the run is "
        "large enough to pay for them, else 1)",
    )
    val = command("validate", "check a scenario file as run would, and exit")
    val.add_argument("scenario", type=Path)
    val.add_argument("--out", type=Path, help="output folder to check (default mrisim-runs/NAME)")
    val.add_argument("--ismrmrd", action="store_true", help="check as run --ismrmrd would")
    val.add_argument("--nifti", action="store_true", help="check as run --nifti would")
    command("list", "list the estimators, tracker presets and phantoms")
    warm = command("warmup", "compile the numba kernels into their cache (once per install)")
    warm.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    experiments = {
        "sweep": ("run a grid of scenario overrides into one table", "sweep YAML file"),
        "study": ("run a tracking-only parameter study (the paper's Fig. 1)", "study YAML file"),
        "robustness": (
            "run a robustness study (realism factors, presets)",
            "robustness study YAML file",
        ),
        "latency": (
            "run a latency study (pose error against prediction horizon)",
            "latency study YAML file",
        ),
    }
    for name, (help_text, file_help) in experiments.items():
        _experiment_options(command(name, help_text), file_help)
    tr = command("trace", "summarize a motion recording (any replay format)")
    tr.add_argument("file", type=Path, help="motion file in a replay format")
    tr.add_argument("--format", help="file format (default: guessed from the file)")
    tr.add_argument("--sample-period-s", type=float, help="sample period (the TR), untimed files")
    tr.add_argument("--plot", type=Path, help="write a plot of the motion to this PNG")
    tr.add_argument("--to-csv", type=Path, help="write the motion as mrisim's trace CSV")
    tr.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    fig = command("figures", "regenerate every image and table under results/")
    fig.add_argument("--scenarios", type=Path, default=Path("scenarios"))
    fig.add_argument("--results", type=Path, default=Path("results"))
    fig.add_argument("--workers", type=int, help="local worker processes (default: all cores)")
    fig.add_argument("--no-progress", action="store_true", help="hide the progress bars")
    fig.add_argument(
        "--only",
        nargs="+",
        metavar="NAME",
        help="rerun only these stages (scenario, sweep or study names); the rest stay",
    )
    return p


def _experiment_options(sub: argparse.ArgumentParser, file_help: str) -> None:
    """The one set of options of ``sweep``, ``study``, ``robustness`` and ``latency``."""
    sub.add_argument("file", type=Path, help=file_help)
    sub.add_argument(
        "--out", type=Path, help="output folder (default: the file's output, else mrisim-runs/NAME)"
    )
    sub.add_argument("--scheduler", help="address of a running dask.distributed scheduler")
    sub.add_argument("--workers", type=int, help="local worker processes (default: all cores)")
    sub.add_argument("--no-progress", action="store_true", help="hide the progress bars")


def _reopen_closed_streams() -> None:
    """Reopen stdout or stderr if a plug-in closed it (their file descriptors stay open)."""
    for name, fd in (("stdout", 1), ("stderr", 2)):
        stream = getattr(sys, name)
        if stream is None or stream.closed:
            try:
                setattr(sys, name, open(fd, "w", closefd=False, errors="backslashreplace"))  # noqa: SIM115
            except OSError:
                pass


def _cmd_run(args: argparse.Namespace) -> int:
    from mrisim.export.layout import ExportFailed
    from mrisim.output import output_lock
    from mrisim.run.builder import check_scenario, load_scenario, run_scenario, run_workers
    from mrisim.run.folder import write_run
    from mrisim.run.metrics import metrics_table

    _check_workers(args.workers)
    scenario = load_scenario(args.scenario)
    out = _checked_output(args, scenario)
    check_scenario(scenario, output_dir=out, ismrmrd=args.ismrmrd, nifti=args.nifti)
    with output_lock(out, where="--out" if args.out is not None else str(out)):
        run = run_scenario(
            scenario, progress=not args.no_progress, workers=run_workers(scenario, args.workers)
        )
        try:
            write_run(run, out, ismrmrd=args.ismrmrd, nifti=args.nifti)
        except ExportFailed as exc:  # the run's own results are written: report it after them
            export_failure = str(exc)
        else:
            export_failure = None
    _reopen_closed_streams()
    print(metrics_table({k: v.metrics for k, v in run.estimators.items()}))
    if run.noise_floor is not None:
        print(
            f"noise floor (gold standard + the noise, sigma {run.noise_sigma:.4g}): "
            f"NRMSE {run.noise_floor.nrmse:.4f}, SSIM {run.noise_floor.ssim:.4f}"
        )
    for failure in run.failures.values():
        print(f"mrisim: {failure.message}", file=sys.stderr)
    print(f"wrote {out}/results.h5, metrics.json, comparison.png (and .pdf), poses.png")
    if export_failure is not None:
        print(f"mrisim: {export_failure}", file=sys.stderr)
        return EXIT_FAILED
    if args.ismrmrd or scenario.output.ismrmrd:
        print(f"wrote {out}/ismrmrd/ (gold.h5 and estimators/LABEL.h5)")
    if args.nifti or scenario.output.nifti:
        print(f"wrote {out}/nifti/ (gold/ and estimators/LABEL/: magnitude and complex .nii.gz)")
    return EXIT_FAILED if run.failures else 0


def _cmd_validate(args: argparse.Namespace) -> int:
    from mrisim.run.builder import check_scenario, load_scenario

    scenario = load_scenario(args.scenario)
    out = _checked_output(args, scenario)
    check_scenario(scenario, output_dir=out, ismrmrd=args.ismrmrd, nifti=args.nifti)
    print(f"{args.scenario}: ok ({scenario.name}, {len(scenario.estimators)} estimators)")
    return 0


def _checked_output(args: argparse.Namespace, scenario: object) -> Path:
    """The run's output folder (``--out`` or :func:`mrisim.output.run_output_dir`), if mrisim
    may write it."""
    from mrisim.output import check_output_dir, run_output_dir

    if args.out is not None:
        return check_output_dir(args.out, where="--out")
    name = scenario.name  # type: ignore[attr-defined]
    source = scenario.source or "<scenario>"  # type: ignore[attr-defined]
    out = run_output_dir(name)
    return check_output_dir(out, where=f"{source}: output {out.as_posix()}")


def _cmd_list(args: argparse.Namespace) -> int:
    from mrisim.estimators.registry import BUILTINS, registered_names
    from mrisim.phantom.files import list_phantoms

    print("estimators:")
    names = registered_names()
    width = max(len(n) for n in names)
    for name in names:
        summary = BUILTINS[name].summary if name in BUILTINS else "(installed plug-in)"
        print(f"  {name:<{width}} {summary}")
    print("phantoms:   " + ", ".join(list_phantoms()))
    _list_presets()
    return 0


def _list_presets() -> None:
    from mrisim.tracker.presets import list_presets, load_preset
    from mrisim.tracker.spec import TrackerSpec, lever_arm_mm

    default = TrackerSpec()
    points, vectors = default.geometry()
    print(
        f"tracker default: {points.shape[1]} points, sigma_mm {default.sigma_mm:g}; "
        f"{vectors.shape[1]} unit vectors, sigma_vectors {default.resolved_sigma_vectors():.3g} "
        f"(sigma_mm / the lever arm, {lever_arm_mm(points):.1f} mm)"
    )
    print("tracker presets (tracker: {preset: NAME}):")
    for name in list_presets():
        preset = load_preset(name)
        spec = TrackerSpec(preset=name)
        noise = f"sigma_mm {spec.sigma_mm:g}"
        if spec.geometry()[1].size:
            noise += f", sigma_vectors {spec.resolved_sigma_vectors():.3g}"
        print(f"  {name:<18} {preset.kind}: {preset.description} [{noise}]")


def _cmd_warmup(args: argparse.Namespace) -> int:
    from mrisim.estimators.hankel.warmup import warm_up

    report = warm_up(progress=not args.no_progress)
    print(
        f"numba kernels of the Hankel solvers: {len(report.compiled)} compiled, "
        f"{len(report.loaded)} loaded from the cache, of {report.n_kernels}, "
        f"in {report.seconds:.1f} s"
    )
    if report.compiled:
        print("compiled: " + ", ".join(report.compiled))
    return 0


def _cmd_experiment(args: argparse.Namespace) -> int:
    """``sweep``, ``study``, ``robustness``, ``latency``: the one runner on the file."""
    from mrisim.experiments.runner import run_experiment

    _check_workers(args.workers)
    start = time.perf_counter()
    experiment = _experiment_kind(args.command).load(args.file)
    result = run_experiment(
        experiment,
        out=args.out,
        scheduler=args.scheduler,
        workers=args.workers,
        progress=not args.no_progress,
        t_start=start,
    )
    failures = getattr(result, "failures", [])  # a sweep's failed points
    for message in failures:
        print(f"mrisim: {message}", file=sys.stderr)
    return EXIT_FAILED if failures else 0


def _experiment_kind(command: str):  # noqa: ANN202 - one of four classes
    if command == "sweep":
        from mrisim.experiments.sweep import SweepExperiment

        return SweepExperiment
    if command == "study":
        from mrisim.experiments.study.run import StudyExperiment

        return StudyExperiment
    if command == "robustness":
        from mrisim.experiments.robustness.run import RobustnessExperiment

        return RobustnessExperiment
    from mrisim.experiments.latency.run import LatencyExperiment

    return LatencyExperiment


def _cmd_trace(args: argparse.Namespace) -> int:
    import json

    from mrisim.motion.formats import FORMATS
    from mrisim.motion.summary import (
        format_summary,
        load_for_trace,
        summarize,
        trace_figure,
        write_mrisim_csv,
    )
    from mrisim.output import atomic_output_file, check_output_file

    if args.format is not None and args.format not in FORMATS:
        raise MrisimInputError(f"--format: {args.format!r}; allowed: {', '.join(FORMATS)}")
    outputs = {  # checked by the one output rule before the recording is read
        option: check_output_file(path, where=option, suffixes=(suffix,), inputs=(args.file,))
        for option, path, suffix in (
            ("--plot", args.plot, ".png"),
            ("--to-csv", args.to_csv, ".csv"),
        )
        if path is not None
    }
    rec = load_for_trace(args.file, format=args.format, sample_period_s=args.sample_period_s)
    summary = summarize(rec)
    writers = {"--plot": trace_figure, "--to-csv": write_mrisim_csv}
    for option, path in outputs.items():
        with atomic_output_file(path, where=option) as tmp:
            writers[option](rec, tmp)
    print(json.dumps(summary.to_json()) if args.json else format_summary(summary))
    return 0


def _check_workers(workers: int | None) -> None:
    if workers is not None and workers < 1:
        raise MrisimInputError(f"--workers: must be at least 1, got {workers}")


def _cmd_figures(args: argparse.Namespace) -> int:
    from mrisim.reproduce.figures import regenerate

    _check_workers(args.workers)
    timings = regenerate(
        args.scenarios,
        args.results,
        workers=args.workers,
        progress=not args.no_progress,
        only=args.only,
    )
    what = f"{', '.join(args.only)} in" if args.only else ""
    print(f"regenerated {args.results}/ {what} {timings['total']:.1f} s".replace("  ", " "))
    return 0


def _single_threaded_blas() -> None:
    """Default BLAS to one thread, before numpy loads it.

    The estimators work on small matrices (a 52 x 52 eigendecomposition at
    w = 100), where threaded BLAS only adds synchronisation, and a loaded
    machine makes threads wait on each other. A user's own setting wins.
    """
    for var in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS"):
        os.environ.setdefault(var, "1")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``mrisim`` console script; returns the exit status.

    With ``argv`` None (the program itself, not a call from Python), the
    process ends right after the status is known, without waiting for threads
    a plug-in left running (:func:`_end_process`).
    """
    from mrisim.output import interrupts_raised

    _single_threaded_blas()
    args = _parser().parse_args(argv)
    with interrupts_raised():
        status = _dispatch(args)
    if argv is None:
        _end_process(status)
    return status


def _dispatch(args: argparse.Namespace) -> int:
    commands = {
        "run": _cmd_run,
        "validate": _cmd_validate,
        "list": _cmd_list,
        "sweep": _cmd_experiment,
        "study": _cmd_experiment,
        "robustness": _cmd_experiment,
        "latency": _cmd_experiment,
        "figures": _cmd_figures,
        "trace": _cmd_trace,
        "warmup": _cmd_warmup,
    }
    try:
        return commands[args.command](args)
    except MrisimInputError as exc:
        print(f"mrisim: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:  # the reader went away (`mrisim list | head`): stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_FAILED
    except KeyboardInterrupt as exc:
        signum = getattr(exc, "signum", signal.SIGINT)
        by = "" if signum == signal.SIGINT else f" ({signal.Signals(signum).name})"
        print(f"mrisim: interrupted{by}; nothing half-written was left", file=sys.stderr)
        return 128 + signum
    except Exception as exc:
        if args.debug:
            raise
        print(
            f"mrisim: error: {type(exc).__name__}: {_one_line(exc)} "
            "(run with --debug for the traceback)",
            file=sys.stderr,
        )
        return EXIT_FAILED


def _end_process(status: int) -> None:
    """End the program with ``status`` even if non-daemon threads are left.

    A plug-in estimator may start a thread and never stop it; Python would
    wait for it at exit, forever, after the results were written. With only
    the main thread left this returns and Python exits as usual.
    """
    others = [t for t in threading.enumerate() if t is not threading.main_thread() and not t.daemon]
    if not any(t.is_alive() for t in others):
        return
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(status)


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text if len(text) <= 2000 else text[:2000] + " ..."


if __name__ == "__main__":
    sys.exit(main())
