"""The study's main designs over seeds: the spread of the held-out ranking (issue 21).

``python3 -m experiments.seeds [--seeds 5] [--quick] [--out results]`` re-runs the study's
design pipeline (:func:`experiments.design.design_all`: the GA-tuned CPSS, GA-LL and robust
GA-LL, the ANFIS-PSS and the parallel controller trained end to end, with the study's settings)
for seeds ``0 .. n-1`` and scores each seed's main controllers on the held-out test family
(:func:`experiments.heldout.heldout_runs`, its four disturbances at the three regimes, without
the CCT search). The textbook Kundur CPSS has no random choice and is the same design in every
seed. Seed 0 is the study's own design, so its ranks are those of ``heldout.json``. Writes
``seeds.json`` and ``seeds.md`` under ``--out``: per seed the held-out mean ranks, each
design's ITAE per cell and its ζ_min over the oscillatory modes at the three regimes; over the
seeds each controller's mean rank (min / median / max) and how often it ranked first.

Not part of the main job (about 4 minutes per seed on a 2-core machine); run it after it.
"""

from __future__ import annotations

import argparse
import logging
import statistics
import time
from dataclasses import asdict, replace
from pathlib import Path

import torch

from powersys import linearize

from .config import MAIN_FARM, StudyConfig, farm_case
from .design import _zeta_min, design_all, study_operating_points
from .heldout import SCENARIOS, HeldOutConfig, heldout_runs, mean_ranks
from .report import write_json
from .turbulence import CONTROLLERS

logger = logging.getLogger(__name__)


def seed_designs(cfg: StudyConfig, seed: int) -> dict:
    """The main controllers (name -> ``(pss, tcsc)``) designed with ``seed``."""
    torch.manual_seed(seed)
    scfg = replace(cfg, seed=seed)
    design = design_all(scfg, study_operating_points(scfg, farm_case(MAIN_FARM)))
    return {n: design.controllers[n] for n in CONTROLLERS if n in design.controllers}


def zeta_min(plant, controllers: dict) -> dict[str, list[float]]:
    """ζ_min over the oscillatory modes at the operating points of ``plant`` (the study's three
    regimes, open loop), per controller."""
    return {n: _zeta_min(plant, p, t).tolist() for n, (p, t) in controllers.items()}


def seed_study(cfg: StudyConfig, held: HeldOutConfig, seeds: int) -> dict:
    """Every seed's designs on the held-out family, and the spread over the seeds."""
    held = replace(held, n1_cct=False)
    regimes = [f"{v:g} m/s" for v in held.wind_speeds]
    plant = linearize(None, study_operating_points(cfg, farm_case(MAIN_FARM)).regimes)
    per_seed: dict = {}
    for seed in range(seeds):
        start = time.monotonic()
        ctrls = seed_designs(cfg, seed)
        results, _ = heldout_runs(ctrls, held)
        cells = {f"{s} @ {r}": {n: results[n][s][r]["itae"] for n in ctrls}
                 for s in SCENARIOS for r in regimes}
        per_seed[str(seed)] = {"ranks": mean_ranks(list(cells.values())), "itae": cells,
                               "zeta_min": zeta_min(plant, ctrls),
                               "lost": sum(results[n][s][r]["lost"] for n in ctrls
                                           for s in SCENARIOS for r in regimes)}
        logger.info("seeds: seed %d designed and scored (%.0f s)", seed, time.monotonic() - start)
    names = list(next(iter(per_seed.values()))["ranks"])
    spread = {}
    for n in names:
        ranks = [per_seed[s]["ranks"][n] for s in per_seed]
        zetas = [min(per_seed[s]["zeta_min"][n]) for s in per_seed]
        first = sum(per_seed[s]["ranks"][n] == min(per_seed[s]["ranks"].values())
                    for s in per_seed)  # a tie for first counts for each
        spread[n] = {"rank_min": min(ranks), "rank_median": statistics.median(ranks),
                     "rank_max": max(ranks), "first": first,
                     "zeta_min_min": min(zetas), "zeta_min_max": max(zetas)}
    return {"config": {"study": asdict(cfg), "heldout": asdict(held), "seeds": seeds},
            "per_seed": per_seed, "spread": spread}


def seeds_markdown(study: dict) -> str:
    """The spread table of :func:`seed_study`'s result."""
    n = study["config"]["seeds"]
    lines = [f"# The main designs over {n} seeds", "",
             "Each seed re-runs the study's design pipeline (the Kundur CPSS has no random "
             "choice) and scores the designs on the held-out family's 12 cells (ITAE of Δω; "
             "mean rank, 1 = best). Seed 0 is the study's design.", "",
             "| controller | mean rank: min / median / max | ranked first in | worst ζ_min over "
             "the regimes: min - max |", "|---|---|---|---|"]
    spread = study["spread"]
    for name in sorted(spread, key=lambda k: spread[k]["rank_median"]):
        e = spread[name]
        lines.append(f"| {name} | {e['rank_min']:.2f} / {e['rank_median']:.2f} / "
                     f"{e['rank_max']:.2f} | {e['first']} of {n} | "
                     f"{e['zeta_min_min']:.3f} - {e['zeta_min_max']:.3f} |")
    lines += ["", "| seed | " + " | ".join(spread) + " |", "|---|" + "---|" * len(spread)]
    for seed, row in study["per_seed"].items():
        lines.append(f"| {seed} | " + " | ".join(f"{row['ranks'][k]:.2f}" for k in spread)
                     + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=5, help="seeds 0 .. n-1 (default 5)")
    ap.add_argument("--out", type=Path, default=Path("results"), help="where the files go")
    ap.add_argument("--quick", action="store_true", help="a smoke run (the study's quick mode)")
    args = ap.parse_args(argv)
    if args.seeds < 1:
        ap.error(f"--seeds must be at least 1, got {args.seeds}")
    logging.basicConfig(level=logging.INFO, format="[%(asctime)s] %(message)s", datefmt="%H:%M:%S")
    torch.set_num_threads(1)
    cfg = StudyConfig.quick_mode() if args.quick else StudyConfig()
    held = HeldOutConfig.quick() if args.quick else HeldOutConfig()
    study = seed_study(cfg, held, args.seeds)
    args.out.mkdir(parents=True, exist_ok=True)
    paths = [write_json(args.out / "seeds.json", study), args.out / "seeds.md"]
    paths[1].write_text(seeds_markdown(study) + "\n")
    print("the seed study: " + ", ".join(str(p) for p in paths))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
