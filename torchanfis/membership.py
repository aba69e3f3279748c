"""Membership functions (ANFIS layer 1): ``(..., n_inputs) -> (..., n_inputs, n_mfs)``.

Every family stores its parameters as tensors of shape ``(n_inputs, n_mfs)``. Widths are kept
positive by construction: the module stores an unconstrained ``raw_*`` parameter and exposes the
width as a property through ``softplus`` (gpytorch style), so no optimiser step can make a width
zero or negative.

Each family has two evaluations:

* ``forward(x)``: membership degrees in ``[0, 1]``;
* ``log_forward(x)``: log-degrees computed in closed form (never ``log(exp(.))``), bounded below
  by :func:`log_floor` so that sums over inputs and the softmax over rules stay finite for any
  finite input. The floor is ``-sqrt(finfo.max)`` (about ``-1.8e19`` in float32, ``-1.3e154``
  in float64); a degree whose log is below it is already exactly ``0`` in floating point.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from typing import Any, ClassVar

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from . import _checks
from .init import HWHM_PER_SIGMA, uniform_partition

__all__ = [
    "MembershipFunction",
    "GaussianMF",
    "BellMF",
    "TriangularMF",
    "SigmoidMF",
    "MEMBERSHIP_FUNCTIONS",
    "log_floor",
]


@functools.cache
def log_floor(dtype: torch.dtype) -> float:
    """Lower bound of every ``log_forward``: ``-sqrt(finfo(dtype).max)``."""
    return -math.sqrt(torch.finfo(dtype).max)


@functools.cache
def _tiny(dtype: torch.dtype) -> float:
    return torch.finfo(dtype).tiny


def _inv_softplus(v: Tensor) -> Tensor:
    """Inverse of ``softplus`` for ``v > 0``, stable for tiny and large ``v``."""
    return v + torch.log(-torch.expm1(-v))


class MembershipFunction(nn.Module):
    """Base class of the membership-function families.

    Subclasses implement :meth:`log_forward`, :meth:`forward`, :meth:`_from_spreads` and
    :meth:`default_range`, and set ``name`` (their key in :data:`MEMBERSHIP_FUNCTIONS`).

    Attributes
    ----------
    n_inputs : int
    n_mfs : int
        Columns of the parameter tensors (the largest MF count when inputs differ).
    """

    name: ClassVar[str] = ""

    def _init_shape(self, t: Tensor) -> None:
        self.n_inputs = int(t.shape[0])
        self.n_mfs = int(t.shape[1])

    # -- construction helpers -------------------------------------------------------------
    @classmethod
    def uniform(
        cls,
        lows: Any,
        highs: Any,
        n_mfs: int | Sequence[int],
        *,
        dtype: torch.dtype | None = None,
        device: torch.device | str | None = None,
    ) -> MembershipFunction:
        """MFs evenly spaced over per-input ranges, neighbours crossing at degree 0.5.

        Parameters
        ----------
        lows, highs : array-like, shape (n_inputs,)
            Per-input ranges (``lows < highs``).
        n_mfs : int or sequence of int
            MFs per input; unequal counts are padded to ``max(n_mfs)`` (see
            :func:`torchanfis.init.uniform_partition`).
        dtype, device : optional
            Default: those of ``lows`` (the default dtype for non-float input).

        Returns
        -------
        MembershipFunction
            Parameters of shape ``(n_inputs, max(n_mfs))``.
        """
        lo, hi = _checks.check_ranges(lows, highs, dtype=dtype, device=device)
        centers, spreads = uniform_partition(lo, hi, n_mfs)
        return cls._uniform_from(centers, spreads, lo, hi, n_mfs)

    @classmethod
    def _uniform_from(cls, centers, spreads, lo, hi, n_mfs) -> MembershipFunction:
        return cls.from_centers_spreads(centers, spreads)

    @classmethod
    def from_centers_spreads(cls, centers: Any, spreads: Any) -> MembershipFunction:
        """Build MFs with the same centres and half-maximum widths as Gaussians.

        Parameters
        ----------
        centers : array-like, shape (n_inputs, n_mfs)
        spreads : array-like, shape (n_inputs, n_mfs)
            Positive Gaussian standard deviations; each family is scaled so that its degree is
            0.5 at ``center +- sqrt(2 ln 2) * spread``.
        """
        c = _checks.check_param_tensor(centers, "centers")
        s = _checks.check_param_tensor(
            spreads, "spreads", shape=tuple(c.shape), positive=True, dtype=c.dtype, device=c.device
        )
        return cls._from_spreads(c, s)

    @classmethod
    def _from_spreads(cls, centers: Tensor, spreads: Tensor) -> MembershipFunction:
        raise NotImplementedError(f"{cls.__name__} cannot be built from centres and spreads")

    # -- evaluation -------------------------------------------------------------------------
    # Kernels work batch-last: xt of shape (n_inputs, N) -> (n_inputs, n_mfs, N). On CPU this
    # layout vectorises along the batch and is several times faster than broadcasting over a
    # trailing axis of length n_mfs; the public methods convert to and from batch-first.
    def _log_t(self, xt: Tensor) -> Tensor:  # pragma: no cover - abstract
        raise NotImplementedError

    def _mu_t(self, xt: Tensor) -> Tensor:
        return self._log_t(xt).exp()

    def _p(self, t: Tensor) -> Tensor:
        """Parameter (n_inputs, n_mfs) -> (n_inputs, n_mfs, 1) for batch-last broadcasting."""
        return t.unsqueeze(-1)

    def _public(self, kernel, x: Tensor) -> Tensor:
        if x.ndim < 1 or x.shape[-1] != self.n_inputs:
            raise ValueError(
                f"x must have shape (..., n_inputs={self.n_inputs}), got {tuple(x.shape)}"
            )
        batch = x.shape[:-1]
        xt = x.reshape(-1, self.n_inputs).T.contiguous()
        out = kernel(xt)  # (n_inputs, n_mfs, N)
        return out.permute(2, 0, 1).reshape(*batch, self.n_inputs, self.n_mfs)

    def log_forward(self, x: Tensor) -> Tensor:
        """Log-degrees, computed in closed form and bounded below by :func:`log_floor`.

        Parameters
        ----------
        x : Tensor, shape (..., n_inputs)

        Returns
        -------
        Tensor, shape (..., n_inputs, n_mfs)
        """
        return self._public(self._log_t, x)

    def forward(self, x: Tensor) -> Tensor:
        """Membership degrees in [0, 1].

        Parameters
        ----------
        x : Tensor, shape (..., n_inputs)

        Returns
        -------
        Tensor, shape (..., n_inputs, n_mfs)
        """
        return self._public(self._mu_t, x)

    def default_range(self) -> Tensor:  # pragma: no cover - abstract
        """Per-input plotting range covering every MF, shape (n_inputs, 2)."""
        raise NotImplementedError

    def extra_repr(self) -> str:
        return f"n_inputs={self.n_inputs}, n_mfs={self.n_mfs}"


class GaussianMF(MembershipFunction):
    """Gaussian MF ``exp(-0.5 ((x - c) / sigma)^2)``.

    ``log_forward`` is the exact ``-0.5 z^2``, clamped at :func:`log_floor` (``z^2`` may
    overflow to ``inf`` only for inputs where the degree is exactly 0 anyway).

    Parameters
    ----------
    centers : array-like, shape (n_inputs, n_mfs)
    sigmas : array-like, shape (n_inputs, n_mfs)
        Strictly positive widths, stored as ``raw_sigmas = softplus^-1(sigmas)``.
    dtype, device : optional
        Default: those of ``centers``.

    Attributes
    ----------
    centers : Parameter, shape (n_inputs, n_mfs)
    raw_sigmas : Parameter, shape (n_inputs, n_mfs)
    sigmas : Tensor, shape (n_inputs, n_mfs)
        ``softplus(raw_sigmas)``.
    """

    name = "gaussian"

    def __init__(self, centers: Any, sigmas: Any, *, dtype=None, device=None) -> None:
        super().__init__()
        c = _checks.check_param_tensor(centers, "centers", dtype=dtype, device=device)
        s = _checks.check_param_tensor(
            sigmas, "sigmas", shape=tuple(c.shape), positive=True, dtype=c.dtype, device=c.device
        )
        self._init_shape(c)
        self.centers = nn.Parameter(c)
        self.raw_sigmas = nn.Parameter(_inv_softplus(s))

    @property
    def sigmas(self) -> Tensor:
        return F.softplus(self.raw_sigmas)

    @classmethod
    def _from_spreads(cls, centers: Tensor, spreads: Tensor) -> GaussianMF:
        return cls(centers, spreads)

    def _log_t(self, xt: Tensor) -> Tensor:
        # -0.5 ((x - c) / s)^2 = k (x - c)^2 with k = -0.5 / s^2 (computed on the small tensor);
        # a square that overflows gives -inf, clamped to the floor (zero gradient there).
        d = xt.unsqueeze(1) - self._p(self.centers)
        k = self._p(-0.5 / self.sigmas.square())
        return (d * d * k).clamp_min(log_floor(d.dtype))

    def default_range(self) -> Tensor:
        c, s = self.centers.detach(), self.sigmas.detach()
        return torch.stack([(c - 3 * s).min(-1).values, (c + 3 * s).max(-1).values], -1)


class BellMF(MembershipFunction):
    """Generalised bell MF ``1 / (1 + |(x - c) / a|^(2 b))`` (Jang's default MF).

    ``log_forward = -softplus(2 b log|z|) = logsigmoid(-2 b log|z|)``, exact and finite for any
    finite input (``|x - c|`` is clamped at ``finfo.tiny`` inside the log, where the gradient is
    zero anyway); ``forward = sigmoid(-2 b log|z|)``.

    Parameters
    ----------
    centers : array-like, shape (n_inputs, n_mfs)
    widths : array-like, shape (n_inputs, n_mfs)
        Half widths ``a > 0`` (degree 0.5 at ``c +- a``), stored as ``raw_widths``.
    slopes : array-like, shape (n_inputs, n_mfs)
        Shape exponents ``b > 0``, stored as ``raw_slopes``.

    Attributes
    ----------
    centers, raw_widths, raw_slopes : Parameter, shape (n_inputs, n_mfs)
    widths, slopes : Tensor
        ``softplus`` of the raw parameters.
    """

    name = "bell"

    def __init__(self, centers: Any, widths: Any, slopes: Any, *, dtype=None, device=None) -> None:
        super().__init__()
        c = _checks.check_param_tensor(centers, "centers", dtype=dtype, device=device)
        kw = dict(shape=tuple(c.shape), positive=True, dtype=c.dtype, device=c.device)
        a = _checks.check_param_tensor(widths, "widths", **kw)
        b = _checks.check_param_tensor(slopes, "slopes", **kw)
        self._init_shape(c)
        self.centers = nn.Parameter(c)
        self.raw_widths = nn.Parameter(_inv_softplus(a))
        self.raw_slopes = nn.Parameter(_inv_softplus(b))

    @property
    def widths(self) -> Tensor:
        return F.softplus(self.raw_widths)

    @property
    def slopes(self) -> Tensor:
        return F.softplus(self.raw_slopes)

    @classmethod
    def _from_spreads(cls, centers: Tensor, spreads: Tensor) -> BellMF:
        return cls(centers, spreads * HWHM_PER_SIGMA, torch.full_like(centers, 2.0))

    def _neg_t(self, xt: Tensor) -> Tensor:
        """``-2 b log|z| = 2 b log a - 2 b log|x - c|``, shape (n_inputs, n_mfs, N)."""
        two_b = 2.0 * self.slopes
        d = xt.unsqueeze(1) - self._p(self.centers)
        log_abs = d.abs().clamp_min(_tiny(d.dtype)).log()
        return torch.addcmul(self._p(two_b * self.widths.log()), log_abs, self._p(-two_b))

    def _log_t(self, xt: Tensor) -> Tensor:
        # log(1 / (1 + e^t)) = logsigmoid(-t), t = 2 b log|z|; the floor only guards absurd b
        return F.logsigmoid(self._neg_t(xt)).clamp_min(log_floor(xt.dtype))

    def _mu_t(self, xt: Tensor) -> Tensor:
        return torch.sigmoid(self._neg_t(xt))

    def default_range(self) -> Tensor:
        c, a = self.centers.detach(), self.widths.detach()
        return torch.stack([(c - 3 * a).min(-1).values, (c + 3 * a).max(-1).values], -1)


class TriangularMF(MembershipFunction):
    """Triangular MF with feet ``a < c`` and peak ``b``: ``max(min((x-a)/(b-a), (c-x)/(c-b)), 0)``.

    Stored as the peak plus two positive half-bases ``b - a = softplus(raw_left)`` and
    ``c - b = softplus(raw_right)``, so ``a < b < c`` holds by construction.

    The degree is exactly 0 outside ``(a, c)``; its log would be ``-inf``. ``log_forward`` therefore
    uses ``log(max(mu, floor))`` with ``floor = finfo(dtype).tiny`` (about ``1.2e-38`` in float32,
    ``2.2e-308`` in float64): rules outside every triangle of an input keep a tiny, equal share,
    so the normalisation never divides by zero, and the ordering of all representable positive
    degrees is preserved. The gradient is zero where the floor is active.

    Parameters
    ----------
    a, b, c : array-like, shape (n_inputs, n_mfs)
        Left foot, peak and right foot, ``a < b < c`` element-wise.
    """

    name = "triangular"

    def __init__(self, a: Any, b: Any, c: Any, *, dtype=None, device=None) -> None:
        super().__init__()
        pk = _checks.check_param_tensor(b, "b", dtype=dtype, device=device)
        kw = dict(shape=tuple(pk.shape), dtype=pk.dtype, device=pk.device)
        lo = _checks.check_param_tensor(a, "a", **kw)
        hi = _checks.check_param_tensor(c, "c", **kw)
        if not bool((lo < pk).all() and (pk < hi).all()):
            raise ValueError("triangular MF parameters must satisfy a < b < c element-wise")
        self._init_shape(pk)
        self.peaks = nn.Parameter(pk)
        self.raw_left = nn.Parameter(_inv_softplus(pk - lo))
        self.raw_right = nn.Parameter(_inv_softplus(hi - pk))

    @property
    def left(self) -> Tensor:
        """Half-base ``b - a``, shape (n_inputs, n_mfs)."""
        return F.softplus(self.raw_left)

    @property
    def right(self) -> Tensor:
        """Half-base ``c - b``, shape (n_inputs, n_mfs)."""
        return F.softplus(self.raw_right)

    @property
    def a(self) -> Tensor:
        return self.peaks - self.left

    @property
    def b(self) -> Tensor:
        return self.peaks

    @property
    def c(self) -> Tensor:
        return self.peaks + self.right

    @property
    def centers(self) -> Tensor:
        return self.peaks

    @classmethod
    def _from_spreads(cls, centers: Tensor, spreads: Tensor) -> TriangularMF:
        half = 2.0 * HWHM_PER_SIGMA * spreads
        return cls(centers - half, centers, centers + half)

    def _mu_t(self, xt: Tensor) -> Tensor:
        d = xt.unsqueeze(1) - self._p(self.peaks)
        one = d.new_ones(())
        rise = torch.addcmul(one, d, self._p(1.0 / self.left))
        fall = torch.addcmul(one, d, self._p(-1.0 / self.right))
        return torch.minimum(rise, fall).clamp_min(0.0)

    def _log_t(self, xt: Tensor) -> Tensor:
        # log(max(degree, finfo.tiny)): the documented floor outside the support
        return self._mu_t(xt).clamp_min(_tiny(xt.dtype)).log()

    def default_range(self) -> Tensor:
        a, c = self.a.detach(), self.c.detach()
        return torch.stack([a.min(-1).values, c.max(-1).values], -1)


class SigmoidMF(MembershipFunction):
    """Sigmoidal MF ``1 / (1 + exp(-s (x - c)))``; ``s > 0`` opens right, ``s < 0`` opens left.

    ``log_forward = logsigmoid(s (x - c))`` (stable), floored at :func:`log_floor`.

    Parameters
    ----------
    centers : array-like, shape (n_inputs, n_mfs)
        Crossover points (degree 0.5).
    slopes : array-like, shape (n_inputs, n_mfs)
        Non-zero slopes (unconstrained parameter; the sign is the direction).
    """

    name = "sigmoid"

    def __init__(self, centers: Any, slopes: Any, *, dtype=None, device=None) -> None:
        super().__init__()
        c = _checks.check_param_tensor(centers, "centers", dtype=dtype, device=device)
        s = _checks.check_param_tensor(
            slopes, "slopes", shape=tuple(c.shape), nonzero=True, dtype=c.dtype, device=c.device
        )
        self._init_shape(c)
        self.centers = nn.Parameter(c)
        self.slopes = nn.Parameter(s)

    @classmethod
    def _uniform_from(cls, centers, spreads, lo, hi, n_mfs) -> SigmoidMF:
        """Crossovers evenly spaced; lower half opens left ("low"), upper half opens right.

        Slope magnitude ``ln(3) / (sqrt(2 ln 2) * spread)``: degree 0.75 one half-spacing past
        the crossover.
        """
        counts = _checks.check_n_mfs(n_mfs, centers.shape[0])
        mag = math.log(3.0) / (HWHM_PER_SIGMA * spreads)
        sign = torch.ones_like(centers)
        for i, n in enumerate(counts):
            k = torch.arange(centers.shape[1], device=centers.device).clamp_max(n - 1)
            sign[i] = torch.where(2 * k < n - 1, -1.0, 1.0).to(centers.dtype)
        return cls(centers, sign * mag)

    def _arg_t(self, xt: Tensor) -> Tensor:
        return (xt.unsqueeze(1) - self._p(self.centers)) * self._p(self.slopes)

    def _log_t(self, xt: Tensor) -> Tensor:
        return F.logsigmoid(self._arg_t(xt)).clamp_min(log_floor(xt.dtype))

    def _mu_t(self, xt: Tensor) -> Tensor:
        return torch.sigmoid(self._arg_t(xt))

    def default_range(self) -> Tensor:
        c, s = self.centers.detach(), self.slopes.detach().abs()
        return torch.stack([(c - 6 / s).min(-1).values, (c + 6 / s).max(-1).values], -1)


#: name -> class registry used by ``ANFIS(mf=...)``
MEMBERSHIP_FUNCTIONS: dict[str, type[MembershipFunction]] = {
    cls.name: cls for cls in (GaussianMF, BellMF, TriangularMF, SigmoidMF)
}
