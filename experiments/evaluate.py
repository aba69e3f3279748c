"""Evaluation of the tuned controllers: eigenvalues (Table 2), time-domain scores (Table 4) and
the robustness sweep.

Signals and definitions used in Table 4 (``powersys.metrics``):

* P_m step (+10 %, step-like): overshoot and settling time of the rotor angle deviation
  ``Δδ(t) = δ(t) - δ0`` with the 2 % band of the step ``|Δδ_end|`` (python-control's
  ``step_info`` convention);
* fault and wind gust (the deviations return to zero): settling time of ``Δω`` with the 2 % band
  of its peak excursion, and as "overshoot" the largest excursion of ``Δω`` opposite to its first
  peak, in % of that peak (the back-swing);
* ITAE ``∫ t |Δω| dt`` over the evaluation horizon for every disturbance.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

from powersys import ClosedLoop, linearize, modal_analysis, operating_point, simulate
from powersys.linear import LinearModel
from powersys.metrics import itae, overshoot, settling_time
from powersys.objectives import closed_loop_matrix
from powersys.simulate import standard_disturbances

from .config import CONTROLLERS, StudyConfig
from .design import StudyOperatingPoints, _broadcast_op

__all__ = ["closed_loop_state_names", "eigen_table", "time_domain", "robustness_sweep",
           "backswing_pct"]


def closed_loop_state_names(plant: LinearModel, pss, tcsc) -> tuple[str, ...]:
    names = list(plant.state_names)
    for prefix, c in (("pss", pss), ("tcsc", tcsc)):
        if c is not None:
            names += [f"{prefix}.{n}" for n in c.state_names]
    return tuple(names)


def _modes(plant: LinearModel, pss, tcsc):
    with torch.no_grad():
        A = closed_loop_matrix(plant, pss, tcsc)
    return modal_analysis(A, closed_loop_state_names(plant, pss, tcsc))


def eigen_table(controllers: dict, ops: StudyOperatingPoints, cfg: StudyConfig) -> dict:
    """Eigenvalues, ζ and Hz of every controller at every regime and without the farm.

    Returns ``{controller: {case: {"eigenvalues": [[re, im], ...], "zeta": [...], "hz": [...],
    "em": {"real", "imag", "zeta", "hz"}, "table": str}}}``.
    """
    cases = {f"{v:g} m/s": ops.regimes for v in cfg.wind_speeds}
    plants = {"regimes": linearize(None, ops.regimes), "no farm": linearize(None, ops.no_farm)}
    out: dict = {}
    for name, (pss, tcsc) in controllers.items():
        out[name] = {}
        m_reg = _modes(plants["regimes"], pss, tcsc)
        m_nf = _modes(plants["no farm"], pss, tcsc)
        for i, label in enumerate(cases):
            out[name][label] = _modal_entry(m_reg, i)
        out[name]["no farm"] = _modal_entry(m_nf, None)
    return out


def _modal_entry(m, index) -> dict:
    sel = m.select(index) if index is not None else m
    ev = sel.eigenvalues
    return {
        "eigenvalues": [[float(z.real), float(z.imag)] for z in ev],
        "zeta": [float(z) for z in sel.damping],
        "hz": [float(f) for f in sel.frequency_hz],
        "em": {"real": float(sel.em_eigenvalue.real), "imag": float(sel.em_eigenvalue.imag),
               "zeta": float(sel.em_damping), "hz": float(sel.em_frequency_hz)},
        "table": sel.table(),
    }


def backswing_pct(y: Tensor) -> Tensor:
    """Largest excursion opposite to the first peak, in % of that peak; shape (...)."""
    k = y.abs().argmax(-1, keepdim=True)
    first = y.gather(-1, k).squeeze(-1)
    sign = torch.sign(first)
    opposite = (-sign.unsqueeze(-1) * y).clamp_min(0).amax(-1)
    return 100.0 * opposite / first.abs().clamp_min(1e-300)


def time_domain(controllers: dict, ops: StudyOperatingPoints, cfg: StudyConfig,
                progress=print) -> tuple[dict, dict]:
    """Simulate every controller x regime x disturbance; scores and traces.

    Returns
    -------
    scores : dict
        ``{controller: {regime: {disturbance: {"overshoot_pct", "settling_time_s", "itae",
        "signal", "diverged"}}}}``.
    traces : dict
        ``{controller: {"t", "domega", "ddelta_deg"}}`` arrays shaped (regime, disturbance, n_t).
    """
    dists = standard_disturbances()
    names = list(dists)
    op_b = _broadcast_op(ops.regimes)
    scores: dict = {}
    traces: dict = {}
    for name, (pss, tcsc) in controllers.items():
        progress(f"  simulating {name} ({len(cfg.wind_speeds)} regimes x {len(names)} "
                 f"disturbances, {cfg.t_end:g} s)")
        with torch.no_grad():
            res = simulate(ClosedLoop(op_b, pss=pss, tcsc=tcsc), list(dists.values()),
                           t_end=cfg.t_end, dt=cfg.dt)
        t = res.t
        dw = res.domega
        dd = res["delta"] - res["delta"][..., :1]
        os_step = overshoot(t, dd, check_finite=False)
        st_step = settling_time(t, dd, band=0.02, reference="step", check_finite=False)
        st_peak = settling_time(t, dw, band=0.02, reference="peak", check_finite=False)
        back = backswing_pct(dw)
        J = itae(t, dw, check_finite=False)
        scores[name] = {}
        for i, v in enumerate(cfg.wind_speeds):
            regime = f"{v:g} m/s"
            scores[name][regime] = {}
            for j, d in enumerate(names):
                step_like = d == "pm_step"
                entry = {
                    "overshoot_pct": float(os_step[i, j] if step_like else back[i, j]),
                    "settling_time_s": float(st_step[i, j] if step_like else st_peak[i, j]),
                    "itae": float(J[i, j]),
                    "signal": ("delta (2% of the step)" if step_like
                               else "omega (2% of the peak; overshoot = back-swing)"),
                    "diverged": bool(res.diverged[i, j]),
                }
                if entry["diverged"]:
                    entry.update(overshoot_pct=math.nan, settling_time_s=math.nan,
                                 itae=math.nan)
                scores[name][regime][d] = entry
        traces[name] = {"t": t.numpy(), "domega": dw.numpy(),
                        "ddelta_deg": torch.rad2deg(dd).numpy(), "disturbances": names}
    return scores, traces


def robustness_sweep(controllers: dict, cfg: StudyConfig, case=None) -> dict:
    """EM-mode damping of every controller over loading x wind speed (eigen-analysis).

    Returns ``{"P": [...], "wind": [...], controller: {"em_zeta": [[...]], "worst_zeta": z}}``;
    points without a feasible equilibrium are NaN.
    """
    P = torch.tensor(cfg.sweep_P, dtype=torch.float64)[:, None]
    v = torch.tensor(cfg.sweep_wind, dtype=torch.float64)[None, :]
    op = operating_point(case, P=P, Vt=cfg.Vt, wind_speed=v) if case is not None else \
        operating_point(P=P, Vt=cfg.Vt, wind_speed=v)
    plant = linearize(None, op)
    out: dict = {"P": list(cfg.sweep_P), "wind": list(cfg.sweep_wind)}
    for name, (pss, tcsc) in controllers.items():
        zeta = _modes(plant, pss, tcsc).em_damping
        out[name] = {"em_zeta": zeta.tolist(), "worst_zeta": float(zeta.min())}
    return out


def ranking(scores: dict, regime: str, disturbance: str = "pm_step") -> list[str]:
    """Controllers ordered best-first by ITAE (diverged last)."""
    def key(name):
        v = scores[name][regime][disturbance]["itae"]
        return math.inf if math.isnan(v) else v
    return sorted((c for c in CONTROLLERS if c in scores and c != "none"), key=key)
