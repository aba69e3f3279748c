"""The study's controllers in turbulent wind: a Monte Carlo over seeds (issue 21).

``python3 -m experiments.turbulence [--quick] [--out results]`` (also the last step of
``python3 -m experiments.reproduce``) runs each main controller of ``<out>/controllers.json`` at
the study's three regimes (P = 0.9 pu, mean wind 8 / 12 / 18 m/s) under IEC 61400-1 normal
turbulence of class B (:class:`powersys.turbulence.Turbulence`: Kaimal spectrum, hub height
90 m, σ = I_ref (0.75 V + 5.6)), the same seeds for every controller (common random numbers), one
batched simulation per controller and regime. The metrics of each run are taken after the
first ``skip`` seconds (the start of a record is not stationary) and reduced over the seeds to a
median and a 5-95 % band (:func:`powersys.turbulence.monte_carlo_summary`); a run that loses
synchronism counts as missing and is counted. Writes ``turbulence.json``, ``turbulence.md`` and
``fig_turbulence.png`` under ``--out``.
"""

from __future__ import annotations

import argparse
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

from powersys import ClosedLoop, StudyCase, operating_point, simulate  # noqa: E402
from powersys.turbulence import Turbulence, monte_carlo_summary  # noqa: E402

from .report import load_controllers, write_json  # noqa: E402

logger = logging.getLogger(__name__)

#: the study's main controllers (the paper's four and the baselines that matter)
CONTROLLERS = ("CPSS", "CPSS (Kundur)", "ANFIS-PSS", "GA-LL", "GA-LL (robust)",
               "ANFIS-GA-LL-TCSC")
#: metric key -> (column heading, how it is printed)
METRICS = {
    "ddelta_std_deg": ("std Δδ [deg]", "{:.3f}"),
    "ddelta_max_deg": ("max abs Δδ [deg]", "{:.2f}"),
    "domega_rms_e4": ("rms Δω [1e-4 pu]", "{:.2f}"),
    "pe_std": ("std P_e [pu]", "{:.4f}"),
    "u_max": ("max abs u [pu]", "{:.3f}"),
    "efd_max": ("max E_fd [pu]", "{:.2f}"),
}


@dataclass(frozen=True)
class TurbulenceConfig:
    """The Monte Carlo's settings (the defaults are the study's; :meth:`quick` a smoke run)."""

    seeds: int = 20  #: turbulent records per controller and regime (seeds 0 .. seeds - 1)
    t_end: float = 40.0  #: record length [s]
    skip: float = 10.0  #: start of each record left out of the metrics [s]
    dt: float = 0.01  #: RK4 step [s]
    series_dt: float = 0.05  #: step of the synthesised wind series [s] (up to 10 Hz)
    record_every: int = 2  #: metrics from every second step (0.02 s)
    turbine_class: str = "B"  #: IEC 61400-1 turbulence category (I_ref = 0.14)
    P: float = 0.9
    Vt: float = 1.0
    wind_speeds: tuple[float, ...] = (8.0, 12.0, 18.0)

    @classmethod
    def quick(cls) -> TurbulenceConfig:
        """A smoke run (seconds): three seeds of 4-s records."""
        return replace(cls(), seeds=3, t_end=4.0, skip=1.0, dt=0.02, record_every=1)


def run_metrics(loop: ClosedLoop, turbulence: Turbulence, cfg: TurbulenceConfig
                ) -> tuple[dict[str, torch.Tensor], torch.Tensor, torch.Tensor]:
    """The metrics (seeds,) of one controller at one regime, NaN where a run diverged; the
    divergence flags (seeds,); and where the wind left the farm's cut-in / cut-out range, so
    that the farm switched off during the record (seeds,)."""
    runs = turbulence.disturbances(range(cfg.seeds), duration=cfg.t_end, dt=cfg.series_dt)
    with torch.no_grad():
        res = simulate(loop, runs, t_end=cfg.t_end, dt=cfg.dt, record_every=cfg.record_every,
                       warn_diverged=False)
    keep = res.t >= cfg.skip
    delta = torch.rad2deg(res["delta"][..., keep])
    delta0 = torch.rad2deg(loop.op.delta0).reshape(-1)[0]
    u = res.u_tcsc if loop.tcsc is not None else res.u_pss
    out = {
        "ddelta_std_deg": delta.std(-1),
        "ddelta_max_deg": (delta - delta0).abs().amax(-1),
        "domega_rms_e4": 1e4 * (res["omega"][..., keep] - 1.0).pow(2).mean(-1).sqrt(),
        "pe_std": res.Pe[..., keep].std(-1),
        "u_max": u[..., keep].abs().amax(-1),
        "efd_max": res["Efd"][..., keep].amax(-1),
    }
    lost = res.diverged.reshape(-1)
    off = (torch.zeros_like(lost) if res.wind_out_of_range is None
           else res.wind_out_of_range.reshape(-1))
    return {k: v.reshape(-1).masked_fill(lost, math.nan) for k, v in out.items()}, lost, off


def turbulence_study(controllers: dict, cfg: TurbulenceConfig, case: StudyCase | None = None
                     ) -> dict:
    """Every controller of :data:`CONTROLLERS` found in ``controllers`` (name -> ``(pss,
    tcsc)``) at every regime: ``{"config", "turbulence": {regime: {v_mean, ti, sigma,
    band_fraction}}, "results": {controller: {regime: {"diverged", "farm_off", metric:
    {"median", "q05", "q95", "n"}}}}}`` (``farm_off``: records whose wind crossed the farm's
    cut-out or cut-in speed, so that the farm switched off during them)."""
    case = StudyCase() if case is None else case
    out: dict = {"config": asdict(cfg), "turbulence": {}, "results": {}}
    for v in cfg.wind_speeds:
        turb = Turbulence.iec_ntm(v, cfg.turbine_class)
        out["turbulence"][f"{v:g} m/s"] = {
            "v_mean": v, "ti": turb.ti, "sigma_m_s": turb.sigma,
            "band_fraction_of_sigma2": turb.band_variance(cfg.t_end, cfg.series_dt)
            / turb.sigma ** 2}
    for name in CONTROLLERS:
        if name not in controllers:
            continue
        pss, tcsc = controllers[name]
        rows = {}
        for v in cfg.wind_speeds:
            start = time.monotonic()
            op = operating_point(case, P=cfg.P, Vt=cfg.Vt, wind_speed=v)
            metrics, lost, off = run_metrics(ClosedLoop(op, pss=pss, tcsc=tcsc),
                                             Turbulence.iec_ntm(v, cfg.turbine_class), cfg)
            rows[f"{v:g} m/s"] = {"diverged": int(lost.sum()), "farm_off": int(off.sum())} | {
                k: monte_carlo_summary(m).as_dict() for k, m in metrics.items()}
            logger.info("turbulence: %s at %g m/s, %d seeds (%.1f s)", name, v, cfg.seeds,
                        time.monotonic() - start)
        out["results"][name] = rows
    return out


def _band(s: dict, fmt: str) -> str:
    if s["n"] == 0 or s["median"] is None or not math.isfinite(s["median"]):
        return "—"
    return f"{fmt.format(s['median'])} [{fmt.format(s['q05'])}, {fmt.format(s['q95'])}]"


def turbulence_markdown(study: dict) -> str:
    """The table: median [5 %, 95 %] over the seeds of every metric, per controller and
    regime."""
    cfg = study["config"]
    head = [h for h, _ in METRICS.values()]
    lines = ["| controller | regime (TI) | lost | farm off | " + " | ".join(head) + " |",
             "|---|---|---|---|" + "---|" * len(head)]
    for name, rows in study["results"].items():
        for regime, r in rows.items():
            ti = study["turbulence"][regime]["ti"]
            cells = [_band(r[k], fmt) for k, (_, fmt) in METRICS.items()]
            lines.append(f"| {name} | {regime} ({ti:.3f}) | {r['diverged']} of {cfg['seeds']} | "
                         f"{r['farm_off']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot_turbulence(study: dict, path: Path) -> None:
    """Medians with 5-95 % bars of two metrics per controller and regime."""
    keys = ("ddelta_std_deg", "domega_rms_e4")
    fig, axes = plt.subplots(1, len(keys), figsize=(11, 4), constrained_layout=True)
    names = list(study["results"])
    regimes = list(study["turbulence"])
    width = 0.8 / max(1, len(names))
    for ax, key in zip(axes, keys, strict=True):
        for i, name in enumerate(names):
            med = np.array([study["results"][name][r][key]["median"] for r in regimes],
                           dtype=float)
            lo = np.array([study["results"][name][r][key]["q05"] for r in regimes], dtype=float)
            hi = np.array([study["results"][name][r][key]["q95"] for r in regimes], dtype=float)
            x = np.arange(len(regimes)) + (i - (len(names) - 1) / 2) * width
            ax.bar(x, med, width, label=name)
            ax.errorbar(x, med, yerr=[med - lo, hi - med], fmt="none", ecolor="k", capsize=2,
                        linewidth=0.8)
        ax.set_xticks(np.arange(len(regimes)), regimes)
        ax.set_ylabel(METRICS[key][0])
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"IEC 61400-1 class {study['config']['turbine_class']} turbulence: median and "
                 f"5-95 % over {study['config']['seeds']} seeds")
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write(study: dict, out: Path) -> list[Path]:
    """``turbulence.json``, ``turbulence.md`` and ``fig_turbulence.png`` under ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    cfg = study["config"]
    text = (f"# Turbulent wind (Monte Carlo over {cfg['seeds']} seeds)\n\n"
            f"IEC 61400-1 class {cfg['turbine_class']} normal turbulence (Kaimal, hub 90 m), "
            f"{cfg['t_end']:g}-s records at {cfg['dt']:g} s, metrics after the first "
            f"{cfg['skip']:g} s; the same seeds for every controller. Cells: median [5 %, 95 %]; "
            "\"lost\": runs that lost synchronism (left out of the cells); \"farm off\": runs "
            "whose wind crossed the farm's cut-out (or cut-in) speed, so that the farm switched "
            "off during the record (they stay in the cells).\n\n"
            + turbulence_markdown(study) + "\n")
    paths = [out / "turbulence.json", out / "turbulence.md", out / "fig_turbulence.png"]
    write_json(paths[0], study)
    paths[1].write_text(text)
    plot_turbulence(study, paths[2])
    return paths


def run(controllers: dict, out: Path, quick: bool = False) -> list[Path]:
    """The Monte Carlo of ``controllers`` (name -> ``(pss, tcsc)``) written under ``out``."""
    cfg = TurbulenceConfig.quick() if quick else TurbulenceConfig()
    return write(turbulence_study(controllers, cfg), out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("results"),
                    help="folder with the study's controllers.json; the files go there")
    ap.add_argument("--quick", action="store_true", help="a smoke run (seconds)")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="[%(asctime)s] %(message)s", datefmt="%H:%M:%S")
    torch.set_num_threads(1)
    loaded = load_controllers(args.out / "controllers.json")
    controllers = {name: (c["pss"], c["tcsc"]) for name, c in loaded.items()}
    paths = run(controllers, args.out, quick=args.quick)
    print("the turbulence Monte Carlo: " + ", ".join(str(p) for p in paths))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
