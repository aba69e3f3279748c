"""Writing the results: JSON/CSV of every number, the Markdown report and the summary."""

from __future__ import annotations

import csv
import json
import math
import subprocess
from pathlib import Path
from typing import Any

from powersys.controllers import controller_from_dict, read_controller_file

from .config import CONTROLLERS, MAIN_FARM

__all__ = ["git_revision", "load_controllers", "write_json", "write_csv", "markdown_report",
           "summary"]

#: The paper's Table 4 (overshoot %, settling time s), for the side-by-side comparison.
PAPER_TABLE4 = {"CPSS": (18.2, 6.0), "ANFIS-PSS": (10.8, 4.3), "GA-LL": (8.6, 3.4),
                "ANFIS-GA-LL-TCSC": (4.2, 1.9)}
#: The paper's Table 3 (GA-LL parameters).
PAPER_TABLE3 = {"K": 11.0048, "T1": 0.3921, "T2": 0.1, "T3": 0.5075, "T4": 10.0999}


def git_revision(root: Path) -> str:
    """``HEAD``'s hash, ``+dirty`` if a tracked file outside ``results/`` has changes (results a
    previous run left uncommitted are outputs, not a change of the code that makes them)."""
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True,
                             text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--",
                                ".", ":(exclude)results"],
                               cwd=root, capture_output=True, text=True, check=True).stdout
        return rev + ("+dirty" if dirty.strip() else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _clean(obj):
    if isinstance(obj, float):
        return None if not math.isfinite(obj) else obj
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    return obj


def load_controllers(path: str | Path) -> dict[str, dict[str, Any]]:
    """Read a ``controllers.json`` written by the study back into controllers.

    Parameters
    ----------
    path : str or Path
        The file (e.g. ``results/controllers.json``).

    Returns
    -------
    dict
        ``{design name: {"pss": controller or None, "tcsc": controller or None}}``.

    Raises
    ------
    FileNotFoundError
        No such file.
    ValueError
        ``'<path>' is not a controller description file: ...`` for an empty, truncated,
        oversized or non-JSON file, a device, JSON nested too deep
        (:func:`powersys.controllers.read_controller_file`), or JSON of another shape; an
        invalid description inside names the design, the slot and the problem (see
        :func:`powersys.controllers.controller_from_dict`).
    """
    path = Path(path)
    data = read_controller_file(path)  # bounded; FileNotFoundError as is
    if not isinstance(data, dict) or not all(
            isinstance(v, dict) and set(v) == {"pss", "tcsc"} for v in data.values()):
        raise ValueError(f"{str(path)!r} is not a controller description file: expected "
                         "{design name: {'pss': ..., 'tcsc': ...}} as written by "
                         f"experiments.reproduce, got {type(data).__name__} "
                         f"{json.dumps(data)[:80]!r}")
    out: dict[str, dict[str, Any]] = {}
    for name, slots in data.items():
        out[name] = {}
        for slot, desc in slots.items():
            try:
                out[name][slot] = controller_from_dict(desc)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"{str(path)!r}, design {name!r}, {slot}: {exc}") from None
    return out


def write_json(path: Path, obj) -> Path:
    path.write_text(json.dumps(_clean(obj), indent=1, allow_nan=False))
    return path


def write_csv(path: Path, rows: list[dict]) -> Path:
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return path


def _fmt(v, nd=3):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    return f"{v:.{nd}f}"


def _eig_str(re, im):
    return f"{re:.3f}" if abs(im) < 1e-9 else f"{re:.3f} ± j{abs(im):.3f}"


def _eig_list(pairs) -> str:
    return ", ".join(_eig_str(re, im) for re, im in pairs if im >= 0) or "—"


def _rotor_modes_cell(e: dict) -> str:
    """Every mode with a rotor participation >= 0.1 (f, ζ, share), and "no dominant" where no
    mode's share exceeds 0.5."""
    modes = "; ".join(f"{m['hz']:.2f} Hz, ζ {m['zeta']:.3f} ({m['rotor_participation']:.2f})"
                      for m in e.get("rotor_modes", []))
    if "dominant_swing_mode" in e and not e["dominant_swing_mode"]:
        modes = "**no dominant swing mode**: " + modes
    return modes or "—"


def table2_markdown(eigen: dict, cases: list[str]) -> str:
    lines = ["| controller | case | swing mode (tracked) | ζ | f [Hz] | ζ_min, EM band 0.1-2 Hz "
             "| ζ_min, all oscillatory | rotor modes: f, ζ (rotor share ≥ 0.1) | washout "
             "| farm modes |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for name in eigen:
        for case in cases:
            e = eigen[name][case]
            sw = e["swing"]
            mode = (f"overdamped: real modes {sw['real_modes'][0]:.3f}, {sw['real_modes'][1]:.3f}"
                    if sw["overdamped"] else _eig_str(sw["real"], sw["imag"]))
            lines.append(f"| {name} | {case} | {mode} | {sw['zeta']:.3f} | {sw['hz']:.3f} | "
                         f"{e['zeta_min_em']:.3f} | {e['zeta_min_all']:.3f} | "
                         f"{_rotor_modes_cell(e)} | "
                         f"{_eig_list(e['washout'])} | {_eig_list(e['farm'])} |")
    return "\n".join(lines)


#: Table 4's columns per disturbance: (score key, header, decimals).
TABLE4_COLUMNS = {
    "pm_step": [("ddelta_overshoot_pct", "Δδ OS %", 1),
                ("ddelta_first_peak_overshoot_pct", "Δδ OS % within 1.6 s", 1),
                ("ddelta_rise_s", "Δδ rise 10-90 % [s]", 2), ("ddelta_settling_s", "Δδ Ts [s]", 2),
                ("domega_backswing_pct", "Δω back-swing %", 1),
                ("domega_settling_s", "Δω Ts [s]", 2),
                ("max_abs_ddelta_deg", "peak Δδ [°]", 2), ("final_ddelta_deg", "final Δδ [°]", 2),
                ("max_abs_domega", "max abs Δω [pu]", 5), ("itae", "ITAE", None),
                ("efd_min", "E_fd min [pu]", 2), ("efd_max", "E_fd max [pu]", 2)],
    "fault": [("first_swing_ddelta_deg", "first swing Δδ [°]", 2),
              ("first_swing_time_s", "at [s]", 2), ("max_abs_domega", "max abs Δω [pu]", 5),
              ("domega_backswing_pct", "Δω back-swing %", 1),
              ("domega_settling_s", "Δω Ts [s]", 2), ("ddelta_settling_s", "Δδ Ts [s]", 2),
              ("itae", "ITAE", None), ("efd_min", "E_fd min [pu]", 2),
              ("efd_max", "E_fd max [pu]", 2)],
    "wind_gust": [("first_swing_ddelta_deg", "first swing Δδ [°]", 3),
                  ("max_abs_domega", "max abs Δω [pu]", 6),
                  ("domega_settling_s", "Δω Ts [s]", 2), ("ddelta_settling_s", "Δδ Ts [s]", 2),
                  ("itae", "ITAE", None)],
}


def _cell(v, nd) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    return f"{v:.3g}" if nd is None else f"{v:.{nd}f}"


def _cct_cell(c: dict) -> str:
    """A CCT entry: the value, ``> lower bound`` where stable at ``cct_upper``, "unstable" where
    unstable without a fault; † where the longer horizon moves it by more than ``cct_tol``."""
    if c["unstable_at_rest"]:
        return "unstable"
    if c["stable_at_upper"]:
        return f"> {c['bracket'][0]:.3f}"
    return _cell(c["cct_s"], 3) + ("" if c.get("horizon_converged", True) else " †")


def _unstable_cell(e: dict) -> str:
    """"unstable", with the state that left its limit first and when where the run diverged."""
    cause = e.get("first_violation")
    if not e.get("diverged") or not cause:
        return "unstable"
    return f"unstable ({cause} first, t = {e['t_diverged_s']:.2f} s)"


def _loss_cell(c: dict) -> str:
    """How the first unstable duration above the CCT loses synchronism."""
    turns = c.get("turns_before_loss", -1)
    if turns < 0:
        return "—"
    return "first swing" if turns == 0 else f"after {turns} turns"


def table4_markdown(scores: dict, regimes: list[str], disturbance: str,
                    cct: dict | None = None) -> str:
    """One disturbance's part of Table 4 (columns :data:`TABLE4_COLUMNS`; CCT if given)."""
    cols = TABLE4_COLUMNS[disturbance]
    head = [h for _, h, _ in cols] + ["at equilibrium at the end"] + (
        ["CCT [s]", "loss above the CCT"] if cct is not None else [])
    lines = ["| controller | regime | " + " | ".join(head) + " |",
             "|---|---|" + "---|" * len(head)]
    for name in scores:
        for regime in regimes:
            e = scores[name][regime][disturbance]
            cells = (["unstable"] * (len(cols) + 1) if e["unstable"]
                     else [_cell(e[k], nd) for k, _, nd in cols]
                     + ["yes" if e["settled_at_end"] else "no"])
            if cct is not None:
                cells += [_cct_cell(cct[name][regime]), _loss_cell(cct[name][regime])]
            lines.append(f"| {name} | {regime} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def table3_markdown(params: dict) -> str:
    """The GA-tuned lead-lags (GA, then refined: values, objective, ζ_min, method) and the
    parallel controller's final parameters beside the paper's Table 3."""
    tuned = ("CPSS", "GA-LL", "GA-LL (robust)")
    lines = ["| parameter | paper (GA-LL) | " + " | ".join(f"{n}: GA | {n}: refined" for n in tuned)
             + " | ANFIS-GA-LL-TCSC |", "|---|---|" + "---|---|" * len(tuned) + "---|"]
    final = params["ANFIS-GA-LL-TCSC"]["final"]
    for n in ["K", "T1", "T2", "T3", "T4", "Tw", "k_e", "k_de", "k_u"]:
        row = [PAPER_TABLE3.get(n)]
        for t in tuned:
            row += [params[t]["ga"].get(n), params[t]["refined"].get(n)]
        row.append(final.get(n))
        lines.append(f"| {n} | " + " | ".join("—" if v is None else f"{v:.4g}" for v in row) + " |")
    for key, label, nd in (("J", "objective (-softmin ζ)", 5), ("zeta_min", "ζ_min, 3 regimes", 4),
                           ("abido_J", "Abido objective", 5)):
        cells = []
        for t in tuned:
            cells += [f"{params[t][key + '_ga']:.{nd}g}", f"{params[t][key + '_refined']:.{nd}g}"]
        lines.append(f"| {label} | — | " + " | ".join(cells) + " | — |")
    lines.append("| refinement | — | " + " | ".join(
        f"— | {params[t]['method']}: {params[t]['improvement']:+.2e} in "
        f"{params[t]['refine_evaluations']} evaluations" for t in tuned) + " | — |")
    return "\n".join(lines)


def refinement_markdown(study: dict) -> str:
    """GA alone against a shorter GA + refinement at (at most) equal cost, per seed."""
    lines = ["| objective | method | seed | GA alone (cost) | shorter GA | + refinement (cost) "
             "| better than GA alone |", "|---|---|---|---|---|---|---|"]
    for label, entry in study["objectives"].items():
        for run in entry["seeds"]:
            a, r = run["ga_alone"], run["ga_refine"]
            lines.append(f"| {label} | {r['method']} | {run['seed']} | {a['fun']:.6g} "
                         f"({a['cost']}) | {r['fun_short_ga']:.6g} | {r['fun']:.6g} "
                         f"({r['cost']:.0f}) | "
                         f"{'yes' if run['refine_better_than_ga_alone'] else 'no'} |")
    return "\n".join(lines)


def end_to_end_markdown(params: dict) -> str:
    """The end-to-end trainings and the parallel controller's GA-vs-end-to-end comparison."""
    lines = ["| controller | steps | kept step | validation loss: start → kept | seconds | "
             "scenario simulations |", "|---|---|---|---|---|---|"]
    for name in ("ANFIS-PSS", "ANFIS-GA-LL-TCSC"):
        t = params[name]["end_to_end"]
        lines.append(f"| {name} | {len(t['train_loss'])} | {t['best_step']} | "
                     f"{t['val_start']:.4f} → {t['val_best']:.4f} | {t['seconds']:.0f} | "
                     f"{t['simulations']} |")
    c = params["ANFIS-GA-LL-TCSC"]["comparison"]
    v = c["validation_itae_vs_ga_ll"]
    lines += ["", f"Parallel controller at about equal compute ({c['ga_seconds']:.0f} s GA, "
              f"{c['e2e_seconds']:.0f} s end-to-end): validation ITAE relative to the GA-LL's "
              f"{v['GA']:.4f} (GA) and {v['end-to-end']:.4f} (end-to-end); the table's row is "
              f"the {c['chosen']} design."]
    return "\n".join(lines)


def paper_comparison_markdown(scores: dict, regimes: list[str]) -> str:
    lines = ["| controller | paper OS % | paper Ts [s] | ours Δδ OS % (" + ", ".join(regimes)
             + ") | ours Δδ Ts [s] (" + ", ".join(regimes) + ") |", "|---|---|---|---|---|"]
    for name, (os_p, ts_p) in PAPER_TABLE4.items():
        pm = [scores[name][r]["pm_step"] for r in regimes]
        os_ours = ", ".join(_fmt(e["ddelta_overshoot_pct"], 1) for e in pm)
        ts_ours = ", ".join(_fmt(e["ddelta_settling_s"], 2) for e in pm)
        lines.append(f"| {name} | {os_p} | {ts_p} | {os_ours} | {ts_ours} |")
    return "\n".join(lines)


def farm_types_markdown(eigen: dict, scores: dict, cct: dict, sweep: dict, variants: dict,
                        regimes: list[str], main_farm: str) -> str:
    """The main farm's key numbers beside those of the other farm types, per controller."""
    rows = {main_farm: {"eigen": eigen, "scores": scores, "cct": cct, "sweep": sweep}, **variants}
    lines = ["| controller | farm | regime | swing mode | ζ_min, EM band | P_m step: Δδ OS % | "
             "P_m step: Δδ Ts [s] | fault: ITAE | CCT [s] | worst swing ζ over P × wind |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for name in CONTROLLERS:
        for farm, d in rows.items():
            for regime in regimes:
                e, sw = d["eigen"][name][regime], d["eigen"][name][regime]["swing"]
                mode = ("overdamped" if sw["overdamped"]
                        else f"{_eig_str(sw['real'], sw['imag'])} (ζ {sw['zeta']:.3f})")
                pm, fault = d["scores"][name][regime]["pm_step"], d["scores"][name][regime]["fault"]
                cct_s = _cct_cell(d["cct"][name][regime])
                cells = [mode, f"{e['zeta_min_em']:.3f}"]
                cells += (["unstable"] * 2 if pm["unstable"] else
                          [_cell(pm["ddelta_overshoot_pct"], 1), _cell(pm["ddelta_settling_s"], 2)])
                cells += [_unstable_cell(fault) if fault["unstable"]
                          else _cell(fault["itae"], None),
                          cct_s,
                          f"{d['sweep'][name]['worst_swing_zeta']:.3f}"]
                lines.append(f"| {name} | {farm} | {regime} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def summary(scores: dict, eigen: dict, cct: dict, params: dict, meta: dict) -> dict:
    """``results/summary.json``: every controller x case with its swing mode, damping, CCT and
    the time-domain scores of every disturbance."""
    out = {"meta": meta, "controllers": {}, "parameters": params}
    for name in eigen:
        out["controllers"][name] = {}
        for case, e in eigen[name].items():
            entry = {"eigen": {"swing": {k: v for k, v in e["swing"].items() if k != "text"},
                               "zeta_min_em": e["zeta_min_em"],
                               "zeta_min_all": e["zeta_min_all"]}}
            if case in cct.get(name, {}):
                entry["cct_s"] = cct[name][case]["cct_s"]
            entry.update(scores.get(name, {}).get(case, {}))
            out["controllers"][name][case] = entry
    return out


def markdown_report(*, meta: dict, eigen: dict, scores: dict, cct: dict, params: dict,
                    sweep: dict, variants: dict, regimes: list[str], disturbances: list[str],
                    figures: dict[str, str], rules: list[str], refinement: dict) -> str:
    cases = regimes + ["no farm"]
    wc = params["worst_case_damping"]
    robust = "\n".join(f"| {n} | " + " | ".join(f"{wc[g][n]:.3f}" for g in wc) + " |"
                       for n in next(iter(wc.values())) if n != "points")
    worst = "\n".join(f"| {n} | {sweep[n]['worst_swing_zeta']:.3f} | "
                      f"{sweep[n]['worst_zeta_min_em']:.3f} |" for n in eigen if n in sweep)
    figs = "\n".join(f"![{k}]({v})" for k, v in figures.items())
    t4 = "\n\n".join(
        f"### {d}\n\n" + table4_markdown(scores, regimes, d, cct if d == "fault" else None)
        for d in disturbances)
    return f"""# Reproduction of "Parallel ANFIS-GA Lead-Lag Controller ..." (generated)

Generated by `python3 -m experiments.reproduce{' --quick' if meta['config']['quick'] else ''}`
at git revision `{meta['git_revision']}`, seed {meta['config']['seed']}, in
{meta['total_seconds']:.0f} s. Study case: `powersys.StudyCase()` (docs/model.md; farm:
{MAIN_FARM}),
P = {meta['config']['P']} pu, V_t = {meta['config']['Vt']} pu. {'**Quick mode: tiny budgets, '
'numbers are a smoke test only.**' if meta['config']['quick'] else ''}

## Table 2 — closed-loop eigenvalues

The swing mode is the open-loop electromechanical mode followed by continuation while the
controllers' loop gain goes from 0 to 1 (`powersys.tracking.track_swing_mode`); "overdamped"
where the pair has met the real axis. ζ_min over the electromechanical band (0.1-2 Hz) and over
all oscillatory modes (> 0.1 Hz) are separate columns; washout and farm modes are labelled by
their participation factors (`powersys.modal.label_modes`). "Rotor modes" lists every mode in
which the rotor states (δ, ω) take a participation share of at least 0.1 (largest first; the share
in brackets; `powersys.modal.rotor_modes`); where no mode's share exceeds 0.5 the rotor
oscillation is shared between modes and the row says **no dominant swing mode**: the tracked mode
is then one of several, and its ζ is not "the" swing damping.

{table2_markdown(eigen, cases)}

Full eigenvalue lists with ζ, Hz and labels: `table2_eigenvalues.json`; modal tables with
participation factors: `modal_tables.txt`.

## Table 3 — optimised parameters (GA, then gradient refinement)

{table3_markdown(params)}

CPSS, GA-LL: `K, T1, T3` by the same GA (paper Table 1 settings) on the same smooth objective,
minus the soft-min damping over the oscillatory modes of the three regimes (T2 = T4 = 0.1 s,
Tw = 12 s fixed as in the paper's text), then refined by the method named in the last row; the
robust GA-LL on the whole loading x wind grid of the robustness sweep. ANFIS-GA-LL-TCSC: the
final parameters of the parallel controller (`table3_parameters.json` has the GA's and the
end-to-end design's).

### Does the gradient pay? GA alone against a shorter GA + refinement, equal cost

{refinement_markdown(refinement)}

### End-to-end training through the simulator

{end_to_end_markdown(params)}

### Robust design: worst ζ_min (oscillatory modes above 0.2 Hz)

| controller | {' | '.join(f"{g} ({wc[g]['points']} points)" for g in wc)} |
|---|{'---|' * len(wc)}
{robust}

## Table 4 — time-domain performance

Every disturbance starts at t0 = 1 s; every time is measured from t0 and every final value is
the post-disturbance equilibrium (`powersys.stability.post_disturbance_equilibrium`), not the
last sample. Δδ: overshoot in % of the net change (where the equilibrium moves) over the whole
record and within the first 1.6 s after the disturbance (about two swing periods: the swing's
overshoot, without a later peak of the washout tail's creep), the 10-90 % rise time towards
the new equilibrium, and the 2 % settling time (band: 2 % of the net change, or of the peak
excursion where the net change is below 10 % of it; where Δδ creeps to its peak, a settling
time that ends at the peak is essentially a rise time); its peak, its final (equilibrium)
value, its first-swing peak and time; E_fd min / max: the field voltage's range over the record
(the exciter's limits are ±6 pu). Δω:
back-swing (largest excursion opposite to the first peak, % of it), 2 % settling time (band: 2 %
of its peak), largest |Δω|; ITAE = ∫ (t - t0) |Δω| dt over the {meta['config']['t_end']:g} s
record. "at equilibrium at the end": Δδ(t_end) is within the settling band around the
equilibrium (where not, the settling time is "—": not settled within the record). CCT: critical
clearing time of a three-phase fault at bus m (batched bisection to
{meta['config']['cct_tol'] * 1e3:g} ms; loss of synchronism = |Δδ| > π within
{meta['config']['cct_t_after']:g} s after clearing; the same runs searched again over
{meta['config']['cct_t_after'] + meta['config'].get('cct_t_check', 0.0):g} s, and † marks a CCT
that the longer horizon moves by more than the bisection's width). "loss above the CCT": how the
shortest unstable duration found loses synchronism, in the first swing or after that many turns
of the rotor (sign changes of ω − 1). "unstable": the run lost synchronism, or
the post-disturbance equilibrium is small-signal unstable (nothing settles there).

{t4}

### Beside the paper's Table 4 (P_m step)

{paper_comparison_markdown(scores, regimes)}

## Farm type (beyond the paper)

The controllers designed on the {MAIN_FARM} farm, evaluated with the other farm types (same P,
V_t and wind speeds; `farm_types.json`). A fault run that lost synchronism names the state that
left its limit first and the time (the fault starts at t = 1 s): `delta` (the rotor slipped a
pole), `omega`, or the SCIG farm's `wind.slip` (the induction generator past its slip limit,
docs/wind.md):

{farm_types_markdown(eigen, scores, cct, sweep, variants, regimes, MAIN_FARM)}

## Robustness (beyond the paper): worst damping over P × wind speed

| controller | worst ζ of the tracked swing mode | worst ζ_min, EM band |
|---|---|---|
{worst}

## Figures

{figs}

## ANFIS rules of the parallel controller (first 5 of {len(rules)})

```
{chr(10).join(rules[:5])}
```
"""
