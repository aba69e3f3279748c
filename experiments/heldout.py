"""The study's controllers on a held-out test family: disturbances no design saw (issue 21).

``python3 -m experiments.heldout [--quick] [--out results]`` (also a step of
``python3 -m experiments.reproduce``) scores each main controller of ``<out>/controllers.json``
at the study's three regimes (P = 0.9 pu, V_t = 1 pu, wind 8 / 12 / 18 m/s) on four
disturbances of types that none of the designs was tuned, trained or validated on, at
``t0 = 1 s``:

* ``pm_down`` — a -10 % step of the mechanical power (the tuning and Table 4 have +10 %);
* ``vref_step`` — a +0.02 pu step of the exciter's voltage reference;
* ``fault_t`` — a three-phase fault at the generator's terminal bus t for 60 ms, cleared
  without a trip (the training and Table 4 have 100 ms at bus m);
* ``n_minus_1`` — the N-1 contingency of standard practice: a three-phase fault for 100 ms at
  the sending end n of a double-circuit section of the line, cleared by tripping one circuit,
  so that the post-fault line is 30 % weaker (0.65 pu instead of 0.5 pu).

The runs use the network-general model (:class:`powersys.GridModel` of
:func:`powersys.cases.study_smib` with ``double_circuit=True``, whose pre-fault network is the
study's: the same equilibrium and modes), the controllers connected as in the study (the PSS
on ``"G1.exciter"``, the TCSC controllers on ``"TCSC"``, both fed the machine's speed
deviation), 10 s at 5 ms as Table 4. Every index is measured from ``t0`` on the speed deviation
(the rotor angle's final value moves in all but the first of these disturbances): the ITAE of
Δω, its largest magnitude, its 2 % settling time (band: 2 % of its peak), the first swing of Δδ,
and the field voltage's range. A run that loses synchronism (|Δω| > 0.1 pu or |Δδ| > 180°)
scores NaN.

With the N-1 contingency goes its critical clearing time, the standard practice's measure
(:mod:`experiments.n1_cct`: batched bisection to 1 ms on the general model, loss of synchronism
over 10 s after clearing, checked over 15 s), beside Table 4's CCT of a fault at bus m cleared
without a trip.

The ranking: in every (disturbance, regime) cell the controllers are ranked by ITAE (a lost run
ranks last), and the mean rank over the held-out cells (these twelve and the turbulence Monte
Carlo's three regimes, ranked by the median rms Δω of ``turbulence.json``) is set beside the
mean rank over Table 4's cells (the +10 % P_m step and the 100 ms fault at bus m, the ANFIS
rows' training types, and the 2 m/s gust). Writes ``heldout.json``, ``heldout.md`` and
``fig_heldout.png`` under ``--out``. Beside the main six controllers it scores the two rows of
:mod:`experiments.tcsc_signals` (the TCSC's lead-lag on the local line power and on the speed
through a 100 ms delay), which it tunes first (also writing ``tcsc_signals.json``).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from torch import Tensor  # noqa: E402

from powersys import GridModel, StudyCase, simulate_system  # noqa: E402
from powersys.cases import study_smib  # noqa: E402
from powersys.metrics import first_swing, itae, max_abs, settling_time  # noqa: E402
from powersys.signals import Loop, Signal, Speed  # noqa: E402
from powersys.transient import (  # noqa: E402
    BranchTrip,
    BusFault,
    TorqueStep,
    VoltageReferenceStep,
)

from .config import StudyConfig  # noqa: E402
from .n1_cct import ANGLE_LIMIT, SPEED_LIMIT, N1Setting, n1_cct  # noqa: E402
from .report import load_controllers, write_json  # noqa: E402
from .turbulence import CONTROLLERS  # noqa: E402

logger = logging.getLogger(__name__)

#: scenario -> what it is (the tables' wording)
SCENARIOS = {
    "pm_down": "-10 % P_m step",
    "vref_step": "+0.02 pu V_ref step",
    "fault_t": "60 ms fault at bus t",
    "n_minus_1": "100 ms fault at bus n, one circuit tripped (N-1)",
}
#: Table 4's disturbances: in-sample (the ANFIS rows were trained end to end on the first two
#: types) or out-of-sample for every design (the gust)
TABLE4 = {"pm_step": "in-sample (ANFIS rows)", "fault": "in-sample (ANFIS rows)",
          "wind_gust": "out-of-sample"}


@dataclass(frozen=True)
class HeldOutConfig:
    """The test family's settings (the defaults are the study's; :meth:`quick` a smoke run)."""

    t0: float = 1.0  #: onset of every disturbance [s]
    t_end: float = 10.0  #: record length [s]
    dt: float = 0.005  #: RK4 step [s]
    pm_step_frac: float = -0.1  #: the P_m step, as a fraction of P
    vref_step: float = 0.02  #: the V_ref step [pu]
    fault_t_duration: float = 0.06  #: the fault at the terminal bus [s]
    n1_duration: float = 0.1  #: the fault at bus n before the circuit trips [s]
    tcsc_section: float = 0.7  #: share of XL in the TCSC's single-circuit section
    cct_upper: float = 0.5  #: longest N-1 fault tried by the CCT search [s]
    cct_dt_fault: float = 0.001  #: step of its fault-on run: the CCT's resolution [s]
    cct_t_after: float = 10.0  #: horizon after clearing that decides loss of synchronism [s]
    cct_t_check: float = 5.0  #: the longer horizon's extra time [s]
    cct_per_round: int = 8  #: durations per round of the search
    n1_cct: bool = True  #: search the N-1 fault's critical clearing time too
    P: float = 0.9
    Vt: float = 1.0
    wind_speeds: tuple[float, ...] = (8.0, 12.0, 18.0)

    @classmethod
    def quick(cls) -> HeldOutConfig:
        """A smoke run (seconds): 2.5-s records at 20 ms, a coarse CCT over 1.5 s."""
        return replace(cls(), t_end=2.5, dt=0.02, fault_t_duration=0.06, n1_duration=0.1,
                       cct_upper=0.3, cct_dt_fault=0.005, cct_t_after=1.0, cct_t_check=0.5,
                       cct_per_round=4)


def events(cfg: HeldOutConfig, case: StudyCase) -> dict[str, list]:
    """The four disturbances as :mod:`powersys.transient` events, by scenario name."""
    t0, x_f = cfg.t0, case.network.X_fault
    return {
        "pm_down": [TorqueStep("G1", t0, cfg.pm_step_frac * cfg.P)],
        "vref_step": [VoltageReferenceStep("G1", t0, cfg.vref_step)],
        "fault_t": [BusFault("t", t0, t0 + cfg.fault_t_duration, x=x_f)],
        "n_minus_1": [BusFault("n", t0, t0 + cfg.n1_duration, x=x_f),
                      BranchTrip("Ln2", t0 + cfg.n1_duration)],
    }


def _loops(pss, tcsc, tcsc_signal: Signal) -> list[Loop]:
    return [Loop(ctrl, signal, port, name=label)
            for ctrl, signal, port, label in ((pss, Speed("G1"), "G1.exciter", "PSS"),
                                              (tcsc, tcsc_signal, "TCSC", "POD"))
            if ctrl is not None]


def speed_indices(res, t0: float) -> tuple[dict[str, Tensor], Tensor, Tensor]:
    """The indices of a study-SMIB run on the general model (``simulate_system``'s result,
    batch (...)) measured on the speed deviation from ``t0``: ``({"itae", "max_abs_domega",
    "domega_settling_s"}, lost, Δδ)``; ``lost`` where the run lost synchronism (flagged by the
    simulator, or ``|Δδ| > π``), Δδ the rotor angle from its start (..., n_t)."""
    dw = res["G1.omega"] - 1.0
    dd = res["G1.delta"] - res["G1.delta"][..., :1]
    lost = res.diverged | (dd.abs() > ANGLE_LIMIT).any(-1)
    kw = dict(t0=t0, check_finite=False)
    return {"itae": itae(res.t, dw, **kw), "max_abs_domega": max_abs(res.t, dw, **kw),
            "domega_settling_s": settling_time(res.t, dw, band=0.02, reference="peak", y0=0.0,
                                               y_end=0.0, **kw)}, lost, dd


def run_controller(pss, tcsc, cfg: HeldOutConfig, case: StudyCase,
                   tcsc_signal: Signal | None = None) -> tuple[dict, dict]:
    """Every scenario at every regime for one controller (the TCSC controller fed
    ``tcsc_signal``, default the speed deviation without delay, as in the study), and the CCT of
    the N-1 fault (:func:`experiments.n1_cct.n1_cct`): ``({scenario: {metric: (regimes,)
    array}, "n1_cct": [entry per regime]}, {scenario: {"t", "domega"}})``, NaN where the run
    lost synchronism."""
    system = study_smib(case, P=cfg.P, Vt=cfg.Vt, double_circuit=True,
                        tcsc_section=cfg.tcsc_section)
    signal = Speed("G1") if tcsc_signal is None else tcsc_signal
    model = GridModel(system, loops=_loops(pss, tcsc, signal))
    wind = torch.tensor(cfg.wind_speeds, dtype=torch.float64)[:, None]
    op = model.operating_point(model.power_flow(wind_speed=wind))
    scores, traces = {}, {}
    for name, evs in events(cfg, case).items():
        with torch.no_grad():
            res = simulate_system(op, evs, t_end=cfg.t_end, dt=cfg.dt, speed_limit=SPEED_LIMIT)
        cols, lost, dd = speed_indices(res, cfg.t0)
        swing, _ = first_swing(res.t, dd, y0=0.0, t0=cfg.t0, check_finite=False)
        efd = res["G1.exc.Efd"]
        cols |= {"first_swing_ddelta_deg": torch.rad2deg(swing), "efd_min": efd.amin(-1),
                 "efd_max": efd.amax(-1)}
        scores[name] = {k: v.masked_fill(lost, math.nan).numpy() for k, v in cols.items()}
        scores[name]["lost"] = lost.numpy()
        traces[name] = {"t": res.t.numpy(), "domega": (res["G1.omega"] - 1.0).numpy()}
    if not cfg.n1_cct:
        return scores, traces
    scores["n1_cct"] = n1_cct(op, N1Setting(
        x_fault=case.network.X_fault, upper=cfg.cct_upper, dt_fault=cfg.cct_dt_fault, dt=cfg.dt,
        t_after=cfg.cct_t_after, t_check=cfg.cct_t_check, per_round=cfg.cct_per_round))
    return scores, traces


def _ranks(values: dict[str, float]) -> dict[str, float]:
    """Rank 1 = lowest; NaN (a lost run) ranks after every finite value (ties share the mean
    rank)."""
    names = list(values)
    keyed = np.array([values[n] if math.isfinite(values[n]) else math.inf for n in names])
    ranks = {}
    for n, v in zip(names, keyed, strict=True):
        below, equal = int((keyed < v).sum()), int((keyed == v).sum())
        ranks[n] = below + (equal + 1) / 2.0
    return ranks


def mean_ranks(cells: list[dict[str, float]]) -> dict[str, float]:
    """The mean over ``cells`` (each ``{controller: value}``, lower is better) of each
    controller's rank in the cell."""
    per = [_ranks(c) for c in cells]
    return {n: float(np.mean([r[n] for r in per])) for n in per[0]}


def heldout_runs(controllers: dict, cfg: HeldOutConfig, case: StudyCase | None = None,
                 threads: int | None = None, tcsc_signals: dict[str, Signal] | None = None
                 ) -> tuple[dict, dict]:
    """Every controller of ``controllers`` (name -> ``(pss, tcsc)``) on every scenario and
    regime, the TCSC controllers fed the speed deviation unless ``tcsc_signals`` names another
    signal for them.

    ``threads`` sets torch's thread count first (for a worker process). Returns ``(results,
    traces)``: ``results = {controller: {scenario: {regime: {metric: value, "lost": bool}}}}``,
    ``traces`` the Δω records for the figure.
    """
    if threads is not None:
        torch.set_num_threads(threads)
    case = StudyCase() if case is None else case
    regimes = [f"{v:g} m/s" for v in cfg.wind_speeds]
    results: dict = {}
    traces: dict = {}
    for name, (pss, tcsc) in controllers.items():
        start = time.monotonic()
        scores, tr = run_controller(pss, tcsc, cfg, case, (tcsc_signals or {}).get(name))
        cct = scores.pop("n1_cct", None)
        results[name] = {s: {r: {k: (bool(v[i]) if k == "lost" else float(v[i]))
                                 for k, v in cols.items()}
                             for i, r in enumerate(regimes)}
                         for s, cols in scores.items()}
        if cct is not None:
            results[name]["n1_cct"] = dict(zip(regimes, cct, strict=True))
        traces[name] = tr
        logger.info("held-out: %s, %d scenarios x %d regimes (%.1f s)", name, len(scores),
                    len(regimes), time.monotonic() - start)
    return results, traces


def ranking(results: dict, cfg: HeldOutConfig, table4: dict | None = None,
            turbulence: dict | None = None) -> dict:
    """The mean ranks of :func:`heldout_runs`' ``results`` (lower ITAE of Δω, better rank).

    Returns ``{"held_out": {controller: mean rank}, "cells"}`` over the four held-out
    disturbances at every regime and every controller of ``results``; ``"held_out_turbulence"``
    and ``"turbulence_cells"`` with the three regimes of ``turbulence`` (``turbulence.json``'s
    content, ranked by the median rms Δω) added, over the controllers it has (the study's main
    six); ``"table4"`` and ``"table4_cells"`` over ``table4``'s cells (``table4_time_domain.json``'s
    content, or any dict of the same shape) for the controllers it has.
    """
    names = list(results)
    regimes = [f"{v:g} m/s" for v in cfg.wind_speeds]
    cells = [{n: results[n][s][r]["itae"] for n in names} for s in SCENARIOS for r in regimes]
    out = {"held_out": mean_ranks(cells), "cells": len(cells), "metric": "ITAE of Δω"}
    if turbulence is not None:
        res = turbulence["results"]
        have = [n for n in names if n in res and all(r in res[n] for r in regimes)]
        if have:
            sub = [{n: c[n] for n in have} for c in cells]
            sub += [{n: res[n][r]["domega_rms_e4"]["median"] for n in have} for r in regimes]
            out["held_out_turbulence"] = mean_ranks(sub)
            out["turbulence_cells"] = len(sub)
    if table4 is not None:
        have = [n for n in names if n in table4]
        t4 = [{n: _finite(table4[n][r][d]["itae"]) for n in have}
              for d in TABLE4 for r in regimes]
        out["table4"] = mean_ranks(t4)
        out["table4_cells"] = len(t4)
    return out


def assemble(results: dict, cfg: HeldOutConfig, table4: dict | None = None,
             turbulence: dict | None = None) -> dict:
    """The study's JSON content from :func:`heldout_runs`' ``results``."""
    return {"config": asdict(cfg), "scenarios": SCENARIOS, "table4_disturbances": TABLE4,
            "results": results, "ranking": ranking(results, cfg, table4, turbulence)}


def _finite(value) -> float:
    return float(value) if value is not None and math.isfinite(float(value)) else math.nan


def _seconds(value) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    return "> upper" if math.isinf(value) else f"{value:.4f}"


def heldout_markdown(study: dict) -> str:
    """The tables of :func:`assemble`'s result."""
    results, ranking = study["results"], study["ranking"]
    names = list(results)
    regimes = list(next(iter(results.values()))[next(iter(SCENARIOS))])
    t4, turb = ranking.get("table4", {}), ranking.get("held_out_turbulence", {})
    lines = ["## Ranking (mean rank, 1 = best)", "",
             f"Held-out: the {ranking['cells']} cells of the four disturbances x regimes "
             f"({ranking['metric']}); with turbulence: those and the turbulence Monte Carlo's "
             "three regimes (median rms Δω), for the controllers it ran; Table 4: "
             f"{ranking.get('table4_cells', 0)} cells (ITAE of Δω: the +10 % P_m step and the "
             "100 ms fault at bus m, the types the ANFIS rows were trained on, and the gust).",
             "",
             "| controller | held-out | held-out + turbulence | Table 4 (in-sample for the "
             "ANFIS rows) |", "|---|---|---|---|"]
    for n in sorted(names, key=lambda n: ranking["held_out"][n]):
        lines.append(f"| {n} | {ranking['held_out'][n]:.2f} | "
                     + (f"{turb[n]:.2f}" if n in turb else "-") + " | "
                     + (f"{t4[n]:.2f}" if n in t4 else "-") + " |")
    lines += ["", "## Critical clearing time of the N-1 fault (bus n, circuit Ln2 tripped)", "",
              "CCT [s] over the shorter horizon / over the longer one (\"†\": they differ by "
              "more than the search's step); the loss just above it.", "",
              "| controller | " + " | ".join(regimes) + " |", "|---|" + "---|" * len(regimes)]
    for n in names:
        row = []
        for r in regimes:
            c = results[n]["n1_cct"][r]
            mark = "" if c["horizon_converged"] else " †"
            row.append(f"{_seconds(c['cct_s'])} / {_seconds(c['cct_longer_horizon_s'])}{mark} "
                       f"({c['instability']})")
        lines.append(f"| {n} | " + " | ".join(row) + " |")
    lines += ["", "Per disturbance (out-of-sample for every design), each cell: ITAE of Δω "
              "[1e-3 pu s²] / Δω settling time (2 % of its peak) [s] / first swing of Δδ [deg] "
              "/ E_fd range [pu]."]
    for s in SCENARIOS:
        lines += ["", f"### {SCENARIOS[s]}", "",
                  "| controller | " + " | ".join(regimes) + " |",
                  "|---|" + "---|" * len(regimes)]
        for n in names:
            row = []
            for r in regimes:
                e = results[n][s][r]
                row.append("lost" if e["lost"] else
                           f"{1e3 * e['itae']:.3f} / {e['domega_settling_s']:.2f} / "
                           f"{e['first_swing_ddelta_deg']:.2f} / "
                           f"{e['efd_min']:.2f} to {e['efd_max']:.2f}")
            lines.append(f"| {n} | " + " | ".join(row) + " |")
    return "\n".join(lines)


def plot_heldout(traces: dict, cfg: HeldOutConfig, path: Path, regime: int = 1) -> None:
    """Δω after each held-out disturbance at one regime (default the 12 m/s one), every
    controller, from just before the onset to 6 s after it."""
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    for ax, s in zip(axes.flat, SCENARIOS, strict=True):
        for name, tr in traces.items():
            t = tr[s]["t"]
            keep = (t >= cfg.t0 - 0.2) & (t <= cfg.t0 + 6.0)
            ax.plot(t[keep], 1e3 * tr[s]["domega"][regime][keep], label=name, lw=1.1)
        ax.set_title(SCENARIOS[s], fontsize=10)
        ax.set_ylabel("Δω [1e-3 pu]")
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("t [s]")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"Held-out test family at {cfg.wind_speeds[regime]:g} m/s (no design saw "
                 "these disturbances)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write(study: dict, traces: dict, out: Path) -> list[Path]:
    """``heldout.json``, ``heldout.md`` and ``fig_heldout.png`` under ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    cfg = HeldOutConfig(**{k: tuple(v) if isinstance(v, list) else v
                           for k, v in study["config"].items()})
    text = (f"# Held-out test family\n\nEvery design scored on disturbances none of them was "
            f"tuned, trained or validated on (experiments/heldout.py), at t0 = {cfg.t0:g} s, "
            f"{cfg.t_end:g}-s records at {cfg.dt:g} s on the general model of the study SMIB "
            "with a double-circuit line section. \"lost\": the run lost synchronism.\n\n"
            + heldout_markdown(study) + "\n")
    paths = [out / "heldout.json", out / "heldout.md", out / "fig_heldout.png"]
    write_json(paths[0], study)
    paths[1].write_text(text)
    plot_heldout(traces, cfg, paths[2], regime=min(1, len(cfg.wind_speeds) - 1))
    return paths


def _read(path: Path) -> dict | None:
    return json.loads(path.read_text()) if path.is_file() else None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("results"),
                    help="folder with the study's controllers.json, table4_time_domain.json "
                         "and turbulence.json; the files go there")
    ap.add_argument("--quick", action="store_true", help="a smoke run (seconds)")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="[%(asctime)s] %(message)s", datefmt="%H:%M:%S")
    torch.set_num_threads(1)
    loaded = load_controllers(args.out / "controllers.json")
    controllers = {name: (loaded[name]["pss"], loaded[name]["tcsc"]) for name in CONTROLLERS
                   if name in loaded}
    from . import tcsc_signals  # it scores its rows with this module's runs

    cfg = HeldOutConfig.quick() if args.quick else HeldOutConfig()
    study_cfg = StudyConfig.quick_mode() if args.quick else StudyConfig()
    signal_rows, results, traces = tcsc_signals.signals_and_heldout(study_cfg, cfg, controllers)
    table4 = _read(args.out / "table4_time_domain.json")
    study = assemble(results, cfg, None if table4 is None
                     else table4 | tcsc_signals.table4_entries(signal_rows),
                     _read(args.out / "turbulence.json"))
    paths = write(study, traces, args.out)
    paths.append(write_json(args.out / "tcsc_signals.json", signal_rows))
    print("the held-out test family and the TCSC signal rows: "
          + ", ".join(str(p) for p in paths))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
