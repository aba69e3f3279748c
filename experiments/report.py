"""Writing the results: JSON/CSV of every number, the Markdown report and the summary."""

from __future__ import annotations

import csv
import json
import math
import subprocess
from pathlib import Path

from powersys import ANFISController, LeadLag, Parallel
from powersys.controllers import limits_to_json

from .config import CONTROLLERS

__all__ = ["git_revision", "controller_to_dict", "write_json", "write_csv", "markdown_report",
           "summary"]

#: The paper's Table 4 (overshoot %, settling time s), for the side-by-side comparison.
PAPER_TABLE4 = {"CPSS": (18.2, 6.0), "ANFIS-PSS": (10.8, 4.3), "GA-LL": (8.6, 3.4),
                "ANFIS-GA-LL-TCSC": (4.2, 1.9)}
#: The paper's Table 3 (GA-LL parameters).
PAPER_TABLE3 = {"K": 11.0048, "T1": 0.3921, "T2": 0.1, "T3": 0.5075, "T4": 10.0999}


def git_revision(root: Path) -> str:
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True,
                             text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=root, capture_output=True, text=True, check=True).stdout
        return rev + ("+dirty" if dirty.strip() else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def controller_to_dict(ctrl) -> dict | None:
    """A reloadable description of a controller (see :func:`controller_from_dict`)."""
    if ctrl is None:
        return None
    if isinstance(ctrl, LeadLag):
        return {"type": type(ctrl).__name__, **ctrl.parameters_dict()}
    if isinstance(ctrl, ANFISController):
        return {"type": "ANFISController", **ctrl.to_dict()}
    if isinstance(ctrl, Parallel):
        return {"type": "Parallel", "limits": limits_to_json(ctrl.limits),
                "parts": [controller_to_dict(c) for c in ctrl.parts]}
    raise TypeError(f"cannot serialise {type(ctrl).__name__}")


def controller_from_dict(data: dict | None):
    """Inverse of :func:`controller_to_dict`."""
    from powersys import CPSS

    if data is None:
        return None
    kind = data["type"]
    if kind in ("LeadLag", "CPSS"):
        return (CPSS if kind == "CPSS" else LeadLag).from_dict(data)
    if kind == "ANFISController":
        return ANFISController.from_dict(data)
    if kind == "Parallel":
        return Parallel(*(controller_from_dict(p) for p in data["parts"]),
                        limits=data.get("limits"))
    raise ValueError(f"unknown controller type {kind!r}")


def _clean(obj):
    if isinstance(obj, float):
        return None if not math.isfinite(obj) else obj
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    return obj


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


def table2_markdown(eigen: dict, cases: list[str]) -> str:
    lines = ["| controller | case | EM mode | ζ | f [Hz] | least-damped other oscillatory mode "
             "| max real part |", "|---|---|---|---|---|---|---|"]
    for name in CONTROLLERS:
        for case in cases:
            e = eigen[name][case]
            em = e["em"]
            others = [(z, re, im) for (re, im), z in zip(e["eigenvalues"], e["zeta"], strict=True)
                      if im > 1e-6 and not (abs(re - em["real"]) < 1e-9
                                            and abs(im - em["imag"]) < 1e-9)]
            other = min(others, default=None)
            other_s = "—" if other is None else f"{_eig_str(other[1], other[2])} (ζ {other[0]:.3f})"
            max_re = max(re for re, _ in e["eigenvalues"])
            lines.append(f"| {name} | {case} | {_eig_str(em['real'], em['imag'])} | "
                         f"{em['zeta']:.3f} | {em['hz']:.3f} | {other_s} | {max_re:.3f} |")
    return "\n".join(lines)


def table4_markdown(scores: dict, regimes: list[str], disturbances: list[str]) -> str:
    lines = ["| controller | regime | " + " | ".join(
        f"{d}: OS % | {d}: Ts [s] | {d}: ITAE" for d in disturbances) + " |",
        "|---|---|" + "---|" * (3 * len(disturbances))]
    for name in CONTROLLERS:
        for regime in regimes:
            cells = []
            for d in disturbances:
                e = scores[name][regime][d]
                if e["diverged"]:
                    cells += ["unstable", "—", "—"]
                else:
                    cells += [_fmt(e["overshoot_pct"], 1), _fmt(e["settling_time_s"], 2),
                              f"{e['itae']:.3g}"]
            lines.append(f"| {name} | {regime} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def table3_markdown(params: dict) -> str:
    lines = ["| parameter | paper (GA-LL) | GA-LL: GA | GA-LL: refined | "
             "ANFIS-GA-LL-TCSC: GA | ANFIS-GA-LL-TCSC: refined |", "|---|---|---|---|---|---|"]
    names = ["K", "T1", "T2", "T3", "T4", "Tw", "k_e", "k_de", "k_u"]
    for n in names:
        row = [PAPER_TABLE3.get(n), params["GA-LL"]["ga"].get(n),
               params["GA-LL"]["refined"].get(n),
               params["ANFIS-GA-LL-TCSC"]["ga"].get(n),
               params["ANFIS-GA-LL-TCSC"]["refined"].get(n)]
        lines.append(f"| {n} | " + " | ".join("—" if v is None else f"{v:.4g}" for v in row) + " |")
    lines.append(f"| objective | — | {params['GA-LL']['J_ga']:.5g} | "
                 f"{params['GA-LL']['J_refined']:.5g} | "
                 f"{params['ANFIS-GA-LL-TCSC']['J_ga']:.5g} | "
                 f"{params['ANFIS-GA-LL-TCSC']['J_refined']:.5g} |")
    return "\n".join(lines)


def paper_comparison_markdown(scores: dict, regimes: list[str]) -> str:
    lines = ["| controller | paper OS % | paper Ts [s] | ours OS % (" + ", ".join(regimes)
             + ") | ours Ts [s] (" + ", ".join(regimes) + ") |", "|---|---|---|---|---|"]
    for name, (os_p, ts_p) in PAPER_TABLE4.items():
        os_ours = ", ".join(_fmt(scores[name][r]["pm_step"]["overshoot_pct"], 1) for r in regimes)
        ts_ours = ", ".join(_fmt(scores[name][r]["pm_step"]["settling_time_s"], 2)
                            for r in regimes)
        lines.append(f"| {name} | {os_p} | {ts_p} | {os_ours} | {ts_ours} |")
    return "\n".join(lines)


def summary(scores: dict, eigen: dict, params: dict, meta: dict) -> dict:
    """``results/summary.json``: every controller x regime x disturbance with the EM mode."""
    out = {"meta": meta, "controllers": {}, "parameters": params}
    for name in CONTROLLERS:
        out["controllers"][name] = {}
        for case, e in eigen[name].items():
            em = {"em_real": e["em"]["real"], "em_imag": e["em"]["imag"],
                  "em_zeta": e["em"]["zeta"], "em_hz": e["em"]["hz"]}
            entry = {"eigen": em}
            for d, s in scores.get(name, {}).get(case, {}).items():
                entry[d] = {"overshoot_pct": s["overshoot_pct"],
                            "settling_time_s": s["settling_time_s"], "itae": s["itae"],
                            "diverged": s["diverged"], "signal": s["signal"], **em}
            out["controllers"][name][case] = entry
    return out


def markdown_report(*, meta: dict, eigen: dict, scores: dict, params: dict, sweep: dict,
                    regimes: list[str], disturbances: list[str], figures: dict[str, str],
                    rules: list[str]) -> str:
    cases = regimes + ["no farm"]
    worst = "\n".join(f"| {n} | {sweep[n]['worst_zeta']:.3f} |" for n in CONTROLLERS if n in sweep)
    figs = "\n".join(f"![{k}]({v})" for k, v in figures.items())
    return f"""# Reproduction of "Parallel ANFIS-GA Lead-Lag Controller ..." (generated)

Generated by `python3 -m experiments.reproduce{' --quick' if meta['config']['quick'] else ''}`
at git revision `{meta['git_revision']}`, seed {meta['config']['seed']}, in
{meta['total_seconds']:.0f} s. Study case: `powersys.StudyCase()` (shared/design/model.md §3),
P = {meta['config']['P']} pu, V_t = {meta['config']['Vt']} pu. {'**Quick mode: tiny budgets, '
'numbers are a smoke test only.**' if meta['config']['quick'] else ''}

## Table 2 — closed-loop eigenvalues (electromechanical mode)

{table2_markdown(eigen, cases)}

Full eigenvalue lists with ζ and Hz: `table2_eigenvalues.json`; modal tables with participation
factors: `modal_tables.txt`.

## Table 3 — optimised parameters (GA, then gradient refinement)

{table3_markdown(params)}

GA-LL: `K, T1, T3` tuned on the eigenvalue objective (T2 = T4 = 0.1 s, Tw = 12 s fixed as in the
paper's text). ANFIS-GA-LL-TCSC: 9 variables on the ITAE objective (P_m step and fault, three
regimes), seeded with the GA-LL.

## Table 4 — time-domain performance

Signals: P_m step — overshoot and 2 % settling time of Δδ (band: 2 % of the step);
fault and gust — back-swing of Δω in % of its first peak and 2 % settling time of Δω (band: 2 %
of the peak); ITAE = ∫ t |Δω| dt over {meta['config']['t_end']:g} s.

{table4_markdown(scores, regimes, disturbances)}

### Beside the paper's Table 4 (P_m step)

{paper_comparison_markdown(scores, regimes)}

## Robustness (beyond the paper): worst EM-mode ζ over P × wind speed

| controller | worst ζ |
|---|---|
{worst}

## Figures

{figs}

## ANFIS rules of the parallel controller (first 5 of {len(rules)})

```
{chr(10).join(rules[:5])}
```
"""
