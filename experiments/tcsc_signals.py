"""The TCSC damping controller on realistic signals (issue 21): a local line power and a delayed
remote speed, each tuned as the study's GA-LL is.

The study's GA-LL reads the generator's speed deviation at the TCSC without delay: a remote
signal delivered instantly. A TCSC damping controller in service reads either a **local**
quantity or a remote one over a communication link with **latency**. Two rows do that:

* ``GA-LL (P_line)`` — the active power entering the TCSC's line at bus m
  (:class:`powersys.signals.LinePower`, local to the TCSC, no rate);
* ``GA-LL (Δω, 100 ms)`` — the generator's speed deviation through a 100 ms measurement delay
  (the (2, 2) Padé approximant, :class:`powersys.signals.Speed` with ``delay=0.1``).

Each is the GA-LL's structure (washout 12 s and two lead-lags, the output within the study's
``tcsc_limits``), its gain and all four lead-lag times (:data:`NAMES`; the GA-LL fixes ``T2 =
T4 = 0.1 s``, which cannot lag a power signal enough) tuned by the same GA (population and
generations of the paper's Table 1, seed of the study) and L-BFGS refinement on the same
objective, minus the soft-min damping over the oscillatory modes at the three regimes, but on
the network-general model (:class:`powersys.GridModel` of :func:`powersys.cases.study_smib`,
the study's plant with its type-3 farm, whose modes equal the SMIB code's to 1e-9:
tests/test_study_on_grid.py). The
gain's box allows either sign for the line power (its phase against the speed depends on the
operating point's flow), the GA-LL's ``[0, 150]`` for the delayed speed.

The rows are then scored as Table 4 scores the others (the +10 % P_m step, the 100 ms fault at
bus m and the 2 m/s gust, 10 s at 5 ms) on the same general model, with the study's GA-LL
beside them run through the same code, so that the three rows differ only in what the
controller reads. :func:`experiments.heldout.heldout_runs` scores them on the held-out family.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence

import torch
from torch import Tensor

from powersys import GridModel, StudyCase, linearize_system, simulate_system
from powersys.cases import study_smib
from powersys.costs import softmin_damping
from powersys.modal import min_damping
from powersys.objectives import leadlag_from_vector
from powersys.signals import LinePower, Loop, Signal, Speed
from powersys.transient import BusFault, TorqueStep, WindChange
from powersys.tuning import TuningResult, ga_then_refine

from .config import StudyConfig
from .design import LL_BOUNDS, LL_FIXED, OSCILLATORY_HZ
from .heldout import SPEED_LIMIT, heldout_runs, speed_indices

logger = logging.getLogger(__name__)

#: row name -> the signal the TCSC's lead-lag reads
SIGNALS: dict[str, Signal] = {
    "GA-LL (P_line)": LinePower("L", "from"),
    "GA-LL (Δω, 100 ms)": Speed("G1", delay=0.1),
}
#: the tuned parameters: the GA-LL's gain and lead times and, for these signals, the lag times
#: too (with T2 = T4 = 0.1 s fixed the line power's lead-lag cannot lag enough: in a trial its
#: T1 and T3 sat at their 0.02 s bound, ζ_min 0.27)
NAMES = ("K", "T1", "T2", "T3", "T4")
#: the search boxes: the line power's gain may take either sign (pu reactance per pu power on
#: 100 MVA), the delayed speed's is the GA-LL's [0, 150]
BOUNDS = {"GA-LL (P_line)": [(-5.0, 5.0)] + [(0.02, 2.0)] * 4,
          "GA-LL (Δω, 100 ms)": [LL_BOUNDS[0]] + [(0.02, 2.0)] * 4}


def tcsc_loop(controller, signal: Signal) -> Loop:
    """The TCSC damping loop: ``controller`` from ``signal`` to the port ``"TCSC"``."""
    return Loop(controller, signal, "TCSC", name="POD")


def study_flows(cfg: StudyConfig, case: StudyCase | None = None):
    """The study's three regimes as power flows of the general study SMIB: ``(system, flow)``."""
    case = StudyCase() if case is None else case
    system = study_smib(case, P=cfg.P, Vt=cfg.Vt)
    wind = torch.tensor(cfg.wind_speeds, dtype=torch.float64)[:, None]
    return system, GridModel(system).power_flow(wind_speed=wind)


def eigenvalues(system, flow, loops: Sequence[Loop]) -> Tensor:
    """Closed-loop eigenvalues (..., n_op, n) at ``flow`` with ``loops`` (a graph kept where
    grad is enabled: the refinement)."""
    op = GridModel(system, loops=list(loops)).operating_point(flow)
    A = linearize_system(op, create_graph=torch.is_grad_enabled()).A
    return torch.linalg.eigvals(A)


def leadlag(x: Tensor, cfg: StudyConfig):
    """The GA-LL structure (washout ``Tw``, two lead-lags, ``tcsc_limits``) with parameters
    ``x`` (..., 5) = :data:`NAMES`."""
    return leadlag_from_vector(x, NAMES, fixed={"Tw": LL_FIXED["Tw"]}, limits=cfg.tcsc_limits)


def tune(name: str, cfg: StudyConfig, system, flow) -> tuple[object, TuningResult]:
    """GA + L-BFGS of row ``name`` (:data:`SIGNALS`) at the power flows ``flow`` of ``system``
    (:func:`study_flows`): ``(controller, tuning)``."""
    signal = SIGNALS[name]

    def fun(X: Tensor) -> Tensor:
        eig = eigenvalues(system, flow, [tcsc_loop(leadlag(X, cfg), signal)])
        return -softmin_damping(eig, kappa=cfg.damping_kappa, min_freq_hz=OSCILLATORY_HZ,
                                reduce_dims=1)

    start = time.monotonic()
    result = ga_then_refine(
        fun, BOUNDS[name], NAMES,
        ga_options=dict(pop_size=cfg.ga_pop, generations=cfg.ga_generations, seed=cfg.seed),
        refine_options=dict(method="lbfgs", steps=cfg.refine_steps))
    p = result.as_dict("refined")
    ctrl = leadlag(torch.tensor([p[n] for n in NAMES], dtype=torch.float64), cfg)
    logger.info("tcsc signals: %s tuned in %.1f s: %s", name, time.monotonic() - start,
                ", ".join(f"{n} {p[n]:.4g}" for n in NAMES))
    return ctrl, result


def zeta_min(system, flow, loops: Sequence[Loop]) -> list[float]:
    """ζ_min over the oscillatory modes per regime (no gradient)."""
    with torch.no_grad():
        return min_damping(eigenvalues(system, flow, loops), OSCILLATORY_HZ).tolist()


def table4_runs(system, flow, loops: Sequence[Loop], cfg: StudyConfig,
                case: StudyCase | None = None) -> dict:
    """Table 4's three disturbances on the general model: ``{regime: {disturbance: {"itae",
    "max_abs_domega", "domega_settling_s", "lost"}}}`` (Δω from the onset ``t0 = 1 s``)."""
    case = StudyCase() if case is None else case
    t0 = 1.0
    events = {"pm_step": [TorqueStep("G1", t0, 0.1 * cfg.P)],
              "fault": [BusFault("m", t0, t0 + 0.1, x=case.network.X_fault)],
              "wind_gust": [WindChange.gust("W1", t0, 2.0, 4.0)]}
    op = GridModel(system, loops=list(loops)).operating_point(flow)
    regimes = [f"{v:g} m/s" for v in cfg.wind_speeds]
    out: dict = {r: {} for r in regimes}
    for d, evs in events.items():
        with torch.no_grad():
            res = simulate_system(op, evs, t_end=cfg.t_end, dt=cfg.dt, speed_limit=SPEED_LIMIT)
        cols, lost, _ = speed_indices(res, t0)
        lost = lost.reshape(-1)
        for i, r in enumerate(regimes):
            out[r][d] = {k: math.nan if lost[i] else float(v.reshape(-1)[i])
                         for k, v in cols.items()} | {"lost": bool(lost[i])}
    return out


def signals_study(cfg: StudyConfig, reference: dict, case: StudyCase | None = None
                  ) -> tuple[dict, dict]:
    """Tune both rows and score them beside ``reference`` (name -> the study's GA-LL
    ``(pss, tcsc)``, read through :class:`~powersys.signals.Speed` without delay).

    Returns ``(study, controllers)``: ``study = {row: {"signal", "K", "T1", "T2", "T3", "T4",
    "ga_best", "refined_best", "zeta_min", "table4"}}`` (the reference row without the tuning
    entries) and the two new rows' ``(None, controller)`` for the held-out family.
    """
    system, flow = study_flows(cfg, case)
    study: dict = {}
    controllers: dict = {}
    for name, (_, tcsc) in reference.items():
        loops = [tcsc_loop(tcsc, Speed("G1"))]
        study[name] = {"signal": "Speed(G1), no delay", "zeta_min": zeta_min(system, flow, loops),
                       "table4": table4_runs(system, flow, loops, cfg, case)}
    for name, signal in SIGNALS.items():
        ctrl, result = tune(name, cfg, system, flow)
        loops = [tcsc_loop(ctrl, signal)]
        p = result.as_dict("refined")
        study[name] = {"signal": f"{type(signal).__name__}"
                       + (f" ({signal.delay * 1e3:g} ms delay)" if signal.delay else ""),
                       **{n: p[n] for n in NAMES},
                       "ga_best": float(result.ga.fun), "refined_best": float(result.refined.fun),
                       "zeta_min": zeta_min(system, flow, loops),
                       "table4": table4_runs(system, flow, loops, cfg, case)}
        controllers[name] = (None, ctrl)
    return study, controllers


def signals_and_heldout(cfg: StudyConfig, held_cfg, controllers: dict,
                        threads: int | None = None) -> tuple[dict, dict, dict]:
    """This module's rows and the held-out family of every controller, in one call (a worker
    process's job in the main study).

    ``controllers``: name -> ``(pss, tcsc)``, the study's main controllers with ``"GA-LL"``
    among them. Returns ``(signals study, held-out results, held-out traces)``: the rows of
    :func:`signals_study` and :func:`experiments.heldout.heldout_runs` of ``controllers`` and
    the two new rows (theirs fed their own signals).
    """
    if threads is not None:
        torch.set_num_threads(threads)
    study, rows = signals_study(cfg, {"GA-LL": controllers["GA-LL"]})
    results, traces = heldout_runs(controllers | rows, held_cfg, tcsc_signals=SIGNALS)
    return study, results, traces


def table4_entries(study: dict) -> dict:
    """The rows' Table-4 scores in ``table4_time_domain.json``'s shape (``{row: {regime:
    {disturbance: {"itae", ...}}}}``), for the held-out ranking."""
    return {name: row["table4"] for name, row in study.items() if name in SIGNALS}
