"""Accuracy check of ``powersys.network.solve`` over random states in every regime.

Draws random rotor angles, EMFs, TCSC reactances, farm powers ``P in [0, 0.45]``,
``Q in [-0.3, 0.3]`` and bus-m susceptances (half small, ``[-0.5, 0.5]``, i.e. shunt capacitors
and light loads; half faults, ``10^[-1, 3.3]``), solves the network from a cold start with
several iteration counts and reports the worst residual of the independent KCL at bus m (NumPy,
complex phasors, the injection law of ``powersys.network.injection_current``) and the solver's own
convergence measure.

Usage::

    python3 benchmarks/network_check.py            # 200 000 states
    python3 benchmarks/network_check.py --n 20000

Prints a Markdown table and writes ``benchmarks/results/network_check.json``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from powersys import network

RESULTS = Path(__file__).resolve().parent / "results" / "network_check.json"
GEOMETRY = dict(Xq=1.76, Xd_p=0.3, XT=0.15, XL=0.5)
VB = 0.995


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=200_000, help="number of random states")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    g = torch.Generator().manual_seed(args.seed)

    def draw(lo, hi):
        return lo + (hi - lo) * torch.rand(args.n, generator=g, dtype=torch.float64)

    delta, Eq_p, X = draw(-0.5, 1.5), draw(0.7, 1.4), draw(0.0, 0.3)
    P, Q = draw(0.0, 0.45), draw(-0.3, 0.3)
    fault = torch.rand(args.n, generator=g) < 0.5
    b = torch.where(fault, 10.0 ** draw(-1.0, 3.3), draw(-0.5, 0.5))
    Vb_dq = VB * (np.sin(delta.numpy()) + 1j * np.cos(delta.numpy()))
    rows = []
    for iterations in (2, 3, 4, 6, 12):
        s = network.solve(delta, Eq_p, X, P, Q, b, Vb=VB, iterations=iterations, **GEOMETRY)
        Vm = s.Vmd.numpy() + 1j * s.Vmq.numpy()
        I = s.Id.numpy() + 1j * s.Iq.numpy()
        I_inj = network.injection_current(s.Vmd, s.Vmq, P, Q, b)
        I_inj = I_inj[0].numpy() + 1j * I_inj[1].numpy()
        kcl = np.abs(I + I_inj - (Vm - Vb_dq) / (1j * (GEOMETRY["XL"] - X.numpy())))
        low = np.abs(Vm) < network.V_LOW
        rows.append({"iterations": iterations, "max_kcl": float(kcl.max()),
                     "max_kcl_faults": float(kcl[fault.numpy()].max()),
                     "n_above_1e-9": int((kcl > 1e-9).sum()),
                     "max_residual": float(s.residual.max()),
                     "share_low_voltage": float(low.mean()),
                     "non_finite": int((~np.isfinite(kcl)).sum())})
    res = {"n": args.n, "seed": args.seed, "rows": rows}
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(res, indent=2))
    print(f"\n### network_check ({args.n} random states, cold start)\n")
    print("| iterations | max KCL residual | in faults | states > 1e-9 | max last step | "
          "share below V_LOW | non-finite |\n|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['iterations']} | {r['max_kcl']:.1e} | {r['max_kcl_faults']:.1e} | "
              f"{r['n_above_1e-9']} | {r['max_residual']:.1e} | {r['share_low_voltage']:.2f} | "
              f"{r['non_finite']} |")
    print(f"\nwritten {RESULTS}")
    return res


if __name__ == "__main__":
    main()
