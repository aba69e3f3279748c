"""Benchmark: batched torch RK4 simulation of a GA population vs a loop of scipy solve_ivp.

Scenario (docs/benchmarks_sim.md): 54 lead-lag controllers on u_tcsc (parameters shaped
(54, 1)) x 3 operating points (P = 0.9, V_t = 1, wind at 8 / 12 / 18 m/s; op batch (3,)), i.e.
162 closed-loop systems of 12 states, simulated for 10 s after a +10 % P_m step at t = 1 s.

* torch: ``powersys.simulate`` (classical RK4, dt = 5 ms), eager and optionally compiled;
  accuracy of the step checked against dt = 2.5 ms on one system;
* baseline: a Python loop of ``scipy.integrate.solve_ivp`` (RK45, rtol 1e-6, atol 1e-8) over the
  same 162 systems with the independent NumPy right-hand side of ``benchmarks/_numpy_model.py``,
  integrated piecewise over the step; the NumPy model is cross-checked against torch;
* eigen-analysis of the 162 closed loops: plant linearised once per operating point, closed with
  the controllers' blocks (``powersys.objectives.closed_loop_matrix``) and ``torch.linalg.eigvals``
  batched, vs a Python loop of ``numpy.linalg.eigvals``.

Farm model: the torch timings use the default farm (type 3 with its grid side, 16 closed-loop
states); the NumPy port implements the legacy constant-power farm (``WindFarm(grid_side=False)``,
12 states), so the solve_ivp baseline and the NumPy cross-checks run on that case.
``--legacy-farm`` times torch on the legacy case too (the model before the grid side).

Usage::

    python benchmarks/sim_bench.py            # full run (about 5 minutes on 1 core)
    python benchmarks/sim_bench.py --quick    # 2 s horizon, 18 baseline systems (about 1 min)
    python benchmarks/sim_bench.py --compile  # also torch.compile the RK4 step (+ 2-3 min of
                                              # compile with a fresh inductor cache)
    python benchmarks/sim_bench.py --numba    # also the numba @njit anchor (off by default)

``--numba`` (docs/benchmarks_sim.md, "numba anchor"): ``benchmarks/_numba_model.py``, an
``@njit`` port of ``_numpy_model.py`` with the same fixed-step RK4 as ``simulate``, run by
``benchmarks/_numba_runner.py`` in the benchmark-only venv ``benchmarks/.venv-numba`` (created
on first use with ``python -m venv`` + ``pip install numba numpy``; gitignored, the project
does not depend on numba) for 162, 1620 and 16200 systems (``--numba-sizes``), against torch
eager (and compiled with ``--compile``) on the same legacy-farm batches, trajectories compared.

Prints a Markdown table and writes ``benchmarks/results/sim_bench.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch
from scipy.integrate import solve_ivp

# this checkout's powersys (not whichever one the environment's editable install points at) and
# the benchmark's own helpers (_numpy_model)
sys.path[:0] = [str(Path(__file__).resolve().parents[1]), str(Path(__file__).resolve().parent)]

from _numpy_model import NumpyClosedLoop  # noqa: E402

import powersys as ps  # noqa: E402
from powersys.objectives import closed_loop_matrix, leadlag_from_vector  # noqa: E402

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results" / "sim_bench.json"
NUMBA_VENV = HERE / ".venv-numba"
NUMBA_RUNNER = HERE / "_numba_runner.py"
NUMBA_MARK = "NUMBA_RESULT_JSON: "
WIND_SPEEDS = (8.0, 12.0, 18.0)
POP = 54
# GA search box of (K, T1, T3); Tw = 12 s, T2 = T4 = 0.1 s fixed (the paper's settings).
# K > 0 is the stabilising sign for the TCSC lead-lag at this operating point.
BOUNDS = np.array([[1.0, 20.0], [0.05, 0.5], [0.05, 0.5]])
DELTA_LIMIT, OMEGA_LIMIT = math.pi, 0.1  # loss-of-synchronism flags, as in powersys.simulate


def best_of(fn, repeats: int):
    """(best wall time [s], result of the last call)."""
    best, out = math.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


# ------------------------------------------------------------------------------------ setup
def build(seed: int = 0, legacy_farm: bool = False):
    # legacy_farm: the decoupled constant-power farm (WindFarm(grid_side=False)), the model the
    # independent NumPy port implements; the default farm has the type-3 grid side
    case = ps.StudyCase(wind=ps.WindFarm(grid_side=False)) if legacy_farm else ps.StudyCase()
    op = ps.operating_point(case, P=0.9, Vt=1.0, wind_speed=torch.tensor(WIND_SPEEDS))
    rng = np.random.default_rng(seed)
    genes = BOUNDS[:, 0] + (BOUNDS[:, 1] - BOUNDS[:, 0]) * rng.random((POP, 3))
    ll = leadlag_from_vector(torch.as_tensor(genes), ("K", "T1", "T3"))  # parameters (54, 1)
    loop = ps.ClosedLoop(op, tcsc=ll)
    dist = ps.standard_disturbances(t0=1.0)["pm_step"]
    return case, op, genes, ll, loop, dist


def numpy_system(case, op, ll, i: int, j: int) -> NumpyClosedLoop:
    """The NumPy model of individual i at operating point j (parameters read once, as floats)."""
    params = {}
    for n in ("K", "Tw", "T1", "T2", "T3", "T4"):
        v = getattr(ll, n).detach().reshape(-1)  # (54,) or (1,) for the fixed ones
        params[n] = float(v[i] if v.numel() > 1 else v[0])
    op_j = {"Vref": float(op.Vref[j]), "Pm": float(op.Pm[j]), "Vb": float(op.Vb[j]),
            "wind_speed": float(op.wind_speed[j])}
    return NumpyClosedLoop(case.to_dict(), op_j, params)


def run_ivp(model: NumpyClosedLoop, x0: np.ndarray, delta0: float, t_end: float, pm_step: float,
            t_step: float, t_eval: np.ndarray, method="RK45", rtol=1e-6, atol=1e-8):
    """Integrate piecewise over the P_m step; stops at loss of synchronism.

    Returns (states at t_eval (n_t, n), diverged flag); rows after a stop repeat the last state.
    """
    def lost_delta(t, x):
        return DELTA_LIMIT - abs(x[0] - delta0)

    def lost_omega(t, x):
        return OMEGA_LIMIT - abs(x[1] - 1.0)

    lost_delta.terminal = lost_omega.terminal = True
    out = np.empty((t_eval.size, x0.size))
    filled, x, diverged = 0, x0.copy(), False
    for a, b, pm in ((0.0, t_step, 0.0), (t_step, t_end, pm_step)):
        model.pm_offset = pm
        te = t_eval[(t_eval >= a - 1e-12) & (t_eval <= b + 1e-12)]
        te = te[te >= (t_eval[filled] if filled < t_eval.size else b) - 1e-12]
        sol = solve_ivp(model, (a, b), x, method=method, rtol=rtol, atol=atol, t_eval=te,
                        events=(lost_delta, lost_omega))
        k = sol.y.shape[1]
        out[filled:filled + k] = sol.y.T
        filled += k
        x = sol.y[:, -1] if k else x
        if sol.status == 1:  # a terminal event: lost synchronism
            diverged = True
            x = sol.y_events[0][0] if sol.y_events[0].size else sol.y_events[1][0]
            break
    out[filled:] = x
    return out, diverged


# ------------------------------------------------------------------------------------ parts
def bench_torch(loop, dist, t_end, dt, repeats, compile_=False, grad=False):
    """Best time of ``simulate``; ``grad=False`` is how a GA evaluates (no autograd graph),
    ``grad=True`` records the graph through the trainable lead-lag gains (gradient refinement)."""
    def run():
        with torch.set_grad_enabled(grad):
            return ps.simulate(loop, dist, t_end=t_end, dt=dt, compile=compile_,
                               warn_diverged=False)
    return best_of(run, repeats)


def accuracy_check(case, op, genes, dist, t_end):
    """One system (individual 0 at the three wind speeds) at dt = 5 ms vs dt = 2.5 ms."""
    ll1 = leadlag_from_vector(torch.as_tensor(genes[:1]), ("K", "T1", "T3"))
    loop1 = ps.ClosedLoop(op, tcsc=ll1)
    r1 = ps.simulate(loop1, dist, t_end=t_end, dt=0.005)
    r2 = ps.simulate(loop1, dist, t_end=t_end, dt=0.0025)
    r10 = ps.simulate(loop1, dist, t_end=t_end, dt=0.01)
    x1, x2 = r1.x, r2.x[..., ::2, :]
    x10, x2_10 = r10.x, r2.x[..., ::4, :]
    return {"delta_rad": float((x1[..., 0] - x2[..., 0]).abs().max()),
            "omega_pu": float((x1[..., 1] - x2[..., 1]).abs().max()),
            "delta_rad_dt10ms": float((x10[..., 0] - x2_10[..., 0]).abs().max()),
            "peak_domega_pu": float(r2.domega.abs().max())}


def cross_check(case, op, genes, ll, loop, dist, t_end):
    """NumPy model vs torch: right-hand sides at perturbed states, and trajectories."""
    rng = np.random.default_rng(1)
    x0 = loop.initial_state().expand(POP, 3, -1)
    worst_rhs, scale = 0.0, 0.0
    for i, j in ((0, 0), (7, 1), (33, 2)):
        m = numpy_system(case, op, ll, i, j)
        for _ in range(20):
            x = x0[i, j].numpy() + 1e-2 * rng.standard_normal(12) * np.r_[1, 0.1, 1, 1, 0.1,
                                                                          0.1, 0.1, 0, 0,
                                                                          0.01, 0.01, 0.01]
            xt = x0.clone()
            xt[i, j] = torch.as_tensor(x)
            with torch.no_grad():
                dx_t = loop(xt, 0.0, 0.0, 0.0, force_newton=False)[0][i, j].numpy()
            m._guess = None
            dx_n = m(0.0, x)
            worst_rhs = max(worst_rhs, float(np.abs(dx_t - dx_n).max()))
            scale = max(scale, float(np.abs(dx_t).max()))
    # trajectories of individual 0 at 12 m/s: numpy + DOP853 (tight) vs torch RK4 (dt = 5 ms)
    i, j = 0, 1
    m = numpy_system(case, op, ll, i, j)
    t_eval = np.round(np.arange(0.0, t_end + 1e-9, 0.01), 9)
    ref, div = run_ivp(m, x0[i, j].numpy(), float(op.delta0[j]), t_end,
                       0.1 * float(op.Pm[j]), 1.0, t_eval, method="DOP853", rtol=1e-10,
                       atol=1e-12)
    ll1 = leadlag_from_vector(torch.as_tensor(genes[i:i + 1]), ("K", "T1", "T3"))
    r = ps.simulate(ps.ClosedLoop(op, tcsc=ll1), dist, t_end=t_end, dt=0.005)
    xt = r.x[0, j, ::2].numpy()
    return {"rhs_max_abs_diff": worst_rhs, "rhs_scale": scale,
            "traj_delta_rad": float(np.abs(xt[:, 0] - ref[:, 0]).max()),
            "traj_omega_pu": float(np.abs(xt[:, 1] - ref[:, 1]).max()),
            "ref_diverged": bool(div)}


def bench_ivp(case, op, ll, loop, t_end, systems):
    x0 = loop.initial_state().expand(POP, 3, -1).numpy()
    t_eval = np.round(np.arange(0.0, t_end + 1e-9, 0.01), 9)
    out = {}
    calls = 0
    t0 = time.perf_counter()
    for i, j in systems:
        m = numpy_system(case, op, ll, i, j)
        out[(i, j)] = run_ivp(m, x0[i, j], float(op.delta0[j]), t_end, 0.1 * float(op.Pm[j]),
                              1.0, t_eval)
        calls += m.n_calls
    return time.perf_counter() - t0, out, calls


def bench_eigen(case, op, ll, repeats):
    def torch_all():
        plant = ps.linearize(case, op)
        A = closed_loop_matrix(plant, tcsc=ll)
        return A, torch.linalg.eigvals(A)

    t_all, (A, ev) = best_of(torch_all, repeats)
    plant = ps.linearize(case, op)
    t_lin, _ = best_of(lambda: ps.linearize(case, op), repeats)
    t_eig, _ = best_of(lambda: torch.linalg.eigvals(closed_loop_matrix(plant, tcsc=ll)), repeats)
    mats = [A[i, j].detach().numpy().copy() for i in range(A.shape[0]) for j in range(3)]
    t_np, ev_np = best_of(lambda: [np.linalg.eigvals(a) for a in mats], repeats)
    ev_t = ev.detach().reshape(-1, A.shape[-1]).numpy()
    diff = max(float(np.abs(np.sort_complex(a) - np.sort_complex(b)).max())
               for a, b in zip(ev_t, ev_np, strict=True))
    stable = ev.real.max(-1).values < 0  # (54, 3)
    n_unstable = int((~stable).sum())
    return stable, {"torch_linearize_assemble_eigvals_s": t_all, "torch_linearize_s": t_lin,
            "torch_assemble_eigvals_s": t_eig, "numpy_eigvals_loop_s": t_np,
            "speedup_eigvals": t_np / t_eig, "max_eig_diff": diff,
            "n_unstable_closed_loops": n_unstable, "matrix_shape": list(A.shape)}


def batch_scaling(op, dist, ivp_s_per_system: float, pops=(54, 540, 5400), t_end=0.5):
    """Eager cost per RK4 step as the population grows (same 3 operating points)."""
    out = []
    for pop in pops:
        genes = BOUNDS[:, 0] + (BOUNDS[:, 1] - BOUNDS[:, 0]) * np.random.default_rng(
            2).random((pop, 3))
        loop = ps.ClosedLoop(op, tcsc=leadlag_from_vector(torch.as_tensor(genes)))
        # the study's P_m step starts at 1 s, after this short horizon: step it at 0.1 s
        early = replace(dist, pm_time=0.1)
        t, _ = best_of(lambda loop=loop, early=early: ps.simulate(
            loop, early, t_end=t_end, dt=0.005, warn_diverged=False), 2)
        n = int(round(t_end / 0.005))
        per_sys_10s = t / n * 2000 / (3 * pop)  # seconds per system for the 10 s run
        out.append({"systems": 3 * pop, "ms_per_step": t / n * 1e3,
                    "us_per_system_step": t / n / (3 * pop) * 1e6,
                    "speedup_vs_ivp": ivp_s_per_system / per_sys_10s})
        print(f"batch {3 * pop}: {t / n * 1e3:.2f} ms/step", flush=True)
    return out


def profile(loop, dist):
    """Top ops of the eager simulation, and the cost of each part of one right-hand side."""
    from torch.profiler import ProfilerActivity
    from torch.profiler import profile as tprofile

    with tprofile(activities=[ProfilerActivity.CPU]) as prof:
        ps.simulate(loop, replace(dist, pm_time=0.1), t_end=0.25, dt=0.005)  # 50 steps
    rows = sorted(prof.key_averages(), key=lambda e: e.self_cpu_time_total, reverse=True)
    total = sum(e.self_cpu_time_total for e in rows)
    top = [{"op": e.key, "calls": e.count, "self_ms": e.self_cpu_time_total / 1e3,
            "share": e.self_cpu_time_total / total} for e in rows[:12]]
    # part costs on the full (54, 3) batch
    x = loop.initial_state().expand(POP, 3, -1).clone()
    with torch.no_grad():
        _, aux = loop(x)
        guess = aux["sigma"]
        sig = ps.Signals(x[..., 1] - 1.0, torch.zeros_like(x[..., 1]))
        rhs = loop.right_hand_side(wind_varies=False)
        s = x.unbind(-1)
        ll = rhs.tcsc
        parts = {
            "RightHandSide (whole rhs, as simulate calls it)": lambda: rhs(x, loop.Pm,
                                                                           sigma_guess=guess),
            "farm rates (wind.rates or wind.grid_rates)": lambda: _farm_rates(loop, rhs, s),
            "RightHandSide.solve_network (farm + 2 Newton its)": lambda: rhs.solve_network(
                s, None, None, guess),
            "prepared LeadLag": lambda: ll(x[..., loop.n_plant:], sig),
        }
        cost = {}
        for name, fn in parts.items():
            fn()
            t, _ = best_of(lambda fn=fn: [fn() for _ in range(100)], 3)
            cost[name] = t / 100 * 1e3
    return top, cost


def _farm_rates(loop, rhs, s):
    farm = loop.case.wind
    fs = s[rhs.farm_slice]
    if not farm.grid_side:
        return ps.wind.rates(farm, *fs, rhs.terms)
    currents = ps.wind.converter_currents(farm, fs[5], fs[6])
    return ps.wind.grid_rates(farm, fs, currents, s[0].new_ones(()), s[0].new_ones(()),
                              rhs.V_set, rhs.terms)


# ------------------------------------------------------------------------------------ numba
def _numba_python() -> Path:
    """The venv's python, creating ``benchmarks/.venv-numba`` (numba + numpy) if missing."""
    py = NUMBA_VENV / "bin" / "python"
    if not py.exists():
        print(f"creating {NUMBA_VENV} (numba, numpy)", flush=True)
        subprocess.run([sys.executable, "-m", "venv", str(NUMBA_VENV)], check=True)
        subprocess.run([str(py), "-m", "pip", "install", "-q", "numba", "numpy"], check=True)
    return py


def _population(pop: int):
    """Genes of a population: the study's 54 (seed 0) or, larger, seed 2 as batch_scaling."""
    rng = np.random.default_rng(0 if pop == POP else 2)
    return BOUNDS[:, 0] + (BOUNDS[:, 1] - BOUNDS[:, 0]) * rng.random((pop, 3))


def numba_anchor(sizes, t_end: float, dt: float = 0.005, compile_: bool = False,
                 repeats: int = 2) -> list[dict]:
    """numba @njit RK4 (benchmark-only venv) vs torch eager on the legacy-farm batches."""
    py = _numba_python()
    case = ps.StudyCase(wind=ps.WindFarm(grid_side=False))
    op = ps.operating_point(case, P=0.9, Vt=1.0, wind_speed=torch.tensor(WIND_SPEEDS))
    dist = ps.standard_disturbances(t0=1.0)["pm_step"]
    n_steps, rec = int(round(t_end / dt)), 2  # traces on the 10 ms grid
    out = []
    for n_sys in sizes:
        pop = n_sys // 3
        genes = _population(pop)
        ll = leadlag_from_vector(torch.as_tensor(genes), ("K", "T1", "T3"))
        loop = ps.ClosedLoop(op, tcsc=ll)
        x0 = loop.initial_state().expand(pop, 3, -1).reshape(n_sys, -1).numpy()
        lead = {}
        for n in ("K", "Tw", "T1", "T2", "T3", "T4"):
            v = getattr(ll, n).detach().reshape(-1).numpy()
            lead[n] = np.repeat(v if v.size > 1 else np.full(pop, v[0]), 3)  # (i, j) -> 3 i + j
        ops = {k: np.tile(getattr(op, k).detach().numpy(), pop)
               for k in ("Vref", "Pm", "Vb", "wind_speed", "delta0")}

        def run(loop=loop, compiled=False):
            with torch.no_grad():
                return ps.simulate(loop, dist, t_end=t_end, dt=dt, record_every=rec,
                                   compile=compiled, warn_diverged=False)
        t_torch, r = best_of(run, repeats)
        row = {"systems": n_sys, "t_end_s": t_end, "torch_eager_s": t_torch}
        if compile_:
            t0 = time.perf_counter()
            run(compiled=True)
            first = time.perf_counter() - t0
            row["torch_compiled_s"], _ = best_of(lambda: run(compiled=True), repeats)
            row["torch_compile_s"] = first - row["torch_compiled_s"]
        with tempfile.TemporaryDirectory(prefix="sim_bench_numba_") as tmp:
            data, res_npz = Path(tmp) / "work.npz", Path(tmp) / "out.npz"
            # the runner packs the parameter rows (_numba_model.pack_params) in the venv
            np.savez(data, x0=x0, case_json=json.dumps(case.to_dict()),
                     **{f"op_{k}": v for k, v in ops.items()},
                     **{f"ll_{k}": v for k, v in lead.items()}, n_steps=n_steps, dt=dt,
                     t_step=dist.pm_time, pm_frac=dist.pm_step_frac, record_every=rec)
            env = {**os.environ, "OMP_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}
            proc = subprocess.run([str(py), str(NUMBA_RUNNER), "--data", str(data), "--out",
                                   str(res_npz), "--repeats", str(max(repeats, 3))],
                                  capture_output=True, text=True, env=env)
            line = [ln for ln in proc.stdout.splitlines() if ln.startswith(NUMBA_MARK)]
            if proc.returncode or not line:
                raise RuntimeError(f"numba runner failed:\n{proc.stdout}\n{proc.stderr}")
            nb = json.loads(line[-1][len(NUMBA_MARK):])
            with np.load(res_npz) as f:
                trace, x_fin, div_nb = f["trace"], f["x_final"], f["diverged"]
        xt = r.x.reshape(n_sys, -1, r.x.shape[-1]).numpy()
        div_t = r.diverged.reshape(-1).numpy()
        both = ~div_t & ~div_nb
        row.update({
            "numba_s": nb["best_s"], "numba_compile_s": nb["compile_s"],
            "numba_us_per_system_step": nb["us_per_system_step"], "numba": nb["numba"],
            "ratio_torch_eager_over_numba": t_torch / nb["best_s"],
            "diverged_torch": int(div_t.sum()), "diverged_numba": int(div_nb.sum()),
            "divergence_flags_agree": f"{int((div_t == div_nb).sum())}/{n_sys}",
            "max_delta_diff_rad": float(np.abs(xt[both, :, 0] - trace[both, :, 0]).max()),
            "max_omega_diff_pu": float(np.abs(xt[both, :, 1] - trace[both, :, 1]).max()),
            "max_final_state_diff": float(np.abs(xt[both, -1] - x_fin[both]).max())})
        if compile_:
            row["ratio_torch_compiled_over_numba"] = row["torch_compiled_s"] / nb["best_s"]
        print(f"numba anchor {n_sys}: torch eager {t_torch:.2f} s, numba {nb['best_s']:.3f} s "
              f"(compile {nb['compile_s']:.1f} s), max |Δδ| {row['max_delta_diff_rad']:.1e} rad",
              flush=True)
        out.append(row)
    return out


# ------------------------------------------------------------------------------------ warm
WARM_MARK = "WARM_FIRST_CALL_S: "


def warm_compile_probe(legacy_farm: bool, t_end: float) -> float:
    """First ``simulate(compile=True)`` call [s] of a new process on the inductor cache this
    run has just filled (``TORCHINDUCTOR_CACHE_DIR`` is inherited): what a second session pays."""
    cmd = [sys.executable, str(Path(__file__).resolve()), "--warm-probe", "--t-end", str(t_end)]
    proc = subprocess.run(cmd + (["--legacy-farm"] if legacy_farm else []), capture_output=True,
                          text=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith(WARM_MARK)]
    if proc.returncode or not line:
        raise RuntimeError(f"warm-cache probe failed:\n{proc.stdout}\n{proc.stderr}")
    return float(line[-1][len(WARM_MARK):])


def _warm_probe(legacy_farm: bool, t_end: float) -> None:
    torch.set_num_threads(1)
    loop, dist = build(legacy_farm=legacy_farm)[4:]
    t0 = time.perf_counter()
    with torch.no_grad():
        ps.simulate(loop, dist, t_end=t_end, dt=0.005, compile=True, warn_diverged=False)
    print(f"{WARM_MARK}{time.perf_counter() - t0}", flush=True)


# ------------------------------------------------------------------------------------ main
def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="2 s horizon, 18 baseline systems")
    ap.add_argument("--compile", action="store_true", help="also time simulate(compile=True)")
    ap.add_argument("--threads", type=int, default=1, help="torch.set_num_threads (default 1)")
    ap.add_argument("--warm-cache", action="store_true",
                    help="with --compile: reuse the inductor cache (default: a fresh one, so "
                    "the reported compile time is the cold one)")
    ap.add_argument("--no-profile", action="store_true")
    ap.add_argument("--legacy-farm", action="store_true",
                    help="the decoupled constant-power farm (the model of the NumPy port)")
    ap.add_argument("--numba", action="store_true",
                    help="also the numba @njit anchor in benchmarks/.venv-numba (created if "
                    "missing)")
    ap.add_argument("--numba-sizes", default="162,1620,16200",
                    help="batch sizes of the numba anchor (multiples of 3)")
    ap.add_argument("--warm-probe", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--t-end", type=float, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.warm_probe:  # the child process of warm_compile_probe
        _warm_probe(args.legacy_farm, args.t_end)
        return {}
    fresh_cache = None
    if args.compile and not args.warm_cache:
        fresh_cache = tempfile.mkdtemp(prefix="sim_bench_inductor_")
        os.environ["TORCHINDUCTOR_CACHE_DIR"] = fresh_cache
    torch.set_num_threads(args.threads)
    t_end = 2.0 if args.quick else 10.0
    repeats = 2

    case, op, genes, ll, loop, dist = build(legacy_farm=args.legacy_farm)
    # the NumPy port (solve_ivp baseline, cross-checks) implements the legacy farm: with the
    # default grid-side farm those parts run on the legacy case, the torch timings on the default
    ref = build(legacy_farm=True) if not args.legacy_farm else (case, op, genes, ll, loop, dist)
    ref_case, ref_op, _, _, ref_loop, _ = ref
    res: dict = {"config": {
        "systems": POP * 3, "population": POP, "wind_speeds": WIND_SPEEDS, "P": 0.9,
        "t_end_s": t_end, "dt_s": 0.005, "disturbance": "+10 % P_m step at t = 1 s",
        "torch_threads": torch.get_num_threads(), "torch": torch.__version__,
        "numpy": np.__version__, "python": platform.python_version(),
        "cpu_count": os.cpu_count(), "quick": args.quick, "genes_bounds": BOUNDS.tolist(),
        "farm": "legacy" if args.legacy_farm else "grid_side",
        "numpy_baseline_farm": "legacy",
    }}

    systems = [(i, j) for i in range(POP) for j in range(3)]
    if args.quick:
        systems = systems[::9]
    # torch and the solve_ivp loop are timed alternately (the CPU is shared with other jobs),
    # and the best of the repeats of each is kept
    t_torch = best_ivp = math.inf
    for _ in range(repeats):
        t, r = bench_torch(loop, dist, t_end, 0.005, 1)
        t_torch = min(t_torch, t)
        print(f"torch eager: {t:.2f} s", flush=True)
        t_ivp, ivp, calls = bench_ivp(ref_case, ref_op, ll, ref_loop, t_end, systems)
        best_ivp = min(best_ivp, t_ivp)
        print(f"solve_ivp loop ({len(systems)} systems): {t_ivp:.2f} s", flush=True)
    n_steps = int(round(t_end / 0.005))
    res["torch_eager"] = {"best_s": t_torch, "per_step_ms": t_torch / n_steps * 1e3,
                          "diverged": int(r.diverged.sum())}
    t_grad, _ = bench_torch(loop, dist, t_end, 0.005, repeats, grad=True)
    t_10ms, _ = bench_torch(loop, dist, t_end, 0.01, repeats)
    res["torch_eager_autograd"] = {"best_s": t_grad}
    res["torch_eager_dt10ms"] = {"best_s": t_10ms}
    print(f"torch eager with autograd graph: {t_grad:.2f} s; eager at dt 10 ms: {t_10ms:.2f} s",
          flush=True)
    res["accuracy_dt"] = accuracy_check(case, op, genes, dist, t_end)
    if args.compile:
        t0 = time.perf_counter()
        with torch.no_grad():
            ps.simulate(loop, dist, t_end=t_end, dt=0.005, compile=True)
        first = time.perf_counter() - t0
        t_comp, rc = bench_torch(loop, dist, t_end, 0.005, repeats, compile_=True)
        warm_first = warm_compile_probe(args.legacy_farm, t_end)
        res["torch_compiled"] = {
            "cold_cache": not args.warm_cache, "first_call_s": first, "best_s": t_comp,
            "compile_s": first - t_comp,
            "warm_cache_first_call_s": warm_first, "warm_cache_compile_s": warm_first - t_comp,
            "steps_per_compiled_call": sys.modules["powersys.simulate"]._COMPILED_CHUNK,
            "max_diff_vs_eager_delta": float((rc.x[..., 0] - r.x[..., 0]).abs().max()),
            "diverged_flags_equal_eager": bool(torch.equal(rc.diverged, r.diverged))}
        print(f"torch compiled: {t_comp:.2f} s (first call {first:.1f} s; in a new process "
              f"with the cache warm {warm_first:.1f} s)", flush=True)

    stable, res["eigen"] = bench_eigen(case, op, ll, 5)
    res["cross_check"] = cross_check(ref_case, ref_op, genes, ll, ref_loop, dist, t_end)
    if not args.legacy_farm:  # the trajectories and stability flags the NumPy runs compare with
        stable = bench_eigen(ref_case, ref_op, ll, 1)[0]
        r = bench_torch(ref_loop, dist, t_end, 0.005, 1)[1]
    scale = 162 / len(systems)
    ivp_div = {k: v[1] for k, v in ivp.items()}
    x_t = r.x[..., ::2, :].numpy()
    ok = [k for k in systems if not ivp_div[k] and not bool(r.diverged[k])]

    def max_diff(keys):
        return max((float(np.abs(x_t[k][:, 0] - ivp[k][0][:, 0]).max()) for k in keys),
                   default=0.0)

    # closed loops with an unstable mode amplify any integration error exponentially (e^{σ t}),
    # so the comparison is reported separately for the stable ones
    diff_stable = max_diff([k for k in ok if bool(stable[k])])
    diff_unstable = max_diff([k for k in ok if not bool(stable[k])])
    agree = sum(ivp_div[k] == bool(r.diverged[k]) for k in systems)
    res["solve_ivp_loop"] = {
        "systems_timed": len(systems), "best_s": best_ivp, "estimated_162_s": best_ivp * scale,
        "rhs_calls": calls, "us_per_rhs_call": best_ivp / calls * 1e6,
        "diverged": int(sum(ivp_div.values())), "divergence_flags_agree": f"{agree}/{len(systems)}",
        "max_delta_diff_vs_torch_rad_stable": diff_stable,
        "max_delta_diff_vs_torch_rad_unstable": diff_unstable}
    res["speedup_eager"] = best_ivp * scale / t_torch
    res["speedup_eager_dt10ms"] = best_ivp * scale / t_10ms
    if "torch_compiled" in res:
        res["speedup_compiled"] = best_ivp * scale / res["torch_compiled"]["best_s"]
    if not args.quick:
        res["batch_scaling"] = batch_scaling(op, dist, res["solve_ivp_loop"]["best_s"]
                                             / len(systems))
    if args.numba:
        sizes = [int(v) for v in args.numba_sizes.split(",") if v.strip()]
        res["numba_anchor"] = numba_anchor(sizes, t_end, compile_=args.compile)
    if not args.no_profile:
        top, cost = profile(loop, dist)
        res["profile_top_ops"] = top
        res["rhs_part_ms"] = cost

    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(res, indent=2))
    print_table(res)
    if fresh_cache is not None:
        shutil.rmtree(fresh_cache, ignore_errors=True)
    return res


def print_table(res: dict) -> None:
    c = res["config"]
    te, iv, eg = res["torch_eager"], res["solve_ivp_loop"], res["eigen"]
    est = "" if iv["systems_timed"] == 162 else f" (timed {iv['systems_timed']}, scaled)"
    rows = [
        ("torch RK4 eager, 162 systems, dt 5 ms (no autograd, as a GA runs it)",
         f"{te['best_s']:.2f} s",
         f"{te['per_step_ms']:.2f} ms/step; {te['diverged']} lost sync; target < 1.5 s"),
        ("same, recording the autograd graph (gradient refinement)",
         f"{res['torch_eager_autograd']['best_s']:.2f} s", ""),
        ("same at dt 10 ms (still more accurate than the RK45 loop)",
         f"{res['torch_eager_dt10ms']['best_s']:.2f} s",
         f"{res['speedup_eager_dt10ms']:.1f}x the solve_ivp loop"),
    ]
    if "torch_compiled" in res:
        tc = res["torch_compiled"]
        rows.append((f"torch RK4 compile=True ({tc['steps_per_compiled_call']} steps per "
                     "compiled call)", f"{tc['best_s']:.2f} s",
                     f"compile {tc['compile_s']:.0f} s on a cold cache, "
                     f"{tc['warm_cache_compile_s']:.1f} s in a new process on the warm one; "
                     f"|Δδ| vs eager {tc['max_diff_vs_eager_delta']:.1e}, flags equal: "
                     f"{tc['diverged_flags_equal_eager']}"))
    rows += [
        (f"solve_ivp RK45 loop (NumPy rhs){est}", f"{iv['estimated_162_s']:.2f} s",
         f"{iv['us_per_rhs_call']:.0f} µs/rhs call; {iv['diverged']} lost sync; flags agree "
         f"{iv['divergence_flags_agree']}"),
        ("speed-up torch eager / solve_ivp", f"{res['speedup_eager']:.1f}x", "target >= 20x"),
    ]
    if "speedup_compiled" in res:
        rows.append(("speed-up torch compiled / solve_ivp", f"{res['speedup_compiled']:.1f}x", ""))
    a, x = res["accuracy_dt"], res["cross_check"]
    rows += [
        ("dt 5 ms vs 2.5 ms (one system, 3 winds)", f"{a['delta_rad']:.1e} rad",
         f"|Δω| {a['omega_pu']:.1e} pu (peak Δω {a['peak_domega_pu']:.1e})"),
        ("dt 10 ms vs 2.5 ms (same)", f"{a['delta_rad_dt10ms']:.1e} rad", ""),
        ("NumPy rhs vs torch rhs", f"{x['rhs_max_abs_diff']:.1e}",
         f"max |dx/dt| {x['rhs_scale']:.1e}"),
        ("NumPy+DOP853 vs torch RK4 trajectory", f"{x['traj_delta_rad']:.1e} rad",
         f"|Δω| {x['traj_omega_pu']:.1e} pu"),
        ("RK45 (rtol 1e-6) vs torch RK4, stable loops",
         f"{iv['max_delta_diff_vs_torch_rad_stable']:.1e} rad",
         f"unstable loops (error x e^(σt)): {iv['max_delta_diff_vs_torch_rad_unstable']:.1e} rad"),
        ("eigen: linearize + assemble + eigvals (torch)",
         f"{eg['torch_linearize_assemble_eigvals_s'] * 1e3:.1f} ms",
         f"linearize {eg['torch_linearize_s'] * 1e3:.1f} ms; A {tuple(eg['matrix_shape'])}"),
        ("eigen: assemble + batched eigvals (torch)",
         f"{eg['torch_assemble_eigvals_s'] * 1e3:.2f} ms",
         f"{eg['speedup_eigvals']:.1f}x vs NumPy loop"),
        ("eigen: loop of numpy.linalg.eigvals", f"{eg['numpy_eigvals_loop_s'] * 1e3:.2f} ms",
         f"max |Δλ| {eg['max_eig_diff']:.1e}; {eg['n_unstable_closed_loops']} unstable"),
    ]
    print(f"\n### sim_bench ({c['systems']} systems, {c['t_end_s']:g} s, "
          f"torch threads {c['torch_threads']}, torch {c['torch']})\n")
    print("| quantity | value | note |\n|---|---|---|")
    for r in rows:
        print(f"| {r[0]} | {r[1]} | {r[2]} |")
    if "batch_scaling" in res:
        print("\n| batch (systems) | ms per RK4 step | µs per system-step | speed-up vs "
              "solve_ivp per system |\n|---|---|---|---|")
        for b in res["batch_scaling"]:
            print(f"| {b['systems']} | {b['ms_per_step']:.2f} | {b['us_per_system_step']:.2f} | "
                  f"{b['speedup_vs_ivp']:.1f}x |")
    if "numba_anchor" in res:
        comp = "torch_compiled_s" in res["numba_anchor"][0]
        print("\n| numba anchor: systems (legacy farm) | torch eager | "
              + ("torch compiled (cold compile) | " if comp else "")
              + "numba @njit (1 thread) | numba µs per system-step | numba compile "
              "| torch eager / numba | " + ("torch compiled / numba | " if comp else "")
              + "max \\|Δδ\\| | flags agree |\n|---|---|---|---|---|---|---|---|"
              + ("---|---|" if comp else ""))
        for b in res["numba_anchor"]:
            cells = [str(b["systems"]), f"{b['torch_eager_s']:.3f} s"]
            if comp:
                cells.append(f"{b['torch_compiled_s']:.3f} s ({b['torch_compile_s']:.0f} s)")
            cells += [f"{b['numba_s']:.3f} s", f"{b['numba_us_per_system_step']:.2f}",
                      f"{b['numba_compile_s']:.1f} s",
                      f"{b['ratio_torch_eager_over_numba']:.1f}x"]
            if comp:
                cells.append(f"{b['ratio_torch_compiled_over_numba']:.1f}x")
            cells += [f"{b['max_delta_diff_rad']:.1e} rad", b["divergence_flags_agree"]]
            print("| " + " | ".join(cells) + " |")
    if "rhs_part_ms" in res:
        print("\n| rhs part on the (54, 3) batch | ms per call |\n|---|---|")
        for k, v in res["rhs_part_ms"].items():
            print(f"| {k} | {v:.3f} |")
        print("\n| top op (eager, 50 steps) | calls | self ms | share |\n|---|---|---|---|")
        for e in res["profile_top_ops"]:
            print(f"| {e['op']} | {e['calls']} | {e['self_ms']:.1f} | {e['share']:.0%} |")


if __name__ == "__main__":
    main()
