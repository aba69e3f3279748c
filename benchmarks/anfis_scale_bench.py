"""Hybrid learning at scale: time per epoch and time to accuracy, before and after.

Cases (data generated here, deterministic):

* ``grid243``: 5 inputs uniform on ``[-1, 1]``, ``y = sin(pi x1 x2) + 2 (x3 - 0.5)^2 + x4 +
  0.5 x5``, 5000 training and 2000 test samples; ``ANFIS.from_data(n_mfs=3)`` (3 Gaussian MFs
  per input, 243 grid rules, 1458 consequent parameters: the least squares is 1458 x 1458);
  ``HybridTrainer(step_rule="jang", lr=0.01, ridge=0.0)``. Target: test RMSE <= 0.045
  (the initial model has 0.0506).
* ``mackey_glass``: ``benchmarks/datasets.py``'s (first 500 train, last 500 test), 2 bell MFs
  per input (16 rules), ``HybridTrainer(step_rule="jang", lr=0.01, ridge=0.0)`` as the Jang row
  of ``anfis_bench.py``. Target: test NDEI <= 0.01.

Configurations of the consequents' normal equations:

* ``plain float64``: the product ``A A^T`` of the design matrix, the path of every model before
  round three (``lstsq.STRUCTURED_GRAM_MIN_FEATURES`` raised so that it is taken);
* ``structured float64``: :func:`torchanfis.lstsq.khatri_rao_normal_equations`, the default
  from 512 features on (so the default at 243 rules; Mackey-Glass's 80 features keep the plain
  path unless forced);
* ``structured float32``: the same with ``gram_dtype=torch.float32`` (opt-in);
* ``--baseline PATH``: additionally the code of another checkout (``git worktree add PATH
  REF``), e.g. the commit before round three, with its own defaults and ``ridge=0.0``.

Every measurement runs in a fresh subprocess on one thread (``torch.set_num_threads(1)``,
``OMP_NUM_THREADS=1``), the configurations interleaved round by round (``--rounds``), after a
one-epoch warm-up fit. ``cpu_s_per_epoch``: ``time.process_time`` of a fit of ``--epochs``
epochs (model built outside) / epochs. ``time_to_target``: wall and CPU time from the data
to a trained model whose test error meets the target: ``ANFIS.from_data`` plus a fit of as
many epochs as the first run with checking data needed (found once per configuration), the
result's test error checked after the clock stops. Medians over the rounds are reported.

Usage::

    python3 benchmarks/anfis_scale_bench.py                    # 5 rounds, both cases
    python3 benchmarks/anfis_scale_bench.py --rounds 1 --cases grid243
    python3 benchmarks/anfis_scale_bench.py --baseline /tmp/before

Not part of the test suite. Prints Markdown tables; writes JSON (default
``benchmarks/results/anfis_scale_bench.json``, ignored by git).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import pathlib
import platform
import statistics
import subprocess
import sys
from typing import Any

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
if str(ROOT) not in sys.path:
    sys.path.append(str(ROOT))  # benchmarks.datasets / anfis_bench (after PYTHONPATH's torchanfis)
DEFAULT_OUT = HERE / "results" / "anfis_scale_bench.json"

CASES: dict[str, dict[str, Any]] = {
    "grid243": {"epochs": 5, "max_epochs": 50, "target": ("rmse", 0.045), "n_mfs": 3,
                "mf": "gaussian", "trainer": {"step_rule": "jang", "lr": 0.01, "ridge": 0.0},
                "peer_epochs": (1, 2, 5, 10)},
    "mackey_glass": {"epochs": 50, "max_epochs": 200, "target": ("ndei", 0.01), "n_mfs": 2,
                     "mf": "bell", "trainer": {"step_rule": "jang", "lr": 0.01, "ridge": 0.0},
                     "peer_epochs": (20, 100, 500)},
}
# every package of anfis_bench.py's peers that imports, with its default trainer (full batch)
PEERS = [
    ("xanfis AnfisRegressor (hybrid, full batch)", "xanfis"),
    ("anfis-toolbox ANFISRegressor (hybrid)", "anfis_toolbox"),
    ("highfis TSKRegressor (AdamW, full batch)", "highfis"),
    ("neuro-fuzzy-toolbox ANFIS (Hybrid_learning_algorithm)", "neuro_fuzzy_toolbox"),
    ("anfispy ANFIS (no trainer shipped: Adam loop of its tests)", "anfispy"),
    ("torchanfis 0.1.0 (PyPI) ANFISRegressor (hybrid)", "torchanfis010"),
]
PEER_TIMEOUT_S = 300
CONFIGS: dict[str, dict[str, Any]] = {
    "plain float64": {"plain": True, "gram_dtype": None},
    "structured float64": {"plain": False, "gram_dtype": None, "force_structured": True},
    "structured float32": {"plain": False, "gram_dtype": "float32"},
}
BASELINE = "baseline checkout (plain float64)"


def _data(case: str) -> dict[str, Any]:
    import numpy as np

    if case == "mackey_glass":
        from benchmarks.datasets import mackey_glass_dataset

        return mackey_glass_dataset()
    rng = np.random.default_rng(0)

    def f(X):
        return (np.sin(np.pi * X[:, 0] * X[:, 1]) + 2 * (X[:, 2] - 0.5) ** 2 + X[:, 3]
                + 0.5 * X[:, 4])

    X, Xt = rng.uniform(-1, 1, (5000, 5)), rng.uniform(-1, 1, (2000, 5))
    return {"X_train": X, "y_train": f(X), "X_test": Xt, "y_test": f(Xt)}


def worker(spec: dict[str, Any]) -> dict[str, Any]:
    """One measurement of one configuration on one case (runs in its own process)."""
    import time

    import numpy as np
    import torch

    import torchanfis
    import torchanfis.lstsq as lstsq

    torch.set_num_threads(1)
    case, cfg = CASES[spec["case"]], spec["config"]
    if cfg.get("plain"):
        lstsq.STRUCTURED_GRAM_MIN_FEATURES = 10**9
    elif cfg.get("force_structured"):
        lstsq.STRUCTURED_GRAM_MIN_FEATURES = 1
    d = _data(spec["case"])
    X, y = (torch.as_tensor(d[k], dtype=torch.float64) for k in ("X_train", "y_train"))
    Xt, yt = (torch.as_tensor(d[k], dtype=torch.float64) for k in ("X_test", "y_test"))
    kind, goal = case["target"]
    target_rmse = goal * float(np.std(d["y_test"])) if kind == "ndei" else goal
    kw = dict(case["trainer"])
    if cfg.get("gram_dtype"):
        kw["gram_dtype"] = cfg["gram_dtype"]

    def build():
        return torchanfis.ANFIS.from_data(X, y, n_mfs=case["n_mfs"], mf=case["mf"], ridge=0.0)

    def test_rmse(model) -> float:
        with torch.no_grad():
            return float((model(Xt).reshape(-1) - yt).pow(2).mean().sqrt())

    torchanfis.HybridTrainer(build(), epochs=1, **kw).fit(X, y)  # warm-up
    out: dict[str, Any] = {}
    model = build()
    c0 = time.process_time()
    torchanfis.HybridTrainer(model, epochs=case["epochs"], **kw).fit(X, y)
    out["cpu_s_per_epoch"] = (time.process_time() - c0) / case["epochs"]
    if spec.get("curve"):
        hist = torchanfis.HybridTrainer(build(), epochs=case["max_epochs"], **kw).fit(X, y, Xt, yt)
        out["val_rmse"] = hist.val_rmse
        hit = [i for i, v in enumerate(hist.val_rmse) if v <= target_rmse]
        out["epochs_to_target"] = hit[0] + 1 if hit else None
    n_ep = spec.get("epochs_to_target")
    if n_ep:
        w0, c0 = time.perf_counter(), time.process_time()
        model = build()
        torchanfis.HybridTrainer(model, epochs=n_ep, **kw).fit(X, y)
        out["time_to_target_wall_s"] = time.perf_counter() - w0
        out["time_to_target_cpu_s"] = time.process_time() - c0
        out["test_rmse_at_target"] = test_rmse(model)
        out["target_met"] = out["test_rmse_at_target"] <= target_rmse
    out["target_rmse"] = target_rmse
    return out


def cluster_worker(spec: dict[str, Any]) -> dict[str, Any]:
    """One clustering measurement in its own process: ``kmeans`` (torchanfis, or scikit-learn's
    ``KMeans`` with the same ``n_init``, ``max_iter`` and ``tol=0``, i.e. Lloyd until the labels
    stop changing, greedy k-means++ both) on 20000 x 3 blobs, or subtractive clustering of
    ``n`` x 3 samples: CPU time and the peak resident memory added by the call."""
    import resource
    import time
    import warnings

    import numpy as np
    import torch

    torch.set_num_threads(1)
    rng = np.random.default_rng(spec.get("seed", 0))
    if spec["what"] == "subtractive":
        from torchanfis import subtractive_clustering

        X = torch.as_tensor(rng.normal(size=(spec["n"], 3)))
        subtractive_clustering(X[:300], 0.5)  # warm-up: libraries' pages out of the peak
        rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        c0 = time.process_time()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the size warning, measured elsewhere
            C, _ = subtractive_clustering(X, 0.5)
        return {"cpu_s": time.process_time() - c0, "n_clusters": int(C.shape[0]),
                "peak_rss_added_mib": (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
                                       - rss0) / 1024}
    X = np.concatenate([c + rng.normal(size=(2500, 3)) for c in rng.normal(size=(8, 3)) * 3])
    if spec["what"] == "sklearn":
        from sklearn.cluster import KMeans
        from threadpoolctl import threadpool_limits

        with threadpool_limits(1):
            KMeans(8, n_init=3, max_iter=100, tol=0.0).fit(X[:500])  # warm-up
            c0 = time.process_time()
            km = KMeans(8, n_init=3, max_iter=100, tol=0.0, random_state=0).fit(X)
            return {"cpu_s": time.process_time() - c0, "inertia": float(km.inertia_)}
    from torchanfis import kmeans

    Xt = torch.as_tensor(X)
    kmeans(Xt[:500], 8)  # warm-up
    c0 = time.process_time()
    C, lab = kmeans(Xt, 8, n_iter=100, n_init=3, seed=0)
    cpu = time.process_time() - c0
    return {"cpu_s": cpu, "inertia": float(((Xt - C[lab]) ** 2).sum())}


def clustering(rounds: int, baseline: pathlib.Path | None) -> dict[str, Any]:
    """k-means vs scikit-learn (interleaved rounds) and subtractive clustering at 10k / 50k."""
    paths = {"torchanfis": ROOT} | ({"baseline": baseline.resolve()} if baseline else {})
    km: dict[str, list[dict[str, Any]]] = {"sklearn": []} | {k: [] for k in paths}
    for r in range(rounds):
        for name in km:
            spec = {"what": "sklearn" if name == "sklearn" else "kmeans", "seed": r}
            km[name].append(_run(spec, paths.get(name, ROOT), "--cluster-worker"))
    out: dict[str, Any] = {"kmeans_20000x3_k8": {
        name: {"cpu_s_median": statistics.median(x["cpu_s"] for x in v),
               "inertia_median": statistics.median(x["inertia"] for x in v), "runs": v}
        for name, v in km.items()}}
    k = out["kmeans_20000x3_k8"]
    for name in paths:  # the ratio of the medians, and per data set (same blobs, same round)
        k[name]["ratio_to_sklearn"] = k[name]["cpu_s_median"] / k["sklearn"]["cpu_s_median"]
        per_round = [a["cpu_s"] / b["cpu_s"] for a, b in zip(km[name], km["sklearn"], strict=True)]
        k[name]["ratio_to_sklearn_per_round"] = {
            "median": statistics.median(per_round), "max": max(per_round)}
    sub: dict[str, Any] = {}
    for n in (10_000, 50_000):
        for name, path in paths.items():
            sub[f"{name} n={n}"] = _run({"what": "subtractive", "n": n}, path, "--cluster-worker")
    out["subtractive_radius0.5_nx3"] = sub
    return out


def _run(spec: dict[str, Any], pythonpath: pathlib.Path,
         flag: str = "--worker") -> dict[str, Any]:
    env = dict(os.environ, PYTHONPATH=str(pythonpath))
    cmd = [sys.executable, str(pathlib.Path(__file__).resolve()), flag, json.dumps(spec)]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False)
    if proc.returncode != 0:
        return {"error": proc.stderr[-2000:]}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def run_peers(case: str, venv: dict[str, Any], workdir: pathlib.Path) -> list[dict[str, Any]]:
    """Each peer on ``case`` through ``benchmarks/_peers_runner.py`` (one thread, a 3-epoch
    warm-up, at most :data:`PEER_TIMEOUT_S` s a fit), for each epoch budget of
    ``peer_epochs`` in turn until its test RMSE meets the target: wall time per epoch, the test
    RMSE of each budget, and the wall time of the first fit that met the target (an upper
    bound of the time to target: the peers report no per-epoch test error)."""
    import numpy as np

    from benchmarks import anfis_bench as ab

    spec = CASES[case]
    d = _data(case)
    npz = workdir / f"{case}.npz"
    np.savez(npz, **{k: np.asarray(v) for k, v in d.items()})
    kind, goal = spec["target"]
    target = goal * float(np.std(d["y_test"])) if kind == "ndei" else goal
    rows = []
    for label, peer in PEERS:
        row: dict[str, Any] = {"method": label, "target_rmse": target, "budgets": []}
        err = ab._install_error(peer, venv)
        if err:
            rows.append(dict(row, status="error", error=err))
            continue
        for epochs in spec["peer_epochs"]:
            res = _peer_fit(ab, peer, npz, epochs, spec["n_mfs"], workdir)
            row.update(status=res.get("status"), error=res.get("error"),
                       version=res.get("version"))
            if res.get("status") != "ok":
                break
            met = res["test_rmse"] <= target
            row["budgets"].append({"epochs": epochs, "test_rmse": res["test_rmse"],
                                   "s_per_epoch": res["seconds_per_epoch"],
                                   "fit_wall_s": res["seconds_per_epoch"] * epochs})
            row["s_per_epoch"] = res["seconds_per_epoch"]
            if met:
                row["time_to_target_wall_s_at_most"] = row["budgets"][-1]["fit_wall_s"]
                break
        row["target_met"] = "time_to_target_wall_s_at_most" in row
        rows.append(row)
    return rows


def _peer_fit(ab: Any, peer: str, npz: pathlib.Path, epochs: int, n_mfs: int,
              workdir: pathlib.Path) -> dict[str, Any]:
    cmd = [str(ab._venv_python(ab.PEER_DIST[peer][0])), str(ab.RUNNER), "--peer", peer,
           "--data", str(npz), "--epochs", str(epochs), "--n-mfs", str(n_mfs), "--seed", "0",
           "--time-repeats", "0"]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, env=ab._peer_env(),
                              cwd=str(workdir), timeout=PEER_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        return {"status": "timeout", "error": f"{epochs} epochs took over {PEER_TIMEOUT_S} s"}
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("PEER_RESULT_JSON: ")]
    if not lines:
        return {"status": "error", "error": proc.stderr.strip()[-300:]}
    return json.loads(lines[-1].split(": ", 1)[1])


def _table(case: str, res: dict[str, Any]) -> str:
    ref = res.get(BASELINE) or res["plain float64"]
    lines = [f"### {case}", "",
             "| configuration | CPU s / epoch | speed-up | epochs to target | time to target "
             "(wall s) | test RMSE there |", "|---|---|---|---|---|---|"]
    for name, r in res.items():
        sp = ref["cpu_s_per_epoch_median"] / r["cpu_s_per_epoch_median"]
        ttt = r.get("time_to_target_wall_s_median", float("nan"))
        lines.append(
            f"| {name} | {r['cpu_s_per_epoch_median']:.4f} | {sp:.2f}x | "
            f"{r.get('epochs_to_target')} | {ttt:.3f} | "
            f"{r.get('test_rmse_at_target', float('nan')):.5f} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--cluster-worker", help=argparse.SUPPRESS)
    ap.add_argument("--no-clustering", action="store_true",
                    help="skip the k-means / subtractive clustering timings")
    ap.add_argument("--cases", nargs="*", default=list(CASES), choices=list(CASES),
                    help="hybrid-epoch cases to run (none: the clustering timings only)")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--baseline", type=pathlib.Path,
                    help="another checkout to time beside this one (e.g. a git worktree)")
    ap.add_argument("--out", type=pathlib.Path, default=DEFAULT_OUT)
    ap.add_argument("--no-peers", action="store_true",
                    help="torchanfis only (no peers' virtual environments)")
    args = ap.parse_args(argv)
    if args.worker:
        print(json.dumps(worker(json.loads(args.worker))))
        return 0
    if args.cluster_worker:
        print(json.dumps(cluster_worker(json.loads(args.cluster_worker))))
        return 0
    configs: dict[str, tuple[dict[str, Any], pathlib.Path]] = {}
    if args.baseline:
        configs[BASELINE] = ({"plain": False, "gram_dtype": None}, args.baseline.resolve())
    for name, cfg in CONFIGS.items():
        configs[name] = (cfg, ROOT)
    report: dict[str, Any] = {
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "machine": platform.processor() or platform.machine(), "python": platform.python_version(),
        "rounds": args.rounds, "baseline": str(args.baseline) if args.baseline else None,
        "cases": {}}
    for case in args.cases:
        res: dict[str, Any] = {}
        for name, (cfg, path) in configs.items():  # the learning curve and epochs to target
            r = _run({"case": case, "config": cfg, "curve": True}, path)
            if "error" in r:
                print(f"{case} / {name}: {r['error']}", file=sys.stderr)
                return 1
            res[name] = {"val_rmse": r["val_rmse"], "epochs_to_target": r["epochs_to_target"],
                         "target_rmse": r["target_rmse"], "cpu_s_per_epoch": [],
                         "time_to_target_wall_s": [], "time_to_target_cpu_s": []}
        for _ in range(args.rounds):  # interleaved timings
            for name, (cfg, path) in configs.items():
                r = _run({"case": case, "config": cfg,
                          "epochs_to_target": res[name]["epochs_to_target"]}, path)
                if "error" in r:
                    print(f"{case} / {name}: {r['error']}", file=sys.stderr)
                    return 1
                res[name]["cpu_s_per_epoch"].append(r["cpu_s_per_epoch"])
                for key in ("time_to_target_wall_s", "time_to_target_cpu_s"):
                    if key in r:
                        res[name][key].append(r[key])
                for key in ("test_rmse_at_target", "target_met"):
                    if key in r:
                        res[name][key] = r[key]
        for r in res.values():
            for key in ("cpu_s_per_epoch", "time_to_target_wall_s", "time_to_target_cpu_s"):
                if r[key]:
                    r[key + "_median"] = statistics.median(r[key])
        ref = res["plain float64"]["val_rmse"]
        for r in res.values():  # how far each learning curve is from the plain float64 one
            r["max_rel_dev_val_rmse_vs_plain"] = max(
                abs(a - b) / b for a, b in zip(r["val_rmse"], ref, strict=True))
        report["cases"][case] = res
        print(_table(case, res), "\n")
        if not args.no_peers:
            import tempfile

            from benchmarks import anfis_bench as ab

            venv = ab.ensure_peers_venv()
            with tempfile.TemporaryDirectory() as tmp:
                peers = run_peers(case, venv, pathlib.Path(tmp))
            report.setdefault("peers", {})[case] = peers
            for p in peers:
                tail = [(b["epochs"], round(b["test_rmse"], 5)) for b in p["budgets"]]
                print(f"  {p['method']}: {p.get('status')} s/epoch={p.get('s_per_epoch')} "
                      f"(epochs, test RMSE)={tail} time to target <= "
                      f"{p.get('time_to_target_wall_s_at_most')} {p.get('error') or ''}")
    if not args.no_clustering:
        report["clustering"] = clustering(max(args.rounds, 5), args.baseline)
        k = report["clustering"]["kmeans_20000x3_k8"]
        print("k-means 20000 x 3, k = 8, n_init = 3, max_iter = 100, tol = 0 (CPU s, median):",
              {n: round(v["cpu_s_median"], 4) for n, v in k.items()},
              {n: round(v["ratio_to_sklearn"], 2) for n, v in k.items() if "ratio_to_sklearn" in v})
        for n, v in report["clustering"]["subtractive_radius0.5_nx3"].items():
            print(f"subtractive {n}: {v}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=1))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
