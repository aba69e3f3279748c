"""Training: Jang's hybrid learning (least squares + gradient) and plain back-propagation.

Hybrid epoch (Jang 1993, as in MATLAB's ``anfis``):

1. forward pass with the premises fixed, building the design matrix ``A`` (one pass, kept in
   the autograd graph);
2. consequents ``c = argmin ||A c - y||^2 + ridge ||c||^2`` by least squares on a detached copy
   of ``A`` (or, with ``batch_size``, by recursive least squares streamed over mini-batches);
3. the training error of this epoch is ``RMSE(A c, y)``: the premises of the epoch with their
   optimal consequents; the best epoch's parameters are remembered;
4. one gradient step on the premise parameters only, from ``loss = mean((A c - y)^2)`` with
   ``c`` held constant (the same graph as step 1: no second forward pass).

With ``step_rule="jang"`` the premise step is ``-step * g / ||g||`` and the step size follows
Jang's heuristic as implemented in MATLAB's ``anfis`` (see :class:`JangStepRule`).
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Callable, Iterable
from typing import Any

import torch
from torch import Tensor

from . import _checks
from .lstsq import RecursiveLeastSquares, solve_dtype, solve_least_squares
from .model import ANFIS

__all__ = ["History", "HybridTrainer", "BackpropTrainer", "JangStepRule", "OPTIMIZERS"]

logger = logging.getLogger(__name__)

#: name -> optimiser class for the ``optimizer`` argument of the trainers
OPTIMIZERS: dict[str, type[torch.optim.Optimizer]] = {
    "adam": torch.optim.Adam,
    "adamw": torch.optim.AdamW,
    "sgd": torch.optim.SGD,
    "rmsprop": torch.optim.RMSprop,
}


@dataclasses.dataclass
class History:
    """Per-epoch record of a training run.

    Attributes
    ----------
    train_rmse : list of float
        Training RMSE of each epoch's parameters (before that epoch's premise step).
    val_rmse : list of float
        Validation ("checking") RMSE of the same parameters; empty without validation data.
    step_size : list of float
        Step size (learning rate) used for each epoch's premise update.
    best_epoch : int
        0-based epoch with the lowest monitored error (validation if given, else training).
    epochs_run : int
    stopped_early : bool
        Whether ``patience`` ended the run.
    """

    train_rmse: list[float] = dataclasses.field(default_factory=list)
    val_rmse: list[float] = dataclasses.field(default_factory=list)
    step_size: list[float] = dataclasses.field(default_factory=list)
    best_epoch: int = -1
    epochs_run: int = 0
    stopped_early: bool = False

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python dict (JSON serialisable)."""
        return dataclasses.asdict(self)


class JangStepRule:
    """Jang's step-size heuristic, as MATLAB's ``anfis`` implements it.

    Call :meth:`update` with each epoch's training error (after that epoch's step was taken at
    the current :attr:`step`). With errors ``e[i]`` (0-based epochs):

    * decrease (``step *= decrease``) if ``e[i-4] < e[i-3] > e[i-2] < e[i-1] > e[i]``: two
      consecutive increase-then-reduction combinations (read backwards from the newest error:
      down, up, down, up), and at least 4 epochs since the last decrease;
    * otherwise increase (``step *= increase``) after 4 consecutive reductions
      ``e[i-4] > e[i-3] > e[i-2] > e[i-1] > e[i]``, at least 4 epochs since the last increase.

    As in MATLAB, the epoch of the last change of each kind starts at 0, so the first change is
    possible at epoch 4.

    Parameters
    ----------
    initial : float
        Initial step size (MATLAB default 0.01).
    increase, decrease : float
        Rates (MATLAB defaults 1.1 and 0.9).
    """

    def __init__(self, initial: float = 0.01, increase: float = 1.1, decrease: float = 0.9):
        self.step = _checks.check_float(initial, "initial", minimum=0.0, strict_min=True)
        self.increase = _checks.check_float(increase, "increase", minimum=0.0, strict_min=True)
        self.decrease = _checks.check_float(decrease, "decrease", minimum=0.0, strict_min=True)
        self.errors: list[float] = []
        self._last_inc = 0
        self._last_dec = 0

    def update(self, error: float) -> float:
        """Record an epoch's error; return the step size for the next epoch."""
        e = self.errors
        e.append(float(error))
        i = len(e) - 1
        if i >= 4:
            if (
                i - self._last_dec >= 4
                and e[i] < e[i - 1]
                and e[i - 1] > e[i - 2]
                and e[i - 2] < e[i - 3]
                and e[i - 3] > e[i - 4]
                and self.decrease != 1.0
            ):
                self.step *= self.decrease
                self._last_dec = i
            elif (
                i - self._last_inc >= 4
                and e[i] < e[i - 1] < e[i - 2] < e[i - 3] < e[i - 4]
                and self.increase != 1.0
            ):
                self.step *= self.increase
                self._last_inc = i
        return self.step


# --------------------------------------------------------------------------- helpers
def _make_optimizer(optimizer: Any, params: list[torch.nn.Parameter], lr: float):
    if callable(optimizer) and not isinstance(optimizer, str):
        return optimizer(params, lr=lr) if isinstance(optimizer, type) else optimizer(params)
    cls = OPTIMIZERS[optimizer]
    if optimizer in ("adam", "adamw"):
        try:  # the fused kernel halves the step time on CPU for these small parameter lists
            return cls(params, lr=lr, fused=True)
        except (RuntimeError, TypeError, ValueError):
            pass
    return cls(params, lr=lr)


class _Progress:
    """tqdm bar when installed and requested, else a log line every ``every`` epochs."""

    def __init__(self, epochs: int, enabled: bool, desc: str):
        self.bar = None
        self.enabled = enabled
        self.every = max(1, epochs // 10)
        self.desc = desc
        if enabled:
            try:
                from tqdm.auto import tqdm
            except ImportError:  # pragma: no cover - depends on the environment
                tqdm = None
            if tqdm is not None:
                self.bar = tqdm(total=epochs, desc=desc, leave=False)

    def step(self, epoch: int, train: float, val: float | None) -> None:
        if self.bar is not None:
            post = {"train_rmse": f"{train:.4g}"}
            if val is not None:
                post["val_rmse"] = f"{val:.4g}"
            self.bar.set_postfix(post, refresh=False)
            self.bar.update(1)
        elif self.enabled and (epoch + 1) % self.every == 0:
            extra = "" if val is None else f" val_rmse={val:.6g}"
            logger.info("%s epoch %d: train_rmse=%.6g%s", self.desc, epoch + 1, train, extra)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


class _Best:
    """Copies of the parameters of the best epoch (one foreach copy, no state_dict churn)."""

    def __init__(self, params: list[Tensor]):
        self.params = params
        self.store = [p.detach().clone() for p in params]
        self.value = math.inf
        self.epoch = -1

    def offer(self, value: float, epoch: int) -> bool:
        if value < self.value:
            self.value, self.epoch = value, epoch
            with torch.no_grad():
                torch._foreach_copy_(self.store, [p.detach() for p in self.params])
            return True
        return False

    def restore(self) -> None:
        with torch.no_grad():
            torch._foreach_copy_([p.data for p in self.params], self.store)


def _chunks(n: int, size: int | None) -> Iterable[slice]:
    size = n if size is None else size
    return [slice(s, min(s + size, n)) for s in range(0, n, size)]


class _TrainerBase:
    model: ANFIS
    batch_size: int | None

    def _init_common(self, model, optimizer, lr, epochs, batch_size, patience, restore_best,
                     seed, progress, **checks) -> None:
        """Validate and store the settings both trainers share (``checks``: trainer-specific
        arguments validated alongside)."""
        if not isinstance(model, ANFIS):
            raise TypeError(f"model must be an ANFIS, got {type(model).__name__}")
        _checks.check_trainer_args(optimizer=optimizer, lr=lr, epochs=epochs,
                                   batch_size=batch_size, patience=patience,
                                   optimizers=OPTIMIZERS, **checks)
        self.model = model
        self.optimizer = optimizer
        self.lr = float(lr)
        self.epochs = int(epochs)
        self.batch_size = batch_size
        self.patience = patience
        self.restore_best = bool(restore_best)
        self.seed = seed
        self.progress = bool(progress)

    def _prepare(self, X, y, X_val, y_val):
        """Validate; return batch-last copies ``xt (n_inputs, N)``, ``yt (n_outputs, N)``."""
        m = self.model
        X, Y, _ = _checks.check_xy(
            X, y, n_inputs=m.n_inputs, n_outputs=m.n_outputs, dtype=m.dtype, device=m.device
        )
        if (X_val is None) != (y_val is None):
            raise ValueError("X_val and y_val must be given together")
        val = None
        if X_val is not None:
            X_val, Y_val, _ = _checks.check_xy(
                X_val,
                y_val,
                n_inputs=m.n_inputs,
                n_outputs=m.n_outputs,
                dtype=m.dtype,
                device=m.device,
                X_name="X_val",
                y_name="y_val",
            )
            val = (X_val.T.contiguous(), Y_val.T.contiguous())
        return X.T.contiguous(), Y.T.contiguous(), val

    def _record_epoch(self, hist: History, best: _Best, bar: _Progress, epoch: int,
                      train: float, val_err: float | None, step: float,
                      since_best: int) -> tuple[int, bool]:
        """Book-keeping after an epoch: history, best-epoch tracking, progress; returns the
        epochs since the best one and whether to stop (non-finite error or patience)."""
        hist.train_rmse.append(train)
        if val_err is not None:
            hist.val_rmse.append(val_err)
        hist.step_size.append(step)
        hist.epochs_run = epoch + 1
        since_best = 0 if best.offer(train if val_err is None else val_err, epoch) \
            else since_best + 1
        bar.step(epoch, train, val_err)
        if not math.isfinite(train):
            logger.warning("training error became non-finite at epoch %d; stopping", epoch)
            return since_best, True
        if self.patience is not None and since_best >= self.patience:
            hist.stopped_early = True
            return since_best, True
        return since_best, False

    def _chunk(self, n: int) -> int:
        """Rows per evaluation chunk: the batch size, or what fits the memory budget."""
        m = self.model
        rows = max(1, m.memory_budget // max(1, m.n_features * m.dtype.itemsize))
        return min(n, rows if self.batch_size is None else max(rows, self.batch_size))

    @torch.no_grad()
    def _rmse_t(self, xt: Tensor, yt: Tensor) -> float:
        m = self.model
        sq = 0.0
        for sl in _chunks(xt.shape[-1], self._chunk(xt.shape[-1])):
            sq += float((m._predict_t(xt[:, sl]) - yt[:, sl]).pow(2).sum())
        return math.sqrt(sq / yt.numel())

    def _val_rmse(self, val) -> float | None:
        return None if val is None else self._rmse_t(*val)


# --------------------------------------------------------------------------- hybrid
class HybridTrainer(_TrainerBase):
    """Jang's hybrid learning: least-squares consequents + gradient steps on the premises.

    Parameters
    ----------
    model : ANFIS
    optimizer : str or callable
        Key of :data:`OPTIMIZERS` or a factory ``params -> Optimizer`` (or an optimiser class,
        called with ``lr``); ignored when ``step_rule="jang"``.
    lr : float
        Learning rate, or the initial step size for ``step_rule="jang"`` (MATLAB default 0.01).
    step_rule : {None, "jang"}
        ``"jang"``: normalised gradient step ``-step * g / ||g||`` with :class:`JangStepRule`.
    ridge : float
        Ridge weight of the least-squares solve.
    batch_size : int, optional
        Stream the data in mini-batches of this size (bounded memory): recursive least squares
        over the batches (state reset every epoch, prior ``delta = 1 / ridge``, none when
        ``ridge == 0``), then the premise gradient accumulated over the batches; still one
        premise step per epoch. With ``rls_forgetting == 1`` this equals full-batch training.
    epochs : int
    patience : int, optional
        Stop when the monitored error has not improved for this many epochs.
    restore_best : bool
        Restore the parameters of the best epoch at the end (validation error if validation data
        are given, else training error). Otherwise the consequents are re-fitted by least
        squares for the final premises.
    seed : int, optional
        Accepted for API symmetry; hybrid learning has no random component.
    progress : bool
        tqdm progress bar if tqdm is installed, else an INFO log line every ``epochs // 10``.
    rls_forgetting : float
        Forgetting factor of the streaming RLS (``batch_size`` mode), in ``(0, 1]``.
    """

    def __init__(
        self,
        model: ANFIS,
        optimizer: str | Callable = "adam",
        lr: float = 0.01,
        step_rule: str | None = None,
        ridge: float = 0.0,
        batch_size: int | None = None,
        epochs: int = 100,
        patience: int | None = None,
        restore_best: bool = True,
        seed: int | None = None,
        progress: bool = False,
        rls_forgetting: float = 1.0,
    ) -> None:
        self._init_common(model, optimizer, lr, epochs, batch_size, patience, restore_best,
                          seed, progress, ridge=ridge, step_rule=step_rule,
                          rls_forgetting=rls_forgetting)
        self.step_rule = step_rule
        self.ridge = float(ridge)
        self.rls_forgetting = float(rls_forgetting)

    # -- consequents ------------------------------------------------------------------------
    def _stream_consequents(self, xt: Tensor, yt: Tensor) -> Tensor:
        """RLS over mini-batches (premises fixed): coefficients (n_features, n_outputs)."""
        m = self.model
        delta = 1.0 / self.ridge if self.ridge > 0 else math.inf
        rls = RecursiveLeastSquares(
            m.n_features,
            m.n_outputs,
            self.rls_forgetting,
            delta,
            dtype=solve_dtype(m.device),
            device=m.device,
        )
        cons = m.consequents
        with torch.no_grad():
            for sl in _chunks(xt.shape[-1], self.batch_size):
                x_b = xt[:, sl]
                rls.update(cons._design_t(x_b, m._wbar_t(x_b)).T, yt[:, sl].T)
        return rls.coefficients.to(m.dtype)

    def _solve(self, xt: Tensor, yt: Tensor) -> Tensor:
        if self.batch_size is not None:
            return self._stream_consequents(xt, yt)
        m = self.model
        with torch.no_grad():
            a_t = m.consequents._design_t(xt, m._wbar_t(xt))
        return solve_least_squares(a_t.T, yt.T, self.ridge)

    def fit(self, X: Any, y: Any, X_val: Any = None, y_val: Any = None) -> History:
        """Train the model in place.

        Parameters
        ----------
        X : array-like, shape (n_samples, n_inputs)
        y : array-like, shape (n_samples,) or (n_samples, n_outputs)
        X_val, y_val : array-like, optional
            Validation ("checking") data, used for model selection and early stopping.

        Returns
        -------
        History
        """
        m = self.model
        xt, yt, val = self._prepare(X, y, X_val, y_val)
        n = xt.shape[-1]
        if self.batch_size is None:
            m.check_design_budget(n)
        premises = [p for p in m.premise_parameters() if p.requires_grad]
        cons = m.consequents
        coef = cons.coefficients
        jang = JangStepRule(self.lr) if self.step_rule == "jang" else None
        opt = None
        if jang is None and premises:
            opt = _make_optimizer(self.optimizer, premises, self.lr)
        best = _Best(premises + [coef])
        hist = History()
        bar = _Progress(self.epochs, self.progress, "hybrid")
        since_best = 0
        n_total = yt.numel()
        try:
            for epoch in range(self.epochs):
                for p in premises:
                    p.grad = None
                if self.batch_size is None:
                    # One forward pass. wbar carries the premise graph; the design matrix for
                    # the solve is built from a detached copy, and the loss goes through the
                    # rule outputs f = C [x, 1] (constant here), so no graph spans the N x K
                    # design matrix: pred = sum_r wbar_r f_r == A @ c.
                    wbar = m._wbar_t(xt)  # (R, N)
                    a_t = cons._design_t(xt, wbar.detach())  # (K, N)
                    c = solve_least_squares(a_t.T, yt.T, self.ridge)  # (K, O)
                    with torch.no_grad():
                        coef.copy_(c.reshape(coef.shape))
                        f = cons._rule_outputs_t(xt, c)  # (R, O, N)
                    pred = (wbar.unsqueeze(1) * f).sum(0)  # (O, N)
                    loss = (pred - yt).pow(2).mean()
                    train = math.sqrt(float(loss.detach()))
                else:
                    c = self._stream_consequents(xt, yt)
                    with torch.no_grad():
                        coef.copy_(c.reshape(coef.shape))
                    loss = None
                    sq = 0.0
                    for sl in _chunks(n, self.batch_size):
                        x_b = xt[:, sl]
                        r = cons._output_t(x_b, m._wbar_t(x_b), c) - yt[:, sl]
                        part = r.pow(2).sum() / n_total
                        sq += float(part.detach())
                        if premises:
                            part.backward()
                    train = math.sqrt(sq)
                val_err = self._val_rmse(val)
                if jang is not None:
                    step = jang.step
                else:
                    step = opt.param_groups[0]["lr"] if opt is not None else 0.0
                since_best, stop = self._record_epoch(hist, best, bar, epoch, train, val_err,
                                                      step, since_best)
                if stop:
                    break
                if epoch == self.epochs - 1 and self.restore_best:
                    break  # the last premise step would be discarded anyway
                if not premises:
                    continue
                if loss is not None:
                    loss.backward()
                if jang is not None:
                    grads = [torch.zeros_like(p) if p.grad is None else p.grad for p in premises]
                    norm = float(torch.linalg.vector_norm(torch.stack(torch._foreach_norm(grads))))
                    if norm > 0 and math.isfinite(norm):
                        with torch.no_grad():
                            torch._foreach_add_(premises, grads, alpha=-jang.step / norm)
                    jang.update(train)
                else:
                    opt.step()
        finally:
            bar.close()
            for p in premises:
                p.grad = None
        hist.best_epoch = best.epoch
        if self.restore_best:
            best.restore()
        else:
            c = self._solve(xt, yt)
            with torch.no_grad():
                coef.copy_(c.reshape(coef.shape))
        return hist


# --------------------------------------------------------------------------- backprop
class BackpropTrainer(_TrainerBase):
    """All parameters (premises and consequents) trained by gradient on the MSE.

    Parameters
    ----------
    model : ANFIS
    optimizer : str or callable
        Key of :data:`OPTIMIZERS` or a factory ``params -> Optimizer``.
    lr : float
    epochs : int
    batch_size : int, optional
        Mini-batch size (one optimiser step per mini-batch, reshuffled every epoch with a
        generator seeded by ``seed``); the epoch's errors are then evaluated after its steps.
        Full batch by default (errors of the parameters before the step, as in hybrid).
    patience, restore_best, seed, progress :
        As for :class:`HybridTrainer` (``restore_best`` restores the best epoch's parameters).
    """

    def __init__(
        self,
        model: ANFIS,
        optimizer: str | Callable = "adam",
        lr: float = 0.01,
        epochs: int = 100,
        batch_size: int | None = None,
        patience: int | None = None,
        restore_best: bool = True,
        seed: int | None = None,
        progress: bool = False,
    ) -> None:
        self._init_common(model, optimizer, lr, epochs, batch_size, patience, restore_best,
                          seed, progress)

    def fit(self, X: Any, y: Any, X_val: Any = None, y_val: Any = None) -> History:
        """Train the model in place; same signature and :class:`History` as hybrid."""
        m = self.model
        xt, yt, val = self._prepare(X, y, X_val, y_val)
        params = [p for p in m.parameters() if p.requires_grad]
        opt = _make_optimizer(self.optimizer, params, self.lr)
        best = _Best(params)
        hist = History()
        bar = _Progress(self.epochs, self.progress, "backprop")
        gen = torch.Generator(device="cpu")
        if self.seed is None:
            gen.seed()
        else:
            gen.manual_seed(int(self.seed))
        since_best = 0
        n = xt.shape[-1]
        try:
            for epoch in range(self.epochs):
                step = opt.param_groups[0]["lr"]
                if self.batch_size is None:
                    opt.zero_grad(set_to_none=True)
                    loss = (m._predict_t(xt) - yt).pow(2).mean()
                    train = math.sqrt(float(loss.detach()))
                else:
                    perm = torch.randperm(n, generator=gen).to(xt.device)
                    for sl in _chunks(n, self.batch_size):
                        idx = perm[sl]
                        opt.zero_grad(set_to_none=True)
                        (m._predict_t(xt[:, idx]) - yt[:, idx]).pow(2).mean().backward()
                        opt.step()
                    train = self._rmse_t(xt, yt)
                val_err = self._val_rmse(val)
                since_best, stop = self._record_epoch(hist, best, bar, epoch, train, val_err,
                                                      step, since_best)
                if stop:
                    break
                if self.batch_size is None:
                    if epoch == self.epochs - 1 and self.restore_best:
                        break
                    loss.backward()
                    opt.step()
        finally:
            bar.close()
            opt.zero_grad(set_to_none=True)
        hist.best_epoch = best.epoch
        if self.restore_best:
            best.restore()
        return hist
