"""A scikit-learn-style regressor around ANFIS (without importing scikit-learn)."""

from __future__ import annotations

import inspect
from typing import Any

import numpy as np
import torch

from . import _checks
from .model import ANFIS
from .train import BackpropTrainer, History, HybridTrainer

__all__ = ["ANFISRegressor"]


class ANFISRegressor:
    """ANFIS regressor following scikit-learn's estimator conventions.

    Hyperparameters are only stored by ``__init__`` (validated in :meth:`fit`); learned
    attributes end in ``_``.

    Parameters
    ----------
    n_mfs : int or sequence of int
        MFs per input (grid) or the number of rules (scatter, when ``n_rules`` is None).
    order : {0, 1}
    mf : str
        ``"gaussian"``, ``"bell"``, ``"triangular"`` or ``"sigmoid"``.
    rules : {"grid", "scatter"}
    n_rules : int, optional
    epochs : int
    trainer : {"hybrid", "backprop"}
    lr : float
    step_rule : {None, "jang"}
        Hybrid only.
    ridge : float
        Hybrid only.
    batch_size : int, optional
    patience : int, optional
    validation_fraction : float
        Fraction of the samples (a seeded random subset) held out as checking data for model
        selection and early stopping; 0 uses none.
    dtype : str or torch.dtype
    seed : int, optional
    progress : bool
    init : str, optional
        Premise initialisation, see :meth:`ANFIS.from_data`.
    device : str or torch.device, optional

    Attributes
    ----------
    model_ : ANFIS
    history_ : History
    n_features_in_ : int
    n_outputs_ : int
    """

    def __init__(
        self,
        n_mfs: Any = 3,
        order: int = 1,
        mf: str = "gaussian",
        rules: str = "grid",
        n_rules: int | None = None,
        epochs: int = 100,
        trainer: str = "hybrid",
        lr: float = 0.01,
        step_rule: str | None = None,
        ridge: float = 0.0,
        batch_size: int | None = None,
        patience: int | None = None,
        validation_fraction: float = 0.0,
        dtype: Any = "float64",
        seed: int | None = 0,
        progress: bool = False,
        init: str | None = None,
        device: Any = None,
    ) -> None:
        self.n_mfs = n_mfs
        self.order = order
        self.mf = mf
        self.rules = rules
        self.n_rules = n_rules
        self.epochs = epochs
        self.trainer = trainer
        self.lr = lr
        self.step_rule = step_rule
        self.ridge = ridge
        self.batch_size = batch_size
        self.patience = patience
        self.validation_fraction = validation_fraction
        self.dtype = dtype
        self.seed = seed
        self.progress = progress
        self.init = init
        self.device = device

    # -- sklearn parameter protocol -------------------------------------------------------
    @classmethod
    def _get_param_names(cls) -> list[str]:
        sig = inspect.signature(cls.__init__)
        return [p for p in sig.parameters if p != "self"]

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """Hyperparameters as a dict (``deep`` is accepted for compatibility)."""
        return {name: getattr(self, name) for name in self._get_param_names()}

    def set_params(self, **params: Any) -> ANFISRegressor:
        """Set hyperparameters; unknown names raise ``ValueError``. Returns ``self``."""
        valid = set(self._get_param_names())
        for key, value in params.items():
            if key not in valid:
                raise ValueError(
                    f"invalid parameter {key!r} for ANFISRegressor; valid: {sorted(valid)}"
                )
            setattr(self, key, value)
        return self

    def __repr__(self) -> str:
        defaults = {
            k: v.default for k, v in inspect.signature(type(self).__init__).parameters.items()
        }
        changed = [
            f"{k}={v!r}" for k, v in self.get_params().items() if not _same(v, defaults.get(k))
        ]
        return f"ANFISRegressor({', '.join(changed)})"

    # -- fit / predict ----------------------------------------------------------------------
    def fit(self, X: Any, y: Any) -> ANFISRegressor:
        """Build the model from the data and train it.

        Parameters
        ----------
        X : array-like or Tensor, shape (n_samples, n_features)
        y : array-like or Tensor, shape (n_samples,) or (n_samples, n_outputs)

        Returns
        -------
        self
        """
        params = self.get_params()
        _checks.check_estimator_params(params)
        dtype = _checks.check_dtype(self.dtype, "dtype")
        X_t, Y_t, y1d = _checks.check_xy(X, y, dtype=dtype, device=self.device)
        n = X_t.shape[0]
        X_val = Y_val = None
        if self.validation_fraction > 0:
            n_val = int(round(self.validation_fraction * n))
            if n_val < 1 or n - n_val < 1:
                raise ValueError(
                    f"validation_fraction={self.validation_fraction} leaves an empty training or "
                    f"validation set for {n} samples"
                )
            gen = torch.Generator(device="cpu")
            if self.seed is None:
                gen.seed()
            else:
                gen.manual_seed(int(self.seed))
            perm = torch.randperm(n, generator=gen).to(X_t.device)
            X_val, Y_val = X_t[perm[:n_val]], Y_t[perm[:n_val]]
            X_t, Y_t = X_t[perm[n_val:]], Y_t[perm[n_val:]]
        model = ANFIS.from_data(
            X_t,
            Y_t,
            n_mfs=self.n_mfs,
            order=self.order,
            mf=self.mf,
            rules=self.rules,
            n_rules=self.n_rules,
            init=self.init,
            seed=self.seed,
        )
        common = dict(
            lr=self.lr,
            epochs=self.epochs,
            batch_size=self.batch_size,
            patience=self.patience,
            seed=self.seed,
            progress=self.progress,
        )
        if self.trainer == "hybrid":
            trainer = HybridTrainer(model, step_rule=self.step_rule, ridge=self.ridge, **common)
        else:
            if self.step_rule is not None:
                raise ValueError("step_rule is only used with trainer='hybrid'")
            trainer = BackpropTrainer(model, **common)
        history: History = trainer.fit(X_t, Y_t, X_val, Y_val)
        self.model_ = model
        self.history_ = history
        self.n_features_in_ = int(X_t.shape[1])
        self.n_outputs_ = int(Y_t.shape[1])
        self._y_1d = y1d
        return self

    def _check_fitted(self) -> None:
        if not hasattr(self, "model_"):
            raise RuntimeError("this ANFISRegressor is not fitted yet; call fit(X, y) first")

    def predict(self, X: Any) -> np.ndarray:
        """Predictions as a numpy array.

        Parameters
        ----------
        X : array-like or Tensor, shape (n_samples, n_features_in_)

        Returns
        -------
        ndarray, shape (n_samples,) if ``y`` was 1-D at fit, else (n_samples, n_outputs_)
        """
        self._check_fitted()
        m = self.model_
        X_t = _checks.as_tensor(X, "X", dtype=m.dtype, device=m.device)
        if X_t.ndim != 2 or X_t.shape[1] != self.n_features_in_:
            raise ValueError(
                f"X must have shape (n_samples, {self.n_features_in_}), got {tuple(X_t.shape)}"
            )
        _checks.check_finite(X_t, "X")
        with torch.no_grad():
            out = m(X_t).cpu().numpy()
        return out[:, 0] if self._y_1d else out

    def score(self, X: Any, y: Any) -> float:
        """Coefficient of determination R^2 (uniform average over outputs).

        Parameters
        ----------
        X : array-like, shape (n_samples, n_features_in_)
        y : array-like, shape (n_samples,) or (n_samples, n_outputs_)
        """
        pred = self.predict(X)
        y_np = np.asarray(y.detach().cpu() if isinstance(y, torch.Tensor) else y, dtype=float)
        pred = pred.reshape(y_np.shape) if pred.size == y_np.size else pred
        if y_np.shape != pred.shape:
            raise ValueError(f"y must have shape {pred.shape}, got {y_np.shape}")
        y2 = y_np.reshape(len(y_np), -1)
        p2 = pred.reshape(len(pred), -1)
        ss_res = ((y2 - p2) ** 2).sum(0)
        ss_tot = ((y2 - y2.mean(0)) ** 2).sum(0)
        with np.errstate(divide="ignore", invalid="ignore"):
            r2 = np.where(ss_tot > 0, 1.0 - ss_res / ss_tot, np.where(ss_res == 0, 1.0, 0.0))
        return float(r2.mean())


def _same(a: Any, b: Any) -> bool:
    try:
        return bool(a == b) and type(a) is type(b)
    except Exception:
        return False
