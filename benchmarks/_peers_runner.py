"""Run one PyPI ANFIS package ("peer") on one data set; print the result as JSON.

This script runs inside the peers' own virtual environment (``benchmarks/.venv-peers``, made by
``benchmarks/anfis_bench.py``), never in the project's Python: xanfis pins ``numpy<=1.26.0``.
It imports nothing from this repository; the data arrive as an ``.npz`` file with
``X_train, y_train, X_test, y_test``.

Usage::

    python _peers_runner.py --peer xanfis --data d.npz --epochs 500 --n-mfs 2 [--options JSON]
    python _peers_runner.py --peer anfis_toolbox --gradcheck --data d.npz --n-mfs 2

The last line on stdout is ``PEER_RESULT_JSON: {...}``; everything the peers print goes to
stderr. A failure (import, fit) is reported in the JSON (``status: "error"``), not raised.

Timing: one short warm-up fit, then the full fit, then ``--time-repeats`` fits of
``min(epochs, 100)`` epochs; ``seconds_per_epoch`` is the median over the timed fits of
(wall time of ``fit`` / epochs), measured with ``time.perf_counter`` on one thread.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.metadata
import json
import os
import statistics
import sys
import time
import traceback

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
# Python put this script's folder (benchmarks/, with its datasets.py) first on sys.path; drop
# it so that nothing of this repository can shadow a peer's imports.
_HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != _HERE]

import numpy as np  # noqa: E402

MARK = "PEER_RESULT_JSON: "


def _rmse(a, b) -> float:
    a = np.asarray(a, dtype=np.float64).ravel()
    b = np.asarray(b, dtype=np.float64).ravel()
    return float(np.sqrt(np.mean((a - b) ** 2)))


def _version(dist: str) -> str | None:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return None


def _torch_one_thread() -> None:
    import torch

    torch.set_num_threads(1)


# ----------------------------------------------------------------------------- peers
# Each builder gets (n_inputs, n_mfs, epochs, seed, options) and returns
# (fit(X, y), predict(X), n_params(), info dict).


def _xanfis(n_in, n_mfs, epochs, seed, opts, n_train):
    """xanfis.AnfisRegressor: LSE for the consequents + torch optimiser for the premises.

    xanfis has no grid partition: each of its ``num_rules`` rules owns one MF per input
    (scatter). We give it the grid's rule count, ``n_mfs ** n_inputs``. Its MFs start at
    ``torch.rand`` (centres and widths in [0, 1]) whatever the data, so the inputs are min-max
    scaled to [0, 1] with the training set's range (outputs untouched).
    """
    _torch_one_thread()
    import torch
    from xanfis import AnfisRegressor

    n_rules = n_mfs**n_in
    batch = opts.get("batch_size", "full")
    batch_size = n_train if batch == "full" else int(batch)
    lr = opts.get("lr")
    kw = dict(
        num_rules=n_rules,
        mf_class=opts.get("mf_class", "GBell"),
        vanishing_strategy="prod",
        reg_lambda=None,
        epochs=epochs,
        batch_size=batch_size,
        optim="Adam",
        optim_params={} if lr is None else {"lr": float(lr)},
        early_stopping=False,
        valid_rate=None,
        seed=seed,
        verbose=False,
    )
    state = {}

    def fit(X, y, n_epochs=epochs):
        lo, hi = X.min(axis=0), X.max(axis=0)
        state["lo"], state["span"] = lo, np.where(hi > lo, hi - lo, 1.0)
        reg = AnfisRegressor(**{**kw, "epochs": n_epochs})
        reg.fit((X - state["lo"]) / state["span"], y)
        state["reg"] = reg

    def predict(X):
        return state["reg"].predict((X - state["lo"]) / state["span"])

    def n_params():
        return int(sum(p.numel() for p in state["reg"].network.parameters()))

    info = {
        "trainer": "AnfisRegressor (hybrid: pinv LSE per batch + Adam on the premises)",
        "dtype": str(torch.float32).replace("torch.", ""),
        "rules": f"{n_rules} scatter rules (one GBell MF per input per rule)",
        "batch_size": batch_size,
        "lr": 1e-3 if lr is None else float(lr),
        "input_scaling": "min-max to [0, 1] (xanfis initialises MFs in [0, 1])",
    }
    return fit, predict, n_params, info


def _anfis_toolbox(n_in, n_mfs, epochs, seed, opts, n_train):
    """anfis_toolbox.ANFISRegressor with its default ``optimizer="hybrid"`` (Jang's LSE + GD)."""
    from anfis_toolbox import ANFISRegressor

    optimizer = opts.get("optimizer", "hybrid")
    lr = opts.get("lr")
    patched = bool(opts.get("reset_grads_patch", False))
    if patched:
        # Diagnostic only: anfis-toolbox 0.2.2's HybridTrainer.train_step never calls
        # model.reset_gradients(), so its MF gradients add up over the epochs. Wrap it so each
        # step starts from zero gradients (what HybridAdamTrainer already does).
        from anfis_toolbox.optim import HybridTrainer

        original = HybridTrainer.train_step

        def train_step(self, model, Xb, yb, st):
            model.reset_gradients()
            return original(self, model, Xb, yb, st)

        HybridTrainer.train_step = train_step
    state = {}

    def fit(X, y, n_epochs=epochs):
        np.random.seed(seed)  # noqa: NPY002 - anfis-toolbox draws from numpy's global RNG
        kw = dict(n_mfs=n_mfs, mf_type="bell", init="grid", optimizer=optimizer,
                  epochs=n_epochs, random_state=seed, verbose=False)
        if lr is not None:
            kw["learning_rate"] = float(lr)
        reg = ANFISRegressor(**kw)
        reg.fit(X, y)
        state["reg"] = reg

    def predict(X):
        return state["reg"].predict(X)

    def n_params():
        p = state["reg"].model_.get_parameters()
        n_mf = sum(len(mf) for mfs in p["membership"].values() for mf in mfs)
        return int(n_mf + np.asarray(p["consequent"]).size)

    default_lr = {"hybrid": 0.01, "hybrid_adam": 0.001}.get(optimizer)
    info = {
        "trainer": f"ANFISRegressor(optimizer={optimizer!r}) (numpy, hand-written gradients)"
        + ("; PATCHED: gradients reset every step" if patched else ""),
        "dtype": "float64",
        "rules": f"{n_mfs ** n_in} grid rules, bell MFs, grid init",
        "batch_size": "full",
        "lr": default_lr if lr is None else float(lr),
    }
    return fit, predict, n_params, info


def _highfis(n_in, n_mfs, epochs, seed, opts, n_train):
    """highfis.TSKRegressor (classical TSK, bell MFs, product, grid): gradient only (AdamW).

    highfis has no hybrid (LSE during training) learning; ``use_lse=True`` only replaces the
    consequents by their least-squares solution once, after training. Run in float64.
    """
    _torch_one_thread()
    import torch

    torch.set_default_dtype(torch.float64)
    from highfis import InputConfig, TSKRegressor

    batch = opts.get("batch_size", None)
    use_lse = bool(opts.get("use_lse", False))
    lr = float(opts.get("lr", 1e-2))
    state = {}

    def fit(X, y, n_epochs=epochs):
        reg = TSKRegressor(
            input_configs=[InputConfig(name=f"x{i}", n_mfs=n_mfs) for i in range(n_in)],
            n_mfs=n_mfs, mf_init="grid", mf="bell", t_norm="prod", defuzzifier="sum",
            rule_base="cartesian", epochs=n_epochs, learning_rate=lr, batch_size=batch,
            patience=None, eval_metrics_every=0, random_state=seed, verbose=False,
            use_lse=use_lse,
        )
        reg.fit(X, y)
        state["reg"] = reg

    def predict(X):
        return state["reg"].predict(X)

    def n_params():
        return int(sum(p.numel() for p in state["reg"].model_.parameters() if p.requires_grad))

    info = {
        "trainer": "TSKRegressor: AdamW on all parameters (no hybrid learning available)"
        + ("; LSE refit of the consequents after training" if use_lse else ""),
        "dtype": "float64",
        "rules": f"{n_mfs ** n_in} grid (cartesian) rules, bell MFs, grid init",
        "batch_size": "full" if batch is None else batch,
        "lr": lr,
    }
    return fit, predict, n_params, info


def _anfis031(n_in, n_mfs, epochs, seed, opts, n_train):
    """PyPI ``anfis`` 0.3.1 (twmeggs): Python 2 code; importing it fails on Python 3."""
    import anfis  # noqa: F401  (raises on Python 3; the error is what we report)

    raise RuntimeError("anfis imported unexpectedly; no runner written for it")


PEERS = {
    "xanfis": ("xanfis", _xanfis),
    "anfis_toolbox": ("anfis-toolbox", _anfis_toolbox),
    "highfis": ("highfis", _highfis),
    "anfis": ("anfis", _anfis031),
}


def run_peer(args) -> dict:
    data = np.load(args.data)
    X, y, Xt, yt = data["X_train"], data["y_train"], data["X_test"], data["y_test"]
    opts = json.loads(args.options) if args.options else {}
    dist, builder = PEERS[args.peer]
    out = {"peer": args.peer, "package": dist, "version": _version(dist), "epochs": args.epochs,
           "options": opts, "python": sys.version.split()[0], "numpy": np.__version__}
    try:
        with contextlib.redirect_stdout(sys.stderr):
            fit, predict, n_params, info = builder(X.shape[1], args.n_mfs, args.epochs,
                                                   args.seed, opts, X.shape[0])
            out["info"] = info
            fit(X, y, n_epochs=min(3, args.epochs))  # warm-up
            t0 = time.perf_counter()
            fit(X, y, n_epochs=args.epochs)
            per_epoch = [(time.perf_counter() - t0) / args.epochs]
            out["train_rmse"] = _rmse(y, predict(X))
            out["test_rmse"] = _rmse(yt, predict(Xt))
            out["n_params"] = n_params()
            n_short = min(args.epochs, 100)
            for _ in range(args.time_repeats):
                t0 = time.perf_counter()
                fit(X, y, n_epochs=n_short)
                per_epoch.append((time.perf_counter() - t0) / n_short)
        out["seconds_per_epoch"] = statistics.median(per_epoch)
        out["seconds_per_epoch_runs"] = per_epoch
        out["status"] = "ok"
    except BaseException as exc:  # noqa: BLE001 - every failure becomes a reported row
        out["status"] = "error"
        out["error"] = f"{type(exc).__name__}: {exc}"
        out["traceback"] = traceback.format_exc(limit=6)
    return out


# ----------------------------------------------------------------------------- gradient check
def gradcheck_anfis_toolbox(args) -> dict:
    """Compare anfis-toolbox's hand-written premise gradients with central differences.

    Consequents are fixed at the least-squares solution the hybrid step computes (at that
    optimum the partial derivative in the premises is also the total derivative of the
    profiled loss). Then two hybrid steps show whether the applied update is ``lr * g_t``.
    """
    from anfis_toolbox import ANFISRegressor
    from anfis_toolbox.optim import HybridTrainer

    data = np.load(args.data)
    X, y = data["X_train"], data["y_train"]
    reg = ANFISRegressor(n_mfs=args.n_mfs, mf_type="bell", init="grid", optimizer="hybrid",
                         epochs=1, random_state=args.seed)
    reg.fit(X, y)  # builds the model (and takes one hybrid step)
    model = reg.model_
    trainer = HybridTrainer(learning_rate=0.0, epochs=1)
    Xp, yp = trainer._prepare_training_data(model, X, y)

    # one step with lr = 0 sets the LSE consequents and leaves the MF gradients in mf.gradients
    model.reset_gradients()
    trainer.train_step(model, Xp, yp, None)
    analytic, numeric, names = [], [], []
    h = 1e-6
    for name in model.input_names:
        for j, mf in enumerate(model.input_mfs[name]):
            for key in list(mf.parameters):
                analytic.append(float(mf.gradients[key]))
                base = mf.parameters[key]
                mf.parameters[key] = base + h
                lp = trainer.compute_loss(model, Xp, yp)
                mf.parameters[key] = base - h
                lm = trainer.compute_loss(model, Xp, yp)
                mf.parameters[key] = base
                numeric.append((lp - lm) / (2 * h))
                names.append(f"{name}[{j}].{key}")
    analytic_a, numeric_a = np.array(analytic), np.array(numeric)
    rel = np.abs(analytic_a - numeric_a) / np.maximum(np.abs(numeric_a), 1e-12)
    out = {
        "peer": "anfis_toolbox",
        "version": _version("anfis-toolbox"),
        "check": "premise gradient (fixed LSE consequents) vs central differences, h=1e-6",
        "max_rel_err": float(rel.max()),
        "worst_param": names[int(rel.argmax())],
    }

    # Accumulation: HybridTrainer.train_step never calls model.reset_gradients(), and the MF
    # backward adds (+=) into mf.gradients. Take two steps with lr > 0 from a reset state and
    # compare the second step's parameter change with -lr * (fresh gradient at that point).
    lr = 1e-3
    trainer2 = HybridTrainer(learning_rate=lr, epochs=1)
    model.reset_gradients()
    trainer2.train_step(model, Xp, yp, None)  # step 1
    before = model.get_parameters()["membership"]
    g_acc_prev = {(n, j, k): float(mf.gradients[k]) for n in model.input_names
                  for j, mf in enumerate(model.input_mfs[n]) for k in mf.gradients}
    trainer2.train_step(model, Xp, yp, None)  # step 2 (as the trainer runs it)
    after = model.get_parameters()["membership"]
    applied, fresh = [], []
    for n in model.input_names:
        for j, mf in enumerate(model.input_mfs[n]):
            for k in mf.gradients:
                applied.append((before[n][j][k] - after[n][j][k]) / lr)
                fresh.append(float(mf.gradients[k]) - g_acc_prev[(n, j, k)])
    applied_a, fresh_a = np.array(applied), np.array(fresh)
    out["step2_applied_over_fresh_grad_rel_diff"] = float(
        np.linalg.norm(applied_a - fresh_a) / np.linalg.norm(fresh_a))
    summed = fresh_a + np.array(list(g_acc_prev.values()))
    out["step2_applied_vs_g1_plus_g2_rel_diff"] = float(
        np.linalg.norm(applied_a - summed) / np.linalg.norm(summed))
    out["status"] = "ok"
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--peer", required=True, choices=sorted(PEERS))
    ap.add_argument("--data", required=True, help=".npz with X_train, y_train, X_test, y_test")
    ap.add_argument("--epochs", type=int, default=500)
    ap.add_argument("--n-mfs", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--time-repeats", type=int, default=2)
    ap.add_argument("--options", default="", help="JSON dict of peer options")
    ap.add_argument("--gradcheck", action="store_true", help="gradient check (anfis_toolbox)")
    args = ap.parse_args(argv)
    if args.gradcheck:
        try:
            with contextlib.redirect_stdout(sys.stderr):
                out = gradcheck_anfis_toolbox(args)
        except BaseException as exc:  # noqa: BLE001
            out = {"peer": args.peer, "status": "error", "error": f"{type(exc).__name__}: {exc}",
                   "traceback": traceback.format_exc(limit=6)}
    else:
        out = run_peer(args)
    print(MARK + json.dumps(out), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
