"""Evaluation of the tuned controllers: eigenvalues (Table 2), time-domain scores and critical
clearing times (Table 4) and the robustness sweep.

Table 2 (``powersys.tracking``, ``powersys.modal``): the swing mode is the open-loop
electromechanical mode followed by continuation while the controllers' loop gain goes from 0 to
1 (not the closed-loop mode with the largest δ/ω participation, which under strong TCSC control
can be an exciter-TCSC control mode); every mode is labelled (swing, washout, farm,
exciter/control, other); ζ_min is reported over the electromechanical band 0.1-2 Hz and over
all oscillatory modes separately.

Table 4 (``powersys.metrics``, ``docs/ga_metrics.md``): every metric is measured from the
disturbance's onset ``t0`` (times are times after it, ITAE weighs ``t - t0``) against the true
final value, the post-disturbance equilibrium (``powersys.stability``):

* ``Δδ = δ - δ0``: overshoot beyond its final value in % of the net change (only where the
  disturbance moves the equilibrium: the P_m step) and settling time (2 % band of the step, or
  of the peak excursion where the net change is below 10 % of it); first-swing peak and time;
* ``Δω``: back-swing (largest excursion opposite to the first peak, in % of it), settling time
  (2 % band of the peak excursion), largest ``|Δω|``, ITAE ``∫ (t - t0) |Δω| dt``;
* the critical clearing time of a three-phase fault at bus m (batched bisection to 1 ms).

A run that loses synchronism, or whose post-disturbance equilibrium does not exist, is
"unstable" in every column (NaN in the JSON).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from powersys import ClosedLoop, linearize, modal_analysis, operating_point, simulate
from powersys.linear import LinearModel, close_loop
from powersys.metrics import (
    AUTO_STEP_RATIO,
    backswing,
    final_value_reached,
    first_swing,
    itae,
    max_abs,
    overshoot,
    rise_time,
    settling_time,
)
from powersys.modal import ModalResult, label_modes, min_damping, rotor_modes
from powersys.objectives import closed_loop_matrix, disturbance_onsets
from powersys.simulate import standard_disturbances
from powersys.stability import critical_clearing_time, post_disturbance_equilibrium
from powersys.tracking import (
    ModeTrack,
    SwingMode,
    track_modes,
    track_swing_mode,
    track_swing_sweep,
)

from .config import StudyConfig
from .design import StudyOperatingPoints

__all__ = ["ClosedLoopModes", "closed_loop_modes", "eigen_table",
           "farm_variant", "modal_entry", "time_domain", "critical_clearing_times",
           "robustness_sweep"]


#: The electromechanical band [Hz] over which Table 2's ζ_min (EM band) is taken (Kundur 1994,
#: section 12.1: local and inter-area modes lie in 0.1-2 Hz).
EM_BAND_HZ = (0.1, 2.0)
#: Modes above this frequency [Hz] count as oscillatory for ζ_min (all oscillatory modes).
OSCILLATORY_HZ = 0.1


@dataclass(frozen=True)
class ClosedLoopModes:
    """Modal analysis of one controller's closed loop over a batch of operating points."""

    modes: ModalResult  #: every mode, participation factors
    swing: SwingMode  #: the open-loop EM mode followed to the closed loop
    labels: np.ndarray  #: (..., n) "swing", "washout", "farm", "exciter/control", "other"


def closed_loop_modes(plant: LinearModel, pss, tcsc) -> ClosedLoopModes:
    """Modes, tracked swing mode and mode labels of ``plant`` closed with ``pss`` / ``tcsc``."""
    with torch.no_grad():
        loop = close_loop(plant, pss, tcsc)
        modes = modal_analysis(loop.A, loop.state_names)
        swing = track_swing_mode(plant, pss=pss, tcsc=tcsc)
    return ClosedLoopModes(modes, swing, label_modes(modes, swing.indices_in(modes)))


def eigen_table(controllers: dict, ops: StudyOperatingPoints, cfg: StudyConfig) -> dict:
    """Eigenvalues, labels, the tracked swing mode and ζ_min of every controller and case.

    Returns ``{controller: {case: entry}}`` with ``entry`` as in :func:`modal_entry`; the cases
    are the regimes (``"8 m/s"``, ...) and ``"no farm"``.
    """
    cases = [f"{v:g} m/s" for v in cfg.wind_speeds]
    plants = {"regimes": linearize(None, ops.regimes), "no farm": linearize(None, ops.no_farm)}
    out: dict = {}
    for name, (pss, tcsc) in controllers.items():
        reg = closed_loop_modes(plants["regimes"], pss, tcsc)
        out[name] = {label: modal_entry(reg, i) for i, label in enumerate(cases)}
        out[name]["no farm"] = modal_entry(closed_loop_modes(plants["no farm"], pss, tcsc), ())
    return out


def _pairs(values: Tensor) -> list[list[float]]:
    return [[float(z.real), float(z.imag)] for z in values]


def modal_entry(cl: ClosedLoopModes, index: int | tuple) -> dict:
    """One case of Table 2 (``index`` selects it from the batch).

    Keys: ``eigenvalues`` ``[[re, im], ...]``, ``zeta``, ``hz``, ``labels`` (per mode);
    ``swing`` (``real``, ``imag``, ``zeta``, ``hz``, ``overdamped``, ``real_modes``, ``text``);
    ``zeta_min_em`` (oscillatory modes in :data:`EM_BAND_HZ`) and ``zeta_min_all`` (every mode
    above :data:`OSCILLATORY_HZ`); ``washout`` and ``farm`` (the modes with those labels);
    ``rotor_modes`` (every mode with a rotor (δ + ω) participation of at least 0.1, largest
    share first: ``real``, ``imag``, ``hz``, ``zeta``, ``rotor_participation``;
    :func:`powersys.modal.rotor_modes`) and ``dominant_swing_mode`` (some mode's rotor share
    exceeds 0.5; False: the rotor oscillation is shared between modes and no single mode is
    "the" swing mode); ``table`` (the modal table with Table 2's labels, the rotor share and
    the participation factors; ``*`` the tracked swing mode).
    """
    sel = cl.modes.select(index)
    labels = cl.labels[index].tolist()
    ev = sel.eigenvalues
    idx = index if isinstance(index, tuple) else (index,)
    lam = complex(cl.swing.eigenvalue[idx])
    over = bool(cl.swing.overdamped[idx])
    with torch.no_grad():
        rotor = rotor_modes(sel)
    listed = sorted(rotor.listed.nonzero().flatten().tolist(),
                    key=lambda i: -float(rotor.rotor_participation[i]))
    return {
        "eigenvalues": _pairs(ev),
        "zeta": [float(z) for z in sel.damping],
        "hz": [float(f) for f in sel.frequency_hz],
        "labels": labels,
        "swing": {"real": lam.real, "imag": lam.imag, "zeta": float(cl.swing.zeta[idx]),
                  "hz": float(cl.swing.freq_hz[idx]), "overdamped": over,
                  "real_modes": cl.swing.real_modes[idx].tolist() if over else None,
                  "text": cl.swing.describe(idx)},
        "zeta_min_em": float(min_damping(ev, *EM_BAND_HZ)),
        "zeta_min_all": float(min_damping(ev, OSCILLATORY_HZ)),
        "washout": _pairs(ev[[i for i, lab in enumerate(labels) if lab == "washout"]]),
        "farm": _pairs(ev[[i for i, lab in enumerate(labels) if lab == "farm"]]),
        "rotor_modes": [{"real": float(rotor.eigenvalues[i].real),
                         "imag": float(rotor.eigenvalues[i].imag),
                         "hz": float(rotor.frequency_hz[i]), "zeta": float(rotor.damping[i]),
                         "rotor_participation": float(rotor.rotor_participation[i])}
                        for i in listed],
        "dominant_swing_mode": bool(rotor.dominant),
        "table": sel.table(labels=labels),
    }


#: Table 4's columns (besides the per-case flags); all NaN ("unstable") for a diverged run.
SCORE_KEYS = ("ddelta_overshoot_pct", "ddelta_first_peak_overshoot_pct", "ddelta_rise_s",
              "ddelta_settling_s", "domega_backswing_pct",
              "domega_settling_s", "first_swing_ddelta_deg", "first_swing_time_s",
              "max_abs_ddelta_deg", "max_abs_domega", "itae", "final_ddelta_deg", "efd_min",
              "efd_max")
#: The window after the disturbance [s] of the first-peak overshoot: about two periods of the
#: swing (1/1.23 Hz open loop, 0.9-1.8 Hz closed loop), so that a peak of Δδ that comes later
#: (a creep of the washout tail, not a swing) does not count as overshoot.
FIRST_PEAK_WINDOW_S = 1.6


def time_domain(controllers: dict, ops: StudyOperatingPoints, cfg: StudyConfig,
                progress=print) -> tuple[dict, dict]:
    """Simulate every controller x regime x disturbance; scores and traces.

    Every metric is measured from the disturbance's onset ``t0`` (times after it; ITAE with
    ``t - t0``) against the true final value: the post-disturbance equilibrium
    (:func:`powersys.stability.post_disturbance_equilibrium`), not the last sample.

    Returns
    -------
    scores : dict
        ``{controller: {regime: {disturbance: entry}}}`` with the :data:`SCORE_KEYS` (NaN where
        ``unstable``: the run lost synchronism (``diverged``) or the post-disturbance
        equilibrium does not exist or is small-signal unstable), ``settled_at_end`` (the
        record ends within the 2 % band around the equilibrium's Δδ), and for a run that lost
        synchronism ``first_violation`` (the state that left its limit first, e.g. ``"delta"``
        or the SCIG farm's ``"wind.slip"``; ``"network"``: the network solution failed; ``""``:
        none) and ``t_diverged_s`` (when; None without).
    traces : dict
        ``{controller: {"t", "domega", "ddelta_deg", "u", "efd", "disturbances"}}``, arrays
        shaped (regime, disturbance, n_t); ``u`` is the controller's output (``u_pss`` +
        ``u_tcsc``: one of them is zero for every study controller), ``efd`` the field voltage.
    """
    dists = standard_disturbances()
    names = list(dists)
    t0 = disturbance_onsets(list(dists.values()))
    op_b = ops.regimes.with_scenario_axis()
    scores: dict = {}
    traces: dict = {}
    for name, (pss, tcsc) in controllers.items():
        progress(f"  simulating {name} ({len(cfg.wind_speeds)} regimes x {len(names)} "
                 f"disturbances, {cfg.t_end:g} s)")
        loop = ClosedLoop(op_b, pss=pss, tcsc=tcsc)
        with torch.no_grad():
            res = simulate(loop, list(dists.values()), t_end=cfg.t_end, dt=cfg.dt)
        eq = post_disturbance_equilibrium(loop, list(dists.values()))
        t, dw = res.t, res.domega
        delta0 = res["delta"][..., :1]
        dd = res["delta"] - delta0
        dd_end = eq.delta - delta0[..., 0]
        kw = dict(t0=t0, check_finite=False)
        # overshoot only where the equilibrium moves (AUTO_STEP_RATIO: as settling_time's "auto")
        moves = dd_end.abs() >= AUTO_STEP_RATIO * max_abs(t, dd, **kw)
        n_peak = int((t <= float(t0.max()) + FIRST_PEAK_WINDOW_S).sum())
        cols = {
            "ddelta_overshoot_pct": torch.where(
                moves, overshoot(t, dd, y0=0.0, y_end=dd_end, **kw), math.nan),
            "ddelta_first_peak_overshoot_pct": torch.where(
                moves, overshoot(t[:n_peak], dd[..., :n_peak], y0=0.0, y_end=dd_end, **kw),
                math.nan),
            "ddelta_rise_s": torch.where(
                moves, rise_time(t, dd, y0=0.0, y_end=dd_end, **kw), math.nan),
            "ddelta_settling_s": settling_time(t, dd, band=0.02, reference="auto", y0=0.0,
                                               y_end=dd_end, **kw),
            "domega_backswing_pct": backswing(t, dw, y0=0.0, **kw),
            "domega_settling_s": settling_time(t, dw, band=0.02, reference="peak", y0=0.0,
                                               y_end=0.0, **kw),
            "max_abs_domega": max_abs(t, dw, **kw),
            "max_abs_ddelta_deg": torch.rad2deg(max_abs(t, dd, **kw)),
            "itae": itae(t, dw, **kw),
            "final_ddelta_deg": torch.rad2deg(dd_end).expand(dw.shape[:-1]),
            # the field voltage's range over the record (its limits: ±Efd_max)
            "efd_min": res["Efd"].amin(-1),
            "efd_max": res["Efd"].amax(-1),
        }
        swing, swing_time = first_swing(t, dd, y0=0.0, **kw)
        cols["first_swing_ddelta_deg"] = torch.rad2deg(swing)
        cols["first_swing_time_s"] = swing_time
        settled = final_value_reached(t, dd, y_end=dd_end, band=0.02, reference="auto", y0=0.0,
                                      **kw)
        # a run counts only if it keeps synchronism and has a stable equilibrium to settle at
        good = ~res.diverged & eq.converged & eq.stable
        causes = np.asarray(res.violation_names()).reshape(res.diverged.shape)
        scores[name] = {}
        for i, v in enumerate(cfg.wind_speeds):
            regime = f"{v:g} m/s"
            scores[name][regime] = {}
            for j, d in enumerate(names):
                ok = bool(good[i, j])
                entry = {k: float(c[i, j]) if ok else math.nan for k, c in cols.items()}
                entry.update(diverged=bool(res.diverged[i, j]), unstable=not ok,
                             settled_at_end=bool(settled[i, j]) and ok,
                             first_violation=str(causes[i, j]),
                             t_diverged_s=float(res.t_diverged[i, j]))
                scores[name][regime][d] = entry
        traces[name] = {"t": t.numpy(), "domega": dw.numpy(),
                        "ddelta_deg": torch.rad2deg(dd).numpy(),
                        "u": (res.u_pss + res.u_tcsc).numpy(), "efd": res["Efd"].numpy(),
                        "disturbances": names}
    return scores, traces


def critical_clearing_times(controllers: dict, ops: StudyOperatingPoints,
                            cfg: StudyConfig) -> dict:
    """CCT [s] of a three-phase fault at bus m per controller and regime.

    Returns ``{controller: {regime: {"cct_s", "stable_at_upper", "unstable_at_rest",
    "bracket", "cct_longer_horizon_s", "horizon_converged", "instability",
    "turns_before_loss"}}}``: ``cct_s`` is ``inf`` beyond :attr:`StudyConfig.cct_upper`
    (``stable_at_upper``) and NaN where the loop is unstable without a fault; loss of
    synchronism is decided over :attr:`StudyConfig.cct_t_after` after clearing, and
    ``cct_longer_horizon_s`` is the CCT over ``cct_t_after + cct_t_check`` from the same runs
    (``horizon_converged`` where they agree within ``cct_tol``); ``instability`` is
    ``"first-swing"`` or ``"multi-swing"`` just above the CCT (``turns_before_loss`` rotor
    turns before the loss; ``"stable at upper"`` / ``"unstable at rest"`` where there is none,
    turns -1).
    """
    out: dict = {}
    for name, (pss, tcsc) in controllers.items():
        with torch.no_grad(), warnings.catch_warnings():
            # unstable-at-rest elements are reported in the table, not as a warning
            warnings.filterwarnings("ignore", message="critical_clearing_time",
                                    category=RuntimeWarning)
            cct = critical_clearing_time(ClosedLoop(ops.regimes, pss=pss, tcsc=tcsc),
                                         upper=cfg.cct_upper, tol=cfg.cct_tol,
                                         t_after=cfg.cct_t_after, t_check=cfg.cct_t_check,
                                         dt=cfg.dt)
        kinds = np.atleast_1d(cct.instability_kind())
        out[name] = {f"{v:g} m/s": {"cct_s": float(cct.cct[i]),
                                    "stable_at_upper": bool(cct.stable_at_upper[i]),
                                    "unstable_at_rest": bool(cct.unstable_at_rest[i]),
                                    "bracket": cct.bracket[i].tolist(),
                                    "cct_longer_horizon_s": float(cct.cct_longer_horizon[i]),
                                    "horizon_converged": bool(cct.horizon_converged[i]),
                                    "instability": str(kinds[i]),
                                    "turns_before_loss": int(cct.turns_before_loss[i])}
                     for i, v in enumerate(cfg.wind_speeds)}
    return out


def robustness_sweep(controllers: dict, cfg: StudyConfig, case=None) -> dict:
    """Damping of every controller over loading x wind speed (eigen-analysis).

    Returns ``{"P": [...], "wind": [...], controller: {"swing_zeta": [[...]],
    "zeta_min_em": [[...]], "worst_swing_zeta": z, "worst_zeta_min_em": z}}``: the tracked
    swing mode's ζ and ζ_min over the electromechanical band at each point.
    """
    P = torch.tensor(cfg.sweep_P, dtype=torch.float64)[:, None]
    v = torch.tensor(cfg.sweep_wind, dtype=torch.float64)[None, :]
    op = operating_point(case, P=P, Vt=cfg.Vt, wind_speed=v)
    plant = linearize(None, op)
    out: dict = {"P": list(cfg.sweep_P), "wind": list(cfg.sweep_wind)}
    for name, (pss, tcsc) in controllers.items():
        cl = closed_loop_modes(plant, pss, tcsc)
        swing_zeta = cl.swing.zeta
        em = min_damping(cl.modes.eigenvalues, *EM_BAND_HZ)
        out[name] = {"swing_zeta": swing_zeta.tolist(), "zeta_min_em": em.tolist(),
                     "worst_swing_zeta": float(swing_zeta.min()),
                     "worst_zeta_min_em": float(em.min())}
    return out


def rotor_mode_loci(plant: LinearModel, pss, tcsc, index: int, entry: dict
                    ) -> tuple[ModeTrack, list[str]]:
    """Every mode of Table 2's ``entry["rotor_modes"]`` (rotor participation >= 0.1; of a pair
    its upper member) followed in loop gain from the closed loop (α = 1) back to the open loop
    (α = 0) at the regime ``index`` of ``plant`` (batch (n_regimes,)), and a legend label per
    mode ("f Hz, ζ, rotor share"): the root loci of the modes the rotor swings in."""
    one = dataclasses.replace(plant, A=plant.A[index], B=plant.B[index], C=plant.C[index],
                              D=plant.D[index], x0=plant.x0[index])

    def matrix(a: float) -> Tensor:
        return closed_loop_matrix(dataclasses.replace(one, B=one.B * a), pss, tcsc).detach()

    modes = [m for m in entry["rotor_modes"] if m["imag"] >= 0.0]
    start = torch.tensor([complex(m["real"], m["imag"]) for m in modes], dtype=torch.complex128)
    labels = [f"{m['hz']:.2f} Hz, ζ {m['zeta']:.2f} (rotor {m['rotor_participation']:.2f})"
              for m in modes]
    with torch.no_grad():
        return track_modes(matrix, start, alpha=(1.0, 0.0)), labels


def swing_sweep(controllers: dict, cfg: StudyConfig, case=None) -> dict:
    """Every controller's swing mode followed across the wind sweep at the study's loading.

    Over ``cfg.fine_wind`` at ``P = cfg.P`` the swing mode is identified at the regime nearest
    12 m/s by the loop-gain continuation (Table 2's tracking) and followed from there across
    the neighbouring operating points (:func:`powersys.tracking.track_swing_sweep`: both
    members of the pair, matched by eigenvector MAC), so that adjacent points report the same
    branch; the per-point loop-gain continuation is kept beside it (``gain_zeta``) and
    ``branch_switch`` marks where the two disagree.

    Returns ``{"wind": [...], "anchor_m_s": v, controller: {"zeta", "freq_hz", "real",
    "imag", "overdamped", "rotor_participation", "ambiguous", "branch_switch", "gain_zeta",
    "branch_switch_wind", "max_step_zeta", "max_step_gain_zeta"}}`` (lists over the sweep;
    ``max_step_*`` the largest change of ζ between neighbouring points).
    """
    v = torch.tensor(cfg.fine_wind, dtype=torch.float64)
    plant = linearize(None, operating_point(case, P=cfg.P, Vt=cfg.Vt, wind_speed=v))
    anchor = int((v - 12.0).abs().argmin())
    out: dict = {"wind": v.tolist(), "anchor_m_s": float(v[anchor])}
    for name, (pss, tcsc) in controllers.items():
        sw = track_swing_sweep(plant, v, pss=pss, tcsc=tcsc, anchor=anchor)
        z, zg = sw.zeta.detach(), sw.gain_track.zeta.detach()
        lam = sw.eigenvalue.detach()
        out[name] = {"zeta": z.tolist(), "freq_hz": sw.freq_hz.tolist(),
                     "real": lam.real.tolist(), "imag": lam.imag.tolist(),
                     "overdamped": sw.overdamped.tolist(),
                     "rotor_participation": sw.rotor_participation.tolist(),
                     "ambiguous": sw.ambiguous.tolist(),
                     "branch_switch": sw.branch_switch.tolist(), "gain_zeta": zg.tolist(),
                     "branch_switch_wind": v[sw.branch_switch].tolist(),
                     "max_step_zeta": float((z[1:] - z[:-1]).abs().max()) if len(v) > 1
                     else 0.0,
                     "max_step_gain_zeta": float((zg[1:] - zg[:-1]).abs().max()) if len(v) > 1
                     else 0.0}
    return out


def farm_variant(farm: str, controllers: dict, cfg: StudyConfig,
                 threads: int | None = None) -> dict:
    """Every evaluation of ``controllers`` (designed on the main farm) on the farm ``farm``:
    ``{"eigen", "scores", "cct", "sweep"}``.

    A module-level function of picklable arguments, so that the study can run it in a worker
    process (``threads``: the worker's torch threads) while it evaluates the main farm.
    """
    from .config import farm_case
    from .design import study_operating_points

    if threads is not None:
        torch.set_num_threads(threads)
    case = farm_case(farm)
    ops = study_operating_points(cfg, case)
    scores, _ = time_domain(controllers, ops, cfg, progress=lambda _msg: None)
    return {"eigen": eigen_table(controllers, ops, cfg), "scores": scores,
            "cct": critical_clearing_times(controllers, ops, cfg),
            "sweep": robustness_sweep(controllers, cfg, case=case)}
