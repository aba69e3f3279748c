"""Figures of the study (pure functions returning matplotlib Figures; the caller saves them)."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from powersys import plot_s_plane
from powersys.tracking import plot_root_locus

from .config import CONTROLLERS

__all__ = ["response_figure", "s_plane_figure", "root_locus_figure", "ga_convergence_figure",
           "robustness_figure", "refinement_figure", "training_figure", "swing_sweep_figure"]

_STYLE = {"none": ("0.6", ":"), "CPSS": ("tab:blue", "-"), "ANFIS-PSS": ("tab:orange", "-"),
          "GA-LL": ("tab:green", "-"), "ANFIS-GA-LL-TCSC": ("tab:red", "-")}


#: the time window of the response figures [s]: the disturbance at 1 s and its first swings
RESPONSE_WINDOW_S = (0.8, 4.0)
#: the rows under a response figure's signal: (trace key, axis label)
_ACTUATOR_ROWS = (("u", "u_pss / u_tcsc [pu]"), ("efd", "E_fd [pu]"))


def response_figure(traces: dict, regimes: list[str], disturbance: str, signal: str,
                    ylabel: str, title: str, skip=("none",),
                    window: tuple[float, float] = RESPONSE_WINDOW_S) -> Figure:
    """One column per regime, one line per controller (the paper's figures 8-9), zoomed on
    ``window``: the signal on top, under it the controller's output (``u_pss`` for the PSSs,
    ``u_tcsc`` for the TCSC controllers) and the field voltage E_fd."""
    rows = ((signal, ylabel), *_ACTUATOR_ROWS)
    fig = Figure(figsize=(4.2 * len(regimes), 2.4 * len(rows) + 0.6), layout="constrained")
    axes = fig.subplots(len(rows), len(regimes), sharex=True, sharey="row", squeeze=False)
    for i, regime in enumerate(regimes):
        for r, (key, label) in enumerate(rows):
            ax = axes[r, i]
            for name in CONTROLLERS:
                if name in skip or name not in traces or key not in traces[name]:
                    continue
                tr = traces[name]
                j = tr["disturbances"].index(disturbance)
                keep = (tr["t"] >= window[0]) & (tr["t"] <= window[1])
                color, ls = _STYLE[name]
                ax.plot(tr["t"][keep], tr[key][i, j][keep], color=color, ls=ls, lw=1.3,
                        label=name)
            ax.grid(alpha=0.3)
            if i == 0:
                ax.set_ylabel(label)
        axes[0, i].set_title(f"{regime}")
        axes[-1, i].set_xlabel("t [s]")
        axes[-1, i].set_xlim(*window)
    axes[0, -1].legend(fontsize=8)
    fig.suptitle(title)
    return fig


def s_plane_figure(eigen: dict, case: str, max_freq_hz: float = 5.0) -> Figure:
    """Closed-loop eigenvalues of every controller at one case up to ``max_freq_hz``, with
    ζ = 0.1 / 0.3 rays; the real axis spans every mode of that frequency range."""
    sets = {name: np.array([complex(re, im) for re, im in eigen[name][case]["eigenvalues"]])
            for name in CONTROLLERS if name in eigen}
    shown = [z[np.abs(z.imag) <= 2 * np.pi * max_freq_hz] for z in sets.values()]
    re_min = min(float(z.real.min()) for z in shown if z.size)
    return plot_s_plane(sets, title=f"Closed-loop eigenvalues ({case}, up to {max_freq_hz:g} Hz)",
                        max_freq_hz=max_freq_hz, xlim=(1.05 * re_min - 1.0, 2.0))


def root_locus_figure(loci: dict, regime: str) -> Figure:
    """Root loci in the loop gain α (closed loop α = 1 back to the open loop α = 0) of every mode
    with a rotor (δ + ω) participation of at least 0.1 (``loci``: name -> ``(ModeTrack,
    labels)`` from :func:`experiments.evaluate.rotor_mode_loci`), one panel per controller,
    ζ = 0.1 / 0.3 rays labelled."""
    fig = Figure(figsize=(5.6 * len(loci), 4.6), layout="constrained")
    axes = fig.subplots(1, len(loci), squeeze=False)[0]
    for ax, (name, (track, labels)) in zip(axes, loci.items(), strict=True):
        plot_root_locus(track, labels=labels, ax=ax,
                        title=f"{name} ({regime}): modes with rotor share ≥ 0.1")
    return fig


def ga_convergence_figure(histories: dict[str, dict]) -> Figure:
    """Best and mean fitness per generation of each GA run."""
    fig = Figure(figsize=(4.5 * len(histories), 3.4), layout="constrained")
    axes = fig.subplots(1, len(histories), squeeze=False)[0]
    for ax, (label, hist) in zip(axes, histories.items(), strict=True):
        best = np.asarray(hist["best"], dtype=float)
        mean = np.asarray([np.nan if m is None else m for m in hist["mean"]], dtype=float)
        gens = np.arange(len(best))
        ax.plot(gens, mean, label="population mean", color="tab:blue", alpha=0.5, lw=1.0,
                ls="--")
        ax.plot(gens, best, label="best", color="tab:red", lw=2.2, marker="o", markersize=2.5,
                zorder=3)
        ax.annotate(f"{best[-1]:.4g}", (gens[-1], best[-1]), textcoords="offset points",
                    xytext=(-4, 6), ha="right", fontsize=8, color="tab:red")
        if np.all(best > 0) and np.all(mean[np.isfinite(mean)] > 0):
            ax.set_yscale("log")
        ax.set_xlabel("generation")
        ax.set_ylabel("objective")
        ax.set_title(label)
        ax.grid(alpha=0.3)
        ax.legend()
    return fig


_SWEEP_PANELS = (("swing_zeta", "ζ of the tracked swing mode"),
                 ("zeta_min_em", "ζ_min over the EM band 0.1-2 Hz"))


def robustness_figure(sweep: dict, names=CONTROLLERS) -> Figure:
    """Heat maps over loading x wind speed, per controller (``names`` that ``sweep`` has): the
    tracked swing mode's ζ (top) and ζ_min over the electromechanical band (bottom), on one
    0-1 colour scale (negative damping below its end), the worst point of each map marked."""
    names = [n for n in names if n in sweep]
    fig = Figure(figsize=(3.3 * len(names), 6.0), layout="constrained")
    axes = fig.subplots(len(_SWEEP_PANELS), len(names), squeeze=False)
    P, v = np.asarray(sweep["P"]), np.asarray(sweep["wind"])
    for row, (key, what) in zip(axes, _SWEEP_PANELS, strict=True):
        im = None
        for ax, name in zip(row, names, strict=True):
            z = np.asarray(sweep[name][key], dtype=float)
            im = ax.imshow(z, origin="lower", aspect="auto", cmap="RdYlGn", vmin=0.0,
                           vmax=1.0, extent=(v[0], v[-1], P[0], P[-1]))
            k, m = np.unravel_index(np.nanargmin(z), z.shape)
            ax.plot(v[m], P[k], marker="x", color="k", markersize=9, mew=2, clip_on=False)
            ax.set_title(f"{name}\nworst {np.nanmin(z):.3f} at {P[k]:g} pu, {v[m]:g} m/s",
                         fontsize=9)
            ax.set_xlabel("wind speed [m/s]")
        row[0].set_ylabel("P [pu]")
        fig.colorbar(im, ax=list(row), label=what, extend="min")
    return fig


def refinement_figure(study: dict) -> Figure:
    """Distance of the best objective to the best value any run found, against cost (objective
    evaluations), log scale, one panel per objective: the GA alone and the shorter GA + gradient
    refinement, every seed (``refinement.json``)."""
    objectives = study["objectives"]
    fig = Figure(figsize=(4.8 * len(objectives), 3.6), layout="constrained")
    axes = fig.subplots(1, len(objectives), squeeze=False)[0]
    for ax, (label, entry) in zip(axes, objectives.items(), strict=True):
        runs = [run[key] for run in entry["seeds"] for key in ("ga_alone", "ga_refine")]
        best = min(min(r["curve"]["best"]) for r in runs)
        floor = 1e-7 * max(abs(best), 1e-12)  # so that the best run shows on a log scale
        for k, run in enumerate(entry["seeds"]):
            for key, color in (("ga_alone", "tab:blue"), ("ga_refine", "tab:red")):
                curve = run[key]["curve"]
                gap = np.asarray(curve["best"], dtype=float) - best + floor
                ax.plot(curve["cost"], gap, color=color, lw=1.0, alpha=0.8,
                        label=(("GA alone" if key == "ga_alone" else "shorter GA + refinement")
                               if k == 0 else None))
        ax.set_yscale("log")
        ax.set_xlabel("cost [objective evaluations]")
        ax.set_ylabel("best objective - best of all runs")
        ax.set_title(f"{label}\n({entry['method']})", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    return fig


def training_figure(trainings: dict[str, dict]) -> Figure:
    """End-to-end training: loss on the training and the validation scenarios per step."""
    fig = Figure(figsize=(4.5 * len(trainings), 3.4), layout="constrained")
    axes = fig.subplots(1, len(trainings), squeeze=False)[0]
    for ax, (label, t) in zip(axes, trainings.items(), strict=True):
        # the training loss of step k is evaluated before its update: at the parameters of k - 1
        ax.plot(np.arange(len(t["train_loss"])), t["train_loss"], color="tab:blue",
                marker=".", label="training scenarios")
        ax.plot(t["val_steps"], t["val_loss"], color="tab:red", marker="o",
                label="validation (unseen)")
        ax.axvline(t["best_step"], color="0.5", ls=":", lw=1, label="kept")
        ax.set_xlabel("Adam steps taken")
        ax.set_ylabel("ITAE / starting ITAE")
        ax.set_title(label)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    return fig


def swing_sweep_figure(sweep: dict, names) -> Figure:
    """ζ of the swing mode over the wind sweep per controller (``names`` that ``sweep`` has):
    followed across the operating points (solid) and picked by the loop-gain continuation at
    each point alone (dotted), the points where the two disagree marked."""
    names = [n for n in names if n in sweep]
    fig = Figure(figsize=(7.5, 4.5), layout="constrained")
    ax = fig.subplots()
    v = np.asarray(sweep["wind"])
    for k, name in enumerate(names):
        color = f"C{k}"
        e = sweep[name]
        ax.plot(v, e["zeta"], color=color, lw=1.6, label=name)
        ax.plot(v, e["gain_zeta"], color=color, lw=1.0, ls=":")
        sw = np.asarray(e["branch_switch"], dtype=bool)
        if sw.any():
            ax.plot(v[sw], np.asarray(e["gain_zeta"])[sw], "x", color=color, ms=5)
    ax.axvline(sweep["anchor_m_s"], color="0.7", lw=0.8)
    ax.set_xlabel("wind speed [m/s]")
    ax.set_ylabel("ζ of the swing mode")
    ax.set_title("Swing mode across the wind sweep (solid: followed across the points; "
                 "dotted, x: per-point pick where it differs)", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return fig
