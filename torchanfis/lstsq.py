"""Linear least squares for the consequent parameters.

``solve_least_squares`` minimises ``||A c - b||^2 + ridge ||c||^2``.

Choice of method (measured on this project's 2-core CPU, float64, ``A`` of 500 x 80):
Cholesky of the normal equations 0.14 ms, ``torch.linalg.lstsq`` with ``gels`` 0.29 ms,
``gelsy`` 0.37 ms and ``gelsd`` 1.4 ms. The default (``method="auto"``) therefore solves the
normal equations ``(A^T A + (ridge + jitter) I) c = A^T b`` by Cholesky, always in float64 (the
squared condition number of the normal equations would lose too much in float32), with a jitter
of ``k * eps64 * max(diag(A^T A))`` that keeps rank-deficient systems (a rule that never fires,
duplicated columns) solvable. The jitter acts as a tiny ridge: the residual is optimal, columns
that are (numerically) zero get zero weight, but along an exact null-space direction such as two
identical columns the split is not the minimum-norm one (it is bounded, of the size of the other
coefficients); pass ``method="lstsq"`` for the SVD minimum-norm solution. If the factorisation
fails, or produces non-finite values, it falls back to the SVD-based ``gelsd`` driver on CPU
(``torch.linalg.pinv`` elsewhere), which never fails on rank-deficient input.

``RecursiveLeastSquares`` is recursive least squares with exponential forgetting per update
call, kept in information form (see its docstring for why).
"""

from __future__ import annotations

import logging
import math

import torch
from torch import Tensor

from . import _checks

__all__ = [
    "solve_least_squares",
    "solve_normal_equations",
    "RecursiveLeastSquares",
    "solve_dtype",
]

logger = logging.getLogger(__name__)

_METHODS = ("auto", "cholesky", "lstsq")


def solve_dtype(device: torch.device) -> torch.dtype:
    """Accumulation dtype for least squares: float64 except on devices without it (MPS)."""
    return torch.float32 if device.type == "mps" else torch.float64


def _lstsq_svd(A: Tensor, b: Tensor, ridge: float) -> Tensor:
    if ridge > 0.0:
        k = A.shape[-1]
        eye = math.sqrt(ridge) * torch.eye(k, dtype=A.dtype, device=A.device)
        A = torch.cat([A, eye.expand(*A.shape[:-2], k, k)], -2)
        b = torch.cat([b, b.new_zeros(*b.shape[:-2], k, b.shape[-1])], -2)
    if A.device.type == "cpu":
        return torch.linalg.lstsq(A, b, driver="gelsd").solution
    return torch.linalg.pinv(A) @ b


def _normal_equations(G: Tensor, r: Tensor, ridge: float) -> tuple[Tensor, bool]:
    """Solve ``(G + (ridge + jitter) I) c = r`` by Cholesky; returns (c, ok)."""
    k = G.shape[-1]
    diag = G.diagonal(dim1=-2, dim2=-1)
    jitter = k * torch.finfo(G.dtype).eps * diag.amax(-1, keepdim=True).clamp_min(0.0)
    G = G.clone()
    G.diagonal(dim1=-2, dim2=-1).add_(jitter + ridge)
    L, info = torch.linalg.cholesky_ex(G)
    if bool(info.any()):
        return r, False
    c = torch.cholesky_solve(r, L)
    return c, bool(torch.isfinite(c).all())


def solve_normal_equations(G: Tensor, r: Tensor, ridge: float = 0.0) -> Tensor:
    """Solve ``(G + ridge I) c = r`` for a Gram matrix ``G = A^T A`` accumulated elsewhere.

    Same Cholesky + jitter as :func:`solve_least_squares`; the fallback for a failed
    factorisation is the eigen-decomposition pseudo-inverse (eigenvalues below
    ``k * eps * max eigenvalue`` dropped), i.e. the minimum-norm solution.

    Parameters
    ----------
    G : Tensor, shape (..., k, k)
        Symmetric positive semi-definite.
    r : Tensor, shape (..., k, n_outputs)
        ``A^T b``.
    ridge : float

    Returns
    -------
    Tensor, shape (..., k, n_outputs)
        In the dtype of ``G``.
    """
    ridge = _checks.check_float(ridge, "ridge", minimum=0.0)
    work = solve_dtype(G.device)
    G64, r64 = G.detach().to(work), r.detach().to(work)
    c, ok = _normal_equations(G64, r64, ridge)
    if not ok:
        evals, evecs = torch.linalg.eigh(G64)
        evals = evals + ridge
        cut = G64.shape[-1] * torch.finfo(work).eps * evals.amax(-1, keepdim=True).clamp_min(0.0)
        inv = torch.where(evals > cut, 1.0 / evals, torch.zeros_like(evals))
        c = evecs @ (inv.unsqueeze(-1) * (evecs.mT @ r64))
    return c.to(G.dtype)


def solve_least_squares(
    A: Tensor, b: Tensor, ridge: float = 0.0, *, method: str = "auto"
) -> Tensor:
    """Minimise ``||A c - b||^2 + ridge * ||c||^2`` (batched over leading dimensions).

    Parameters
    ----------
    A : Tensor, shape (..., m, k)
        Design matrix; may be rank deficient (never raises, never returns NaN for finite input).
    b : Tensor, shape (..., m) or (..., m, n_outputs)
        Targets.
    ridge : float
        Non-negative Tikhonov weight.
    method : {"auto", "cholesky", "lstsq"}
        ``"auto"``/``"cholesky"``: normal equations + Cholesky in float64, falling back to
        ``"lstsq"`` (SVD, ``gelsd`` on CPU, ``pinv`` elsewhere) when the factorisation fails.

    Returns
    -------
    Tensor, shape (..., k) or (..., k, n_outputs)
        Same dtype and device as ``A``.
    """
    if not isinstance(A, Tensor) or not isinstance(b, Tensor):
        raise TypeError("A and b must be torch tensors")
    if A.ndim < 2:
        raise ValueError(f"A must have shape (..., m, k), got {tuple(A.shape)}")
    vector = b.ndim == A.ndim - 1
    B = b.unsqueeze(-1) if vector else b
    if B.ndim != A.ndim or B.shape[-2] != A.shape[-2]:
        raise ValueError(
            f"b must have shape (..., m) or (..., m, n_outputs) with m={A.shape[-2]}, "
            f"got {tuple(b.shape)} for A of shape {tuple(A.shape)}"
        )
    ridge = _checks.check_float(ridge, "ridge", minimum=0.0)
    _checks.check_choice(method, "method", _METHODS)
    out_dtype = A.dtype
    work = solve_dtype(A.device)
    A64 = A.detach().to(work)
    B64 = B.detach().to(work)
    c = None
    if method in ("auto", "cholesky"):
        At = A64.mT
        c, ok = _normal_equations(At @ A64, At @ B64, ridge)
        if not ok:
            logger.debug("Cholesky of the normal equations failed; falling back to SVD lstsq")
            c = None
    if c is None:
        c = _lstsq_svd(A64, B64, ridge)
    c = c.to(out_dtype)
    return c.squeeze(-1) if vector else c


class RecursiveLeastSquares:
    """Recursive least squares with exponential forgetting.

    After updates with blocks ``(A_1, b_1), ..., (A_T, b_T)`` the coefficients minimise
    ``sum_t forgetting^(T - t) ||A_t c - b_t||^2 + forgetting^T / delta * ||c||^2``; with
    ``forgetting = 1`` this is ridge regression with weight ``1 / delta`` on all the data.

    Implemented in information form: ``R <- forgetting R + A^T A``, ``z <- forgetting z + A^T b``
    (``R_0 = I / delta``), with ``c = R^-1 z`` solved (Cholesky, float64) when
    :attr:`coefficients` is read. This is algebraically identical to the covariance-form update
    ``K = P A^T (forgetting I + A P A^T)^-1``, ``P <- (P - K A P) / forgetting``, but does not lose
    precision when ``delta`` is large (the covariance form cancels ``delta``-sized terms; with
    ``delta = 1e10`` it is off in the third digit) and costs one ``k x k`` solve per read instead
    of an ``m x m`` solve per block.

    Parameters
    ----------
    n_features : int
        ``k``, columns of the regressors.
    n_outputs : int
    forgetting : float
        In ``(0, 1]``, applied once per :meth:`update` call.
    delta : float
        Initial covariance ``P_0 = delta * I`` (a large value means a weak prior);
        ``math.inf`` means no prior (plain least squares).
    dtype, device : optional
        State dtype (default float64) and device.

    Attributes
    ----------
    coefficients : Tensor, shape (n_features, n_outputs)
    covariance : Tensor, shape (n_features, n_features)
        ``P = R^-1``.
    information : Tensor, shape (n_features, n_features)
        ``R``.
    n_updates : int
    """

    def __init__(
        self,
        n_features: int,
        n_outputs: int = 1,
        forgetting: float = 1.0,
        delta: float = 1e4,
        *,
        dtype: torch.dtype | None = None,
        device: torch.device | str | None = None,
    ) -> None:
        self.n_features = _checks.check_int(n_features, "n_features", minimum=1)
        self.n_outputs = _checks.check_int(n_outputs, "n_outputs", minimum=1)
        self.forgetting = _checks.check_float(
            forgetting, "forgetting", minimum=0.0, maximum=1.0, strict_min=True
        )
        if isinstance(delta, (int, float)) and delta == math.inf:
            self.delta = math.inf
        else:
            self.delta = _checks.check_float(delta, "delta", minimum=0.0, strict_min=True)
        self.dtype = _checks.check_dtype(dtype) or torch.float64
        self.device = torch.device(device) if device is not None else torch.device("cpu")
        self.reset()

    def reset(self) -> None:
        """Return to the prior: ``c = 0``, ``P = delta * I``."""
        k = self.n_features
        self.information = torch.eye(k, dtype=self.dtype, device=self.device) / self.delta
        self._z = torch.zeros(k, self.n_outputs, dtype=self.dtype, device=self.device)
        self._coef: Tensor | None = None
        self.n_updates = 0

    def update(self, A_batch: Tensor, b_batch: Tensor) -> None:
        """Absorb a block of observations.

        Parameters
        ----------
        A_batch : Tensor, shape (m, n_features) or (n_features,)
        b_batch : Tensor, shape (m, n_outputs), (m,) or scalar
        """
        A = torch.as_tensor(A_batch).detach().to(device=self.device, dtype=self.dtype)
        if A.ndim == 1:
            A = A.unsqueeze(0)
        if A.ndim != 2 or A.shape[1] != self.n_features:
            raise ValueError(
                f"A_batch must have shape (m, {self.n_features}), got {tuple(A.shape)}"
            )
        b = torch.as_tensor(b_batch).detach().to(device=self.device, dtype=self.dtype)
        b = b.reshape(A.shape[0], -1) if b.ndim < 2 else b
        if b.shape != (A.shape[0], self.n_outputs):
            raise ValueError(
                f"b_batch must have shape ({A.shape[0]}, {self.n_outputs}), got {tuple(b.shape)}"
            )
        lam = self.forgetting
        At = A.mT
        self.information = lam * self.information + At @ A
        self._z = lam * self._z + At @ b
        self._coef = None
        self.n_updates += 1

    @property
    def coefficients(self) -> Tensor:
        """Current solution ``R^-1 z``, shape (n_features, n_outputs)."""
        if self._coef is None:
            self._coef = solve_normal_equations(self.information, self._z)
        return self._coef

    @property
    def covariance(self) -> Tensor:
        """``P = R^-1``, shape (n_features, n_features)."""
        return torch.cholesky_inverse(torch.linalg.cholesky(self.information))
