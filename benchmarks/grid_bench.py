"""Speed of the network-general model (``powersys.grid``) against the SMIB code and ANDES.

Two measurements, CPU time of this process on one torch thread, interleaved rounds, median:

1. **The study SMIB, general vs SMIB code**: ``simulate_system`` of
   ``GridModel(cases.study_smib())`` against ``powersys.simulate`` of the SMIB ``ClosedLoop``,
   the same equations (``tests/test_grid.py`` checks them equal), ``--batch`` operating points
   (default 162, the GA's population), a +5 % torque step, ``--t-smib`` seconds at 5 ms; and the
   general model of the study SMIB with its type-3 farm (``cases.study_smib(StudyCase())``,
   its network solved by Newton iterations), the same run.
2. **Kundur's two-area system** (EXST1 exciters): ``--batch`` operating points (the loads
   scaled 0.95-1.05), Kundur's fault (bus 8, 100 ms, one 7-8 circuit tripped) at 1 ms for
   ``--t-two-area`` seconds, reported per simulated second; and, with ``--andes``, ANDES's TDS
   of the same case (one system, 10 s at 1 ms, from ``benchmarks/andes_xcheck.py``'s runner in
   its own venv: wall and CPU time of the runner's TDS); with ``--compile`` also both SMIB
   runs, the farm's and the two-area run with ``compile=True`` (after their compilation, whose
   first call's CPU time is recorded too: a cold compile only with an empty inductor cache).

Usage::

    python3 benchmarks/grid_bench.py                 # both, no ANDES
    python3 benchmarks/grid_bench.py --andes         # with ANDES's TDS timing
    python3 benchmarks/grid_bench.py --compile       # with both simulators compiled
    python3 benchmarks/grid_bench.py --batch 16 --rounds 1

Prints a Markdown table and writes ``benchmarks/results/grid_bench.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import statistics
import sys
import tempfile
import time

import torch

import powersys as ps
from powersys.cases import study_smib, two_area
from powersys.transient import BranchTrip, BusFault, TorqueStep

HERE = pathlib.Path(__file__).resolve().parent
RESULTS = HERE / "results" / "grid_bench.json"


def _cpu(fn) -> float:
    t = time.process_time()
    fn()
    return time.process_time() - t


def smib_pair(batch: int, t_end: float):
    """The two SMIB runs as zero-argument callables."""
    case = ps.StudyCase().without_wind()
    P = torch.linspace(0.7, 1.0, batch, dtype=torch.float64)
    loop = ps.ClosedLoop(ps.operating_point(case, P=P, Vt=1.0))
    model = ps.GridModel(study_smib(case))
    op = model.operating_point(model.power_flow(P_gen=P[:, None]))
    dist = ps.Disturbance(pm_step=0.045, pm_time=0.1)

    def smib():
        ps.simulate(loop, dist, t_end=t_end, dt=0.005)

    def general():
        ps.simulate_system(op, [TorqueStep("G1", 0.1, 0.045)], t_end=t_end, dt=0.005)

    def smib_compiled():
        ps.simulate(loop, dist, t_end=t_end, dt=0.005, compile=True)

    def general_compiled():
        ps.simulate_system(op, [TorqueStep("G1", 0.1, 0.045)], t_end=t_end, dt=0.005,
                           compile=True)

    return smib, general, smib_compiled, general_compiled


def smib_farm_run(batch: int, t_end: float, compile: bool = False):
    """The general model of the study SMIB with its farm, as a zero-argument callable."""
    P = torch.linspace(0.7, 1.0, batch, dtype=torch.float64)
    model = ps.GridModel(study_smib(ps.StudyCase()))
    op = model.operating_point(model.power_flow(P_gen=P[:, None]))

    def run():
        ps.simulate_system(op, [TorqueStep("G1", 0.1, 0.045)], t_end=t_end, dt=0.005,
                           compile=compile)

    return run


def two_area_run(batch: int, t_end: float, compile: bool = False):
    """Kundur's fault on ``batch`` two-area systems, as a zero-argument callable."""
    system = two_area(exciter="exst1")
    model = ps.GridModel(system)
    scale = torch.linspace(0.95, 1.05, batch, dtype=torch.float64)[:, None].expand(batch, 2)
    op = model.operating_point(model.power_flow(load_scale=scale))
    events = [BusFault("8", 0.1, 0.2), BranchTrip("L7-8a", 0.2)]

    def run():
        ps.simulate_system(op, events, t_end=t_end, dt=0.001, record_every=10, compile=compile)

    return run


def andes_tds_time() -> dict:
    """ANDES's TDS of the two-area case (EXST1), 10 s at 1 ms: wall and CPU time."""
    sys.path.insert(0, str(HERE))
    import andes_xcheck as xc

    xc.ensure_venv()
    case = two_area(exciter="exst1").to_dict()
    options = {"pflow": True, "eig": False, "tds": xc.tds_event("two_area", case, 10.0, 1e-3)}
    with tempfile.TemporaryDirectory() as tmp:
        out = pathlib.Path(tmp) / "raw.json"
        t0, c0 = time.perf_counter(), os.times()
        xc.run_andes(case, options, out)
        c1 = os.times()
        wall = time.perf_counter() - t0
    cpu = (c1.children_user - c0.children_user) + (c1.children_system - c0.children_system)
    return {"wall_s": wall, "cpu_s": cpu, "note": "whole runner process: import, setup, "
            "power flow and 10 s TDS of one system"}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--batch", type=int, default=162)
    ap.add_argument("--t-smib", type=float, default=1.0)
    ap.add_argument("--t-two-area", type=float, default=0.5)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--andes", action="store_true")
    ap.add_argument("--compile", action="store_true", help="also time compile=True of both")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    smib, general, smib_c, general_c = smib_pair(args.batch, args.t_smib)
    farm = smib_farm_run(args.batch, args.t_smib)
    two = two_area_run(args.batch, args.t_two_area)
    farm_c = smib_farm_run(args.batch, args.t_smib, compile=True)
    two_c = two_area_run(args.batch, args.t_two_area, compile=True)
    smib(), general(), farm(), two()  # warm-up
    first = {}
    if args.compile:  # the compilations
        first = {name: _cpu(fn) for name, fn in
                 [("smib", smib_c), ("general", general_c), ("smib_farm", farm_c),
                  ("two_area", two_c)]}
    t_smib, t_gen, t_farm, t_two, t_smib_c, t_gen_c, t_farm_c, t_two_c = ([] for _ in range(8))
    for _ in range(args.rounds):
        t_smib.append(_cpu(smib))
        t_gen.append(_cpu(general))
        t_farm.append(_cpu(farm))
        t_two.append(_cpu(two))
        if args.compile:
            t_smib_c.append(_cpu(smib_c))
            t_gen_c.append(_cpu(general_c))
            t_farm_c.append(_cpu(farm_c))
            t_two_c.append(_cpu(two_c))
    ratios = [g / s for g, s in zip(t_gen, t_smib, strict=True)]
    out = {
        "date": time.strftime("%Y-%m-%d"), "torch": torch.__version__, "threads": 1,
        "batch": args.batch, "rounds": args.rounds,
        "smib": {"t_end_s": args.t_smib, "dt_s": 0.005, "smib_code_cpu_s": t_smib,
                 "general_cpu_s": t_gen, "general_over_smib": ratios,
                 "median_ratio": statistics.median(ratios)},
        "smib_farm": {"t_end_s": args.t_smib, "dt_s": 0.005, "general_cpu_s": t_farm},
        "two_area": {"t_end_s": args.t_two_area, "dt_s": 0.001, "cpu_s": t_two,
                     "cpu_s_per_simulated_s": statistics.median(t_two) / args.t_two_area},
    }
    if args.compile:
        ratios_c = [g / s for g, s in zip(t_gen_c, t_smib_c, strict=True)]
        out["smib_compiled"] = {"smib_code_cpu_s": t_smib_c, "general_cpu_s": t_gen_c,
                                "general_over_smib": ratios_c,
                                "median_ratio": statistics.median(ratios_c),
                                "general_compiled_over_smib_eager": statistics.median(
                                    t_gen_c) / statistics.median(t_smib)}
        out["smib_farm_compiled"] = {"general_cpu_s": t_farm_c}
        out["two_area_compiled"] = {"cpu_s": t_two_c, "cpu_s_per_simulated_s": statistics.median(
            t_two_c) / args.t_two_area}
        out["first_compiled_call_cpu_s"] = first
    if args.andes:
        out["andes_two_area_10s"] = andes_tds_time()
    rows = [
        "| measurement | CPU time |", "|---|---|",
        f"| SMIB, SMIB code, {args.batch} x {args.t_smib:g} s at 5 ms | "
        f"{statistics.median(t_smib):.3f} s |",
        f"| SMIB, general code, same | {statistics.median(t_gen):.3f} s "
        f"(ratio {out['smib']['median_ratio']:.1f}, range {min(ratios):.1f}-{max(ratios):.1f}) |",
        f"| SMIB with its type-3 farm, general code, same | {statistics.median(t_farm):.3f} s |",
        f"| two-area (EXST1), {args.batch} systems, per simulated second at 1 ms | "
        f"{out['two_area']['cpu_s_per_simulated_s']:.1f} s |",
    ]
    if args.compile:
        c = out["smib_compiled"]
        rows.append(f"| SMIB compiled (compile=True), SMIB code / general code | "
                    f"{statistics.median(t_smib_c):.3f} s / {statistics.median(t_gen_c):.3f} s "
                    f"(ratio {c['median_ratio']:.1f}) |")
        rows.append(f"| SMIB with its farm compiled, general code | "
                    f"{statistics.median(t_farm_c):.3f} s |")
        rows.append(f"| two-area compiled, per simulated second at 1 ms | "
                    f"{out['two_area_compiled']['cpu_s_per_simulated_s']:.2f} s |")
        rows.append("| first compiled call (compilation + run; this process only, not the "
                    "compiler's workers): SMIB code / general / farm / two-area | "
                    + " / ".join(f"{v:.0f} s" for v in first.values()) + " |")
    if args.andes:
        a = out["andes_two_area_10s"]
        rows.append(f"| ANDES TDS, two-area, 1 system x 10 s at 1 ms | {a['cpu_s']:.1f} s CPU, "
                    f"{a['wall_s']:.1f} s wall |")
    print("\n".join(rows))
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {RESULTS}")
    return out


if __name__ == "__main__":
    main()
