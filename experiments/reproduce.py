"""One command that regenerates every table and figure of the study under ``results/``.

Usage::

    python3 -m experiments.reproduce            # full run (paper's GA settings)
    python3 -m experiments.reproduce --quick    # smoke run, well under a minute
    python3 -m experiments.reproduce --out DIR --seed 1
    python3 -m experiments.reproduce --two-area # then the two-area study into results/two_area

Writes: ``report.md``, ``summary.json``, ``table2_eigenvalues.json``, ``table3_parameters.json``,
``table4_time_domain.{json,csv}``, ``table4_cct.json``, ``robustness.json``, ``swing_sweep.json``
(:func:`experiments.evaluate.swing_sweep`), ``farm_types.json``,
``controllers.json`` (reloadable with :func:`experiments.report.load_controllers`),
``modal_tables.txt``, ``turbulence.{json,md}`` (:mod:`experiments.turbulence`),
``heldout.{json,md}`` (:mod:`experiments.heldout`: the held-out test family), ``tcsc_signals.json``
(:mod:`experiments.tcsc_signals`: the TCSC controller on a local and on a delayed signal) and the
PNG figures.

The results are all-or-nothing: ``--out`` is checked (a directory, or a path that can be created,
in a writable parent) before any computation; every file is written into a temporary sibling
folder ``.<name>.tmp-<pid>-<random>``, which replaces the output folder only once every file is
written (:func:`write_results_atomically`): the old folder is renamed to ``.<name>.bak-<pid>``, the
new one to ``<name>``, then the backup is removed. Files of the old folder that the run does not
write (a user's notes) are carried into the new one first. After a failure or Ctrl-C the
temporary folder is removed and the previous results are left as they were; should the process
die between the two renames, they are in ``.<name>.bak-<pid>`` (rename it back).
"""

from __future__ import annotations

import argparse
import concurrent.futures
import contextlib
import logging
import multiprocessing
import os
import platform
import shutil
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import replace
from datetime import datetime, timezone
from pathlib import Path
from typing import TypeVar

import matplotlib

matplotlib.use("Agg")

import torch  # noqa: E402

from powersys import linearize, wind  # noqa: E402
from powersys.controllers import controller_to_dict  # noqa: E402
from powersys.simulate import standard_disturbances  # noqa: E402
from torchanfis import plot_membership, rule_strings  # noqa: E402

from . import (  # noqa: E402
    evaluate,
    figures,
    heldout,
    refinement,
    report,
    tcsc_signals,
    turbulence,
)
from .config import CONTROLLERS, MAIN_FARM, StudyConfig, farm_case  # noqa: E402
from .design import design_all, design_parameters, study_operating_points  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
#: The largest ``--seed``: the seeds feed ``torch.Generator.manual_seed`` (unsigned 64 bits).
MAX_SEED = 2**64 - 1

logger = logging.getLogger(__name__)
T = TypeVar("T")


def _titled(fig, title: str):
    """``fig`` with ``title`` above its panels."""
    fig.suptitle(title)
    return fig


def _log(msg: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)


class OutputFolderError(ValueError):
    """``--out`` cannot hold the results (raised before any computation)."""


def _probe_writable(folder: Path) -> None:
    """Create and delete a temporary file in ``folder``; raises ``OSError`` if that fails."""
    fd, name = tempfile.mkstemp(prefix=".write-probe-", dir=folder)
    os.close(fd)
    os.unlink(name)


def _is_within(path: Path, folder: Path) -> bool:
    return path == folder or folder in path.parents


def check_output_folder(out: Path | str) -> Path:
    """Check that ``out`` can receive the results, before any computation.

    Parameters
    ----------
    out : path
        The output folder: an existing directory, or a path to create.

    Returns
    -------
    Path
        ``out`` made absolute, symbolic links resolved (the folder the results replace).

    Raises
    ------
    OutputFolderError
        ``out`` exists and is not a directory; it is the filesystem root, the current directory,
        the project's folder or one of their parents (the swap would replace them); its nearest
        existing parent is not a directory or not writable (a file is created there and deleted);
        or the existing folder cannot be read or written.
    """
    given = out
    out = Path(out).expanduser().resolve()
    where = f"--out {given}" if str(given) == str(out) else f"--out {given} ({out})"
    if os.path.lexists(out) and not out.is_dir():
        raise OutputFolderError(f"{where}: exists and is not a directory")
    if out.parent == out:
        raise OutputFolderError(f"{where}: is the filesystem root")
    try:
        cwd = Path.cwd().resolve()
    except OSError:  # the current directory was removed
        cwd = None
    for name, folder in (("the current directory", cwd), ("the project's folder", ROOT)):
        if folder is not None and _is_within(folder, out):
            raise OutputFolderError(f"{where}: is {name} or one of its parents; the results "
                                    f"replace the whole folder, give a folder of their own")
    parent = out.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise OutputFolderError(f"{where}: its parent {parent} is not a directory")
    try:
        _probe_writable(parent)
    except OSError as exc:
        raise OutputFolderError(f"{where}: cannot create files in its parent folder {parent} "
                                f"({exc.strerror or exc})") from exc
    if out.is_dir():
        try:
            with os.scandir(out) as entries:
                next(entries, None)
            _probe_writable(out)
        except OSError as exc:
            raise OutputFolderError(f"{where}: the existing folder cannot be read or written "
                                    f"({exc.strerror or exc})") from exc
    return out


def _warn_stale_backups(out: Path) -> None:
    """Log the backups ``.<name>.bak-*`` that a run killed mid-swap left beside ``out``."""
    stale = sorted(out.parent.glob(f".{out.name}.bak-*")) if out.parent.is_dir() else []
    if stale:
        logger.warning("backup folder(s) of an interrupted run beside %s: %s; if %s is missing "
                       "or incomplete, its previous results are there", out,
                       ", ".join(map(str, stale)), out)


def _backup_path(out: Path) -> Path:
    """A free sibling name ``.<name>.bak-<pid>`` (``-<n>`` appended while taken)."""
    base = out.parent / f".{out.name}.bak-{os.getpid()}"
    path, n = base, 0
    while os.path.lexists(path):
        n += 1
        path = base.with_name(f"{base.name}-{n}")
    return path


def _carry_user_files(old: Path, new: Path) -> list[str]:
    """Copy the entries of ``old`` that ``new`` lacks into ``new`` (hard links where possible,
    symbolic links as links); returns their names."""
    def link_or_copy(src: str, dst: str) -> None:
        try:
            os.link(src, dst, follow_symlinks=False)
        except OSError:
            shutil.copy2(src, dst, follow_symlinks=False)

    carried = []
    with os.scandir(old) as entries:
        for entry in entries:
            dst = new / entry.name
            if os.path.lexists(dst):
                continue
            if entry.is_symlink():
                os.symlink(os.readlink(entry.path), dst)
            elif entry.is_dir():
                shutil.copytree(entry.path, dst, symlinks=True, copy_function=link_or_copy)
            else:
                link_or_copy(entry.path, str(dst))
            carried.append(entry.name)
    return sorted(carried)


def _left_intact(out: Path, existed: bool) -> str:
    return (f"the previous results in {out} were left intact" if existed
            else f"nothing was written to {out}")


def write_results_atomically(out: Path | str, write: Callable[[Path], T]) -> T:
    """Have ``write`` fill a temporary folder, then swap it in as ``out`` in one step.

    Parameters
    ----------
    out : path
        The output folder, checked with :func:`check_output_folder` before ``write`` is called.
    write : callable
        ``write(folder)`` writes every result file into ``folder`` (a new, empty sibling of
        ``out``); its return value is returned.

    Returns
    -------
    object
        What ``write`` returned.

    Raises
    ------
    OutputFolderError
        ``out`` cannot hold the results; ``write`` was not called.
    BaseException
        Whatever ``write`` or the swap raised (``KeyboardInterrupt`` included), after the
        temporary folder was removed and an error logged saying that the previous results in
        ``out`` were left intact.

    Notes
    -----
    The temporary folder is ``.<name>.tmp-<pid>-<random>`` beside ``out``. Once ``write``
    returns, the entries of the old ``out`` that it did not write are carried over (hard links
    or copies), the old folder is renamed to ``.<name>.bak-<pid>``, the new one to ``out``, and
    the backup is removed. A failure of the second rename renames the backup back; a process
    killed between the two renames leaves the previous results in the backup.
    """
    out = check_output_folder(out)
    existed = out.is_dir()
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-{os.getpid()}-", dir=out.parent))
    backup: Path | None = None
    try:
        result = write(tmp)
        if existed:
            carried = _carry_user_files(out, tmp)
            if carried:
                logger.info("carried %d file(s) this run does not write into the new %s: %s",
                            len(carried), out, ", ".join(carried))
            backup = _backup_path(out)
            os.rename(out, backup)
            try:
                os.rename(tmp, out)
            except BaseException:
                try:
                    os.rename(backup, out)
                except BaseException:
                    logger.critical("could not put the previous results back: they are in %s; "
                                    "rename it to %s", backup, out)
                    raise
                backup = None
                raise
        else:
            os.rename(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        if backup is None:
            logger.error("writing the results failed; %s", _left_intact(out, existed))
        raise
    if backup is not None:
        try:
            shutil.rmtree(backup)
        except OSError as exc:
            logger.warning("the new results are in %s, but the backup of the previous ones, %s, "
                           "could not be removed: %s", out, backup, exc)
    return result


def run(cfg: StudyConfig, out: Path | str, jobs: int = 1) -> dict:
    """Run the study with ``cfg`` and write everything under ``out``; returns the summary.

    ``jobs`` > 1 evaluates the other farm types in a worker process (the same numbers).

    ``out`` is checked first (:func:`check_output_folder`, raising :class:`OutputFolderError`);
    the files are written all-or-nothing (:func:`write_results_atomically`): after a failure
    or Ctrl-C the previous results in ``out`` are left as they were and the error is re-raised.
    """
    out = check_output_folder(out)
    _warn_stale_backups(out)
    existed = out.is_dir()
    t_start = time.perf_counter()
    try:
        summary, write = _study(cfg, t_start, jobs)
    except BaseException:
        logger.error("the study did not finish; %s", _left_intact(out, existed))
        raise
    names = write_results_atomically(out, write)
    _log(f"done in {time.perf_counter() - t_start:.0f} s; wrote {len(names)} files to {out}:")
    figs = [n for n in names if n.endswith(".png")]
    for name in names:
        if name not in figs:
            print(f"  {out / name}")
    print(f"  {len(figs)} figures: " + ", ".join(figs))
    return summary


@contextlib.contextmanager
def _worker_pool(jobs: int):
    """A one-worker process pool when ``jobs > 1`` (``None`` otherwise): the study's second
    process. ``spawn``, so the worker starts clean whatever the platform's default."""
    if jobs <= 1:
        yield None
        return
    ctx = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(max_workers=1, mp_context=ctx) as pool:
        yield pool


def _quiet(_msg: str) -> None:
    """A progress callback that prints nothing (for work done in the worker process)."""


def _study(cfg: StudyConfig, t_start: float,
           jobs: int = 1) -> tuple[dict, Callable[[Path], list[str]]]:
    """Every computation of the study; returns the summary and the function that writes the
    result files into a given folder (returning their names). ``jobs``: processes (2: the
    other farm types are evaluated in a worker meanwhile; same numbers either way)."""
    # before any output is written: files this run rewrites must not make the tree look dirty
    revision = report.git_revision(ROOT)
    torch.manual_seed(cfg.seed)
    _log(f"solving operating points at {cfg.wind_speeds} m/s (P = {cfg.P} pu)")
    ops = study_operating_points(cfg, farm_case(MAIN_FARM))
    with _worker_pool(jobs) as pool:
        # the second process: the refinement study during the design, then the other farm
        # types while this process evaluates the main farm (the same numbers as with jobs=1)
        plant = linearize(None, ops.regimes)
        refinement_job = (pool.submit(refinement.refinement_study, cfg, plant, _quiet,
                                      torch.get_num_threads()) if pool else None)
        _log("designing controllers: CPSS (GA), CPSS (Kundur), GA-LL, robust GA-LL, ANFIS-PSS, "
             "ANFIS-GA-LL-TCSC (GA and end-to-end), ablations"
             + (" (the refinement study meanwhile in a worker process)" if pool else ""))
        design = design_all(cfg, ops)
        ctrls = design.controllers
        main = {n: ctrls[n] for n in CONTROLLERS}
        _log(f"design done in {sum(design.timings.values()):.1f} s: "
             + ", ".join(f"{k} {v:.1f}" for k, v in design.timings.items()))
        pending = {farm: pool.submit(evaluate.farm_variant, farm, main, cfg,
                                     torch.get_num_threads()) if pool else None
                   for farm in cfg.farm_variants}
        held_cfg = heldout.HeldOutConfig.quick() if cfg.quick else heldout.HeldOutConfig()
        held_job = (pool.submit(tcsc_signals.signals_and_heldout, cfg, held_cfg,
                                main_and_robust(ctrls), torch.get_num_threads())
                    if pool else None)
        if pool:
            _log(f"farm types {list(cfg.farm_variants)}, the TCSC controller on realistic "
                 "signals and the held-out test family: evaluated in a worker process")
        _log("Table 2: eigen-analysis")
        eigen = evaluate.eigen_table(ctrls, ops, cfg)
        _log("Table 4: time-domain simulations")
        scores, traces = evaluate.time_domain(ctrls, ops, cfg, progress=_log)
        _log("Table 4: critical clearing times (batched bisection)")
        cct = evaluate.critical_clearing_times(ctrls, ops, cfg)
        _log("robustness sweep over loading x wind speed")
        sweep = evaluate.robustness_sweep(ctrls, cfg)
        _log("the swing mode followed across the wind sweep (continuation between points)")
        swing = evaluate.swing_sweep(ctrls, cfg)
        _log("turbulent wind: a Monte Carlo over seeds (experiments.turbulence)")
        turb = turbulence.turbulence_study(
            ctrls, turbulence.TurbulenceConfig.quick() if cfg.quick
            else turbulence.TurbulenceConfig())
        if held_job is None:
            _log("the TCSC controller on realistic signals (experiments.tcsc_signals) and the "
                 "held-out test family (experiments.heldout)")
            signal_rows, held_results, held_traces = tcsc_signals.signals_and_heldout(
                cfg, held_cfg, main_and_robust(ctrls))
        else:
            signal_rows, held_results, held_traces = held_job.result()
        held = heldout.assemble(held_results, held_cfg,
                                table4=scores | tcsc_signals.table4_entries(signal_rows),
                                turbulence=turb)
        for name in sorted(held["ranking"]["held_out"], key=held["ranking"]["held_out"].get):
            _log(f"held-out mean rank {held['ranking']['held_out'][name]:.2f} "
                 f"(Table 4: {held['ranking']['table4'][name]:.2f}): {name}")
        variants = {}
        for farm, future in pending.items():
            if future is None:
                _log(f"farm type {farm!r}: eigen-analysis, simulations, CCT, robustness sweep "
                     "(the paper's controllers)")
                variants[farm] = evaluate.farm_variant(farm, main, cfg)
            else:
                variants[farm] = future.result()
        if refinement_job is None:
            _log("refinement study: GA alone vs a shorter GA + gradient refinement at equal cost")
            study = refinement.refinement_study(cfg, plant, progress=_quiet)
        else:
            study = refinement_job.result()
        for line in refinement.summary_lines(study):
            _log(line)

    regimes = [f"{v:g} m/s" for v in cfg.wind_speeds]
    disturbances = list(standard_disturbances())
    parallel = ctrls["ANFIS-GA-LL-TCSC"][1]
    params = design_parameters(design, cfg, linearize(None, ops.regimes))

    _log("figures")
    figs = {
        "fig7_membership.png": _titled(plot_membership(parallel.parts[0].anfis,
                                                       input_names=["k_e Δω", "k_de r"]),
                                        "ANFIS-GA-LL-TCSC: the ANFIS's membership functions"),
        "fig7b_membership_anfis_pss.png": _titled(
            plot_membership(ctrls["ANFIS-PSS"][0].anfis, input_names=["k_e Δω", "k_de r"]),
            "ANFIS-PSS: membership functions"),
        "fig8_speed_deviation.png": figures.response_figure(
            traces, regimes, "pm_step", "domega", "Δω [pu]",
            "Speed deviation, +10 % P_m step"),
        "fig9_rotor_angle.png": figures.response_figure(
            traces, regimes, "pm_step", "ddelta_deg", "Δδ [deg]",
            "Rotor angle, +10 % P_m step"),
        "fig_fault_speed_deviation.png": figures.response_figure(
            traces, regimes, "fault", "domega", "Δω [pu]",
            "Speed deviation, 100 ms fault at m"),
        "fig_s_plane.png": figures.s_plane_figure(eigen, "12 m/s"),
        "fig_root_locus.png": figures.root_locus_figure(
            {n: evaluate.rotor_mode_loci(plant, *ctrls[n], regimes.index("12 m/s"),
                                         eigen[n]["12 m/s"])
             for n in ("CPSS", "ANFIS-PSS", "GA-LL", "ANFIS-GA-LL-TCSC")}, "12 m/s"),
        "fig_ga_convergence.png": figures.ga_convergence_figure(
            {"CPSS (soft-min damping)": design.tunings["CPSS"].ga.history,
             "GA-LL (soft-min damping)": design.tunings["GA-LL"].ga.history,
             "ANFIS-GA-LL-TCSC (ITAE)": design.parallel_ga.history}),
        "fig_refinement.png": figures.refinement_figure(study),
        "fig_end_to_end.png": figures.training_figure(
            {n: t.to_dict() for n, t in design.trainings.items()}),
        "fig_wind_power_curve.png": wind.plot_power_curve(ops.regimes.case.wind),
        "fig_robustness.png": figures.robustness_figure(
            sweep, names=(*CONTROLLERS[1:], "GA-LL (robust)")),
        "fig_swing_sweep.png": figures.swing_sweep_figure(
            swing, names=(*CONTROLLERS[1:], "GA-LL (robust)")),
    }
    meta = {
        "git_revision": revision,
        "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "config": cfg.to_dict(), "torch": torch.__version__, "python": platform.python_version(),
        "design_seconds": design.timings, "total_seconds": time.perf_counter() - t_start,
    }
    rules = rule_strings(parallel.parts[0].anfis, input_names=["e", "de"], output_names=["u"])
    summary = report.summary(scores, eigen, cct, params, meta)
    rows = [{"controller": n, "regime": r, "disturbance": d, **{k: v for k, v in e.items()}}
            for n in ctrls for r in regimes for d, e in scores[n][r].items()]

    def write(out: Path) -> list[str]:
        written = [
            report.write_json(out / "summary.json", summary),
            report.write_json(out / "table2_eigenvalues.json",
                              {n: {c: {k: v for k, v in e.items() if k != "table"}
                                   for c, e in cases.items()} for n, cases in eigen.items()}),
            report.write_json(out / "table3_parameters.json", params),
            report.write_json(out / "table4_time_domain.json", scores),
            report.write_json(out / "table4_cct.json", cct),
            report.write_csv(out / "table4_time_domain.csv", rows),
            report.write_json(out / "robustness.json", sweep | {"worst_case": design.robust}),
            report.write_json(out / "swing_sweep.json", swing),
            report.write_json(out / "refinement.json", study),
            report.write_json(out / "farm_types.json",
                              {f: {k: v for k, v in d.items() if k != "eigen"}
                               | {"eigen": {n: {c: {k: v for k, v in e.items() if k != "table"}
                                                for c, e in cases.items()}
                                            for n, cases in d["eigen"].items()}}
                               for f, d in variants.items()}),
            report.write_json(out / "controllers.json",
                              {n: {"pss": controller_to_dict(p),
                                   "tcsc": controller_to_dict(t)}
                               for n, (p, t) in ctrls.items()}),
        ]
        tables = "\n\n".join(f"== {n} @ {c} ==\n{e['table']}" for n, cases in eigen.items()
                              for c, e in cases.items())
        (out / "modal_tables.txt").write_text(tables)
        meta["total_seconds"] = time.perf_counter() - t_start
        (out / "report.md").write_text(report.markdown_report(
            meta=meta, eigen=eigen, scores=scores, cct=cct, params=params, sweep=sweep,
            variants=variants, regimes=regimes, refinement=study,
            disturbances=disturbances, figures={k: k for k in figs}, rules=rules))
        for name, fig in figs.items():
            fig.savefig(out / name, dpi=110)
        written += turbulence.write(turb, out)
        written += heldout.write(held, held_traces, out)
        written.append(report.write_json(out / "tcsc_signals.json", signal_rows))
        return [p.name for p in written] + ["modal_tables.txt", "report.md", *figs]

    return summary, write


def main_and_robust(controllers: dict) -> dict:
    """The controllers the turbulence and held-out studies score (name -> ``(pss, tcsc)``)."""
    return {n: controllers[n] for n in turbulence.CONTROLLERS if n in controllers}


#: torch threads per process of the study: on a 2-core machine torch's default of 2 intra-op
#: threads is several times slower than 1 as soon as anything else runs (OpenMP threads spin
#: for the busy core), and the study's batches are too small to gain from a second thread.
DEFAULT_THREADS = 1


def _default_jobs() -> int:
    return 2 if _cpu_count() >= 2 else 1


def _cpu_count() -> int:
    return os.cpu_count() or 1


def _positive_int(text: str) -> int:
    """``--threads``: an integer from 1 to the machine's CPU count."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    if value > _cpu_count():
        raise argparse.ArgumentTypeError(f"expected a positive integer no larger than the "
                                         f"{_cpu_count()} CPUs of this machine, got {value}")
    return value


def _seed(text: str) -> int:
    """``--seed``: an integer from 0 to :data:`MAX_SEED`."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {text!r}") from None
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"expected an integer from 0 to 2**64 - 1, got {value}")
    return value


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``python3 -m experiments.reproduce``."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="smoke run with tiny budgets")
    parser.add_argument("--out", type=Path, default=ROOT / "results",
                        help="output folder (default: results/), replaced as a whole once every "
                             "file is written; files of yours in it are kept")
    parser.add_argument("--seed", type=_seed, default=0, help="random seed, 0 to 2**64 - 1")
    parser.add_argument("--threads", type=_positive_int, default=DEFAULT_THREADS,
                        help=f"torch CPU threads per process (default {DEFAULT_THREADS}: see "
                             "docs/benchmarks_sim.md, threads)")
    parser.add_argument("--jobs", type=_positive_int, default=_default_jobs(),
                        help="processes (default: 2 where there are at least 2 CPUs, else 1); "
                             "with 2 the other farm types are evaluated in a second process")
    parser.add_argument("--two-area", action="store_true",
                        help="after the SMIB study, run the two-area study (experiments.two_area, "
                             "docs/two_area.md) into <out>/two_area; with --quick its smoke run")
    parser.add_argument("-v", "--verbose", action="store_true", help="log library progress")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the study from the command line; returns the exit status (0).

    Bad options and an unusable ``--out`` exit at once with status 2 (argparse's error), before
    any computation; a failure of the study propagates, the previous results left intact.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(asctime)s %(name)s: %(message)s")
    try:
        out = check_output_folder(args.out)
    except OutputFolderError as exc:
        parser.error(str(exc))
    torch.set_num_threads(args.threads)
    cfg = StudyConfig.quick_mode() if args.quick else StudyConfig()
    cfg = replace(cfg, seed=args.seed)
    run(cfg, out, jobs=args.jobs)
    if args.two_area:
        from .two_area.__main__ import run as run_two_area

        run_two_area(out / "two_area", quick=args.quick)
        print(f"  the two-area study: {out / 'two_area'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
