"""Mode tracking by continuation, the tracked swing mode, residues and root-locus plots.

Picking the electromechanical (EM) mode of a *closed* loop by the largest rotor-angle/speed
participation (:attr:`powersys.modal.ModalResult.em_index`) can pick an exciter-TCSC control mode
when a strong controller mixes the states. The referee-proof definition used here follows the
mode instead: the EM (swing) mode is unambiguous in the *open* loop, and the loop gain is raised
continuously from 0 to 1 while the eigenvalue is followed step by step (a numerical root locus;
Kundur 1994, section 12.5; Rogers 2000, chapter 2).

- :func:`track_modes` follows chosen eigenvalues of any matrix family ``A(alpha)`` with adaptive
  steps, matching modes by the modal assurance criterion (MAC, Allemang 2003) of their right
  eigenvectors plus proximity, with an explicit rule where a complex pair meets the real axis.
- :func:`track_swing_mode` applies it to ``A(alpha) = closed_loop_matrix(plant with alpha B)``.
- :func:`track_sweep` follows modes across the points of a sweep (operating points, e.g. wind
  speeds) with the same matching, refining ambiguous intervals and flagging what stays
  ambiguous; :func:`track_swing_sweep` continues the swing mode of one operating point across
  the sweep, so that neighbouring points report the same branch.
- :func:`residues` / :func:`residue_angle`: the modal residues ``R = C v w B`` and the phase a
  damping controller must supply (Kundur 1994, section 12.5; Rogers 2000).
- :func:`plot_root_locus`, :func:`plot_mode_loci`: matplotlib figures (object-oriented, Agg-safe).

See ``docs/modal.md`` for the definitions and conventions.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import Tensor

from .linear import LinearModel, close_loop
from .modal import (
    ModalResult,
    _match_states,
    _participation,
    damping_ratio,
    modal_analysis,
)
from .objectives import closed_loop_matrix
from .params import finite_real, integer

__all__ = [
    "ModeTrack",
    "track_modes",
    "SwingMode",
    "track_swing_mode",
    "SweepTrack",
    "track_sweep",
    "SwingSweep",
    "track_swing_sweep",
    "residues",
    "residue_angle",
    "plot_root_locus",
    "plot_mode_loci",
]

logger = logging.getLogger(__name__)

Index = int | tuple[int, ...] | None


# --------------------------------------------------------------------------------------------
# generic continuation
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ModeTrack:
    """Eigenvalues of ``A(alpha)`` followed by continuation (returned by :func:`track_modes`).

    Attributes
    ----------
    alpha : Tensor, shape (n_steps,), real
        The accepted continuation parameters, from ``alpha[0]`` (start) to ``alpha[-1]`` (end);
        one grid for the whole batch.
    path : Tensor, shape (..., n_steps, k), complex
        ``path[..., s, j]``: the ``j``-th tracked eigenvalue at ``alpha[s]``.
    vectors : Tensor, shape (..., N, k), complex
        Unit right eigenvectors of the tracked modes at the end.
    mac : Tensor, shape (..., n_steps, k), real
        MAC between the tracked mode's eigenvector before and after each accepted step
        (1 at the start).
    """

    alpha: Tensor
    path: Tensor
    vectors: Tensor
    mac: Tensor

    @property
    def eigenvalue(self) -> Tensor:
        """Tracked eigenvalues at the end, shape (..., k), complex."""
        return self.path[..., -1, :]

    @property
    def start(self) -> Tensor:
        """Tracked eigenvalues at the start, shape (..., k), complex."""
        return self.path[..., 0, :]

    @property
    def batch_shape(self) -> torch.Size:
        """Leading batch shape ``(...)``."""
        return self.path.shape[:-2]

    @property
    def n_steps(self) -> int:
        """Number of accepted continuation points (start included)."""
        return self.alpha.shape[0]


def _check_matrix(A: Any, alpha: float, shape: torch.Size | None,
                  name: str = "matrix_fn") -> Tensor:
    if not isinstance(A, Tensor):
        raise TypeError(f"{name}({alpha:g}) must return a torch.Tensor, got {type(A).__name__}")
    if not A.is_floating_point():
        raise TypeError(f"{name}({alpha:g}) must return a real floating tensor, got {A.dtype}")
    if A.ndim < 2 or A.shape[-1] != A.shape[-2] or A.shape[-1] == 0:
        raise ValueError(
            f"{name}({alpha:g}) must return shape (..., N, N) (square), got {tuple(A.shape)}"
        )
    if shape is not None and A.shape != shape:
        raise ValueError(
            f"{name}({alpha:g}) returned shape {tuple(A.shape)}, but {name} at the start had "
            f"{tuple(shape)}: the shape must not change with alpha"
        )
    if not bool(torch.isfinite(A).all()):
        raise ValueError(f"{name}({alpha:g}) returned NaN or inf entries")
    return A.detach()


def _mac(v: Tensor, V: Tensor) -> Tensor:
    """MAC (..., k, N) between tracked vectors ``v`` (..., N, k) and candidates ``V`` (..., N, N).
    """
    g = (v.conj().transpose(-1, -2) @ V).abs() ** 2
    nv = (v.abs() ** 2).sum(dim=-2).unsqueeze(-1)
    nV = (V.abs() ** 2).sum(dim=-2).unsqueeze(-2)
    return g / (nv * nV)


def _start_indices(start: Any, lam0: Tensor) -> Tensor:
    """Indices (..., k) into the eigenvalues ``lam0`` (..., N) picked by ``start``."""
    batch, n = lam0.shape[:-1], lam0.shape[-1]
    s = start if isinstance(start, Tensor) else torch.as_tensor(np.asarray(start))
    if s.ndim < 1:
        raise ValueError("start must have shape (..., k) (indices or target eigenvalues), "
                         "got a scalar")
    try:
        target_shape = torch.broadcast_shapes(s.shape[:-1], batch)
    except RuntimeError:
        raise ValueError(f"start has shape {tuple(s.shape)}; its leading dims must broadcast "
                         f"with the batch shape {tuple(batch)} of matrix_fn(alpha0)") from None
    if target_shape != batch:
        raise ValueError(f"start has shape {tuple(s.shape)}; its leading dims must broadcast to "
                         f"the batch shape {tuple(batch)}, not beyond")
    k = s.shape[-1]
    if k == 0:
        raise ValueError("start must pick at least one mode (k >= 1)")
    if s.dtype == torch.bool:
        raise TypeError("start must be integer indices or complex/real target eigenvalues")
    if not (s.is_complex() or s.is_floating_point()):
        idx = s.to(device=lam0.device, dtype=torch.int64).expand(*batch, k)
        if bool(((idx < 0) | (idx >= n)).any()):
            raise ValueError(f"start indices must lie in [0, {n}), got {s.tolist()}")
    else:
        t = s.to(device=lam0.device, dtype=lam0.dtype) if s.is_complex() else torch.complex(
            s.to(device=lam0.device, dtype=lam0.real.dtype), torch.zeros((), dtype=lam0.real.dtype,
                                                                         device=lam0.device))
        if not bool(torch.isfinite(t).all()):
            raise ValueError("start target eigenvalues must be finite")
        dist = (lam0.unsqueeze(-2) - t.expand(*batch, k).unsqueeze(-1)).abs()  # (..., k, N)
        idx = dist.argmin(dim=-1)
    srt = idx.sort(dim=-1).values
    if k > 1 and bool((srt[..., 1:] == srt[..., :-1]).any()):
        raise ValueError("start picks the same eigenvalue twice (duplicate indices, or two "
                         "targets nearest to one eigenvalue)")
    return idx


@dataclass(frozen=True)
class _Options:
    mac_min: float
    margin: float
    proximity_weight: float
    symmetry_tol: float
    scale: Tensor | None = None  # (..., N, 1): state weights applied before the MAC
    repeated: bool = False  # accept a match into the eigenspace of a repeated eigenvalue


def _match(lam_cur: Tensor, v_cur: Tensor, pred: Tensor, lam_c: Tensor, V_c: Tensor,
           opt: _Options) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    """Assign every tracked mode to a candidate eigenvalue.

    Returns ``choice`` (..., k) indices into ``lam_c``, ``good`` (..., k) bool (the match of
    each tracked mode is unambiguous), ``mac`` (..., k) of the chosen candidates,
    ``convention`` (...,) bool (the coalescing-pair convention decided a match).
    """
    batch, k, n = lam_cur.shape[:-1], lam_cur.shape[-1], lam_c.shape[-1]
    rdt = lam_c.real.dtype
    eps = torch.finfo(rdt).eps
    scale = torch.clamp(lam_c.abs().amax(dim=-1, keepdim=True), min=1.0)  # (..., 1)
    tol = math.sqrt(eps) * scale
    real_c = lam_c.imag.abs() <= tol  # (..., N)
    # pair relation between candidates: both real, or complex conjugates of each other
    conj = (lam_c.unsqueeze(-1) - lam_c.conj().unsqueeze(-2)).abs() <= tol.unsqueeze(-1)
    pair = (real_c.unsqueeze(-1) & real_c.unsqueeze(-2)) | (conj & ~real_c.unsqueeze(-1))
    pair &= ~torch.eye(n, dtype=torch.bool, device=lam_c.device)

    mac = _mac(v_cur, V_c) if opt.scale is None else _mac(opt.scale * v_cur, opt.scale * V_c)
    rho = torch.maximum((pred - lam_cur).abs(), 1e-3 * torch.clamp(lam_cur.abs(), min=1.0))
    dist = (lam_c.unsqueeze(-2) - pred.unsqueeze(-1)).abs()  # (..., k, N)
    score = mac + opt.proximity_weight * rho.unsqueeze(-1) / (rho.unsqueeze(-1) + dist)

    # tracked modes in priority order: Im descending, then Re descending (the convention below
    # gives the first of a coalescing pair the candidate of larger (Im, Re))
    key = torch.where(lam_cur.imag.abs() <= tol, torch.zeros_like(lam_cur.imag), lam_cur.imag)
    order = torch.argsort(-lam_cur.real, dim=-1, stable=True)
    order = torch.gather(order, -1, torch.argsort(-torch.gather(key, -1, order), dim=-1,
                                                 stable=True))
    taken = torch.zeros(*batch, n, dtype=torch.bool, device=lam_c.device)
    choice = torch.zeros(*batch, k, dtype=torch.int64, device=lam_c.device)
    good_all = torch.ones(*batch, k, dtype=torch.bool, device=lam_c.device)
    convention = torch.zeros(batch, dtype=torch.bool, device=lam_c.device)
    inf = torch.tensor(math.inf, dtype=rdt, device=lam_c.device)
    ckey_im = torch.where(real_c, torch.zeros_like(lam_c.imag), lam_c.imag)
    for r in range(k):
        i = order[..., r : r + 1]  # (..., 1)
        s_i = torch.gather(score, -2, i.unsqueeze(-1).expand(*batch, 1, n)).squeeze(-2)
        m_i = torch.gather(mac, -2, i.unsqueeze(-1).expand(*batch, 1, n)).squeeze(-2)
        d_i = torch.gather(dist, -2, i.unsqueeze(-1).expand(*batch, 1, n)).squeeze(-2)
        best = s_i.argmax(dim=-1, keepdim=True)  # unconstrained best (..., 1)
        partners = torch.gather(pair, -2, best.unsqueeze(-1).expand(*batch, 1, n)).squeeze(-2)
        in_p = (partners & (m_i >= opt.mac_min)) | (
            torch.arange(n, device=lam_c.device) == best)
        # a path cannot cross the real axis without coalescing: no jump to the other half plane
        im_cur = torch.gather(key, -1, i)
        opposite = (torch.sign(ckey_im) * torch.sign(im_cur)) < 0
        allowed = in_p & ~taken & ~opposite
        d_allowed = torch.where(allowed, d_i, inf)
        two = torch.topk(-d_allowed, k=min(2, n), dim=-1).indices  # nearest first
        j1 = two[..., :1]
        d1 = torch.gather(d_allowed, -1, j1)
        if n > 1:
            j2 = two[..., 1:2]
            d2 = torch.gather(d_allowed, -1, j2)
            sep = (torch.gather(lam_c, -1, j1) - torch.gather(lam_c, -1, j2)).abs()
            symmetric = torch.isfinite(d2) & ((d1 - d2).abs() <= opt.symmetry_tol * sep)
            k1 = (torch.gather(ckey_im, -1, j1), torch.gather(lam_c.real, -1, j1))
            k2 = (torch.gather(ckey_im, -1, j2), torch.gather(lam_c.real, -1, j2))
            second_larger = (k2[0] > k1[0]) | ((k2[0] == k1[0]) & (k2[1] > k1[1]))
            j = torch.where(symmetric & second_larger, j2, j1)
            convention |= symmetric.squeeze(-1)
        else:
            j = j1
        # nothing allowed (the match is ambiguous anyway): the best candidate still free, so
        # that an accepted ambiguous match (track_sweep) never takes a candidate twice
        free_best = torch.where(taken, -inf, s_i).argmax(dim=-1, keepdim=True)
        j = torch.where(torch.isfinite(d1), j, free_best)
        s_j = torch.gather(s_i, -1, j)
        rival = torch.where(in_p, -inf, s_i).amax(dim=-1, keepdim=True)
        good = (torch.isfinite(d1) & (torch.gather(m_i, -1, j) >= opt.mac_min)
                & (rival <= s_j - opt.margin)).squeeze(-1)
        good_all.scatter_(-1, i, good.unsqueeze(-1))
        choice.scatter_(-1, i, j)
        taken.scatter_(-1, j, True)
    chosen_mac = torch.gather(mac, -1, choice.unsqueeze(-1)).squeeze(-1)
    return choice, good_all, chosen_mac, convention


def _take_columns(V: Tensor, idx: Tensor) -> Tensor:
    """Columns ``idx`` (..., k) of ``V`` (..., N, M): shape (..., N, k)."""
    return torch.gather(V, -1, idx.unsqueeze(-2).expand(*V.shape[:-1], idx.shape[-1]))


@dataclass
class _Cursor:
    """Where a continuation stands: the tracked modes at the last accepted point."""

    lam: Tensor  # (..., k)
    vec: Tensor  # (..., N, k)
    lam_prev: Tensor | None = None  # the modes one accepted step before (secant prediction)
    h_prev: float | None = None  # the length of that step


@dataclass(frozen=True)
class _Leg:
    """The accepted steps of one :func:`_walk` from ``a0`` to ``a1``."""

    alphas: list[float]  # accepted parameters after a0, the last one a1
    path: list[Tensor]  # (..., k) per accepted parameter
    macs: list[Tensor]  # (..., k) MAC of each accepted step
    choice: Tensor  # (..., k) indices into the eigen-decomposition at a1
    ambiguous: Tensor  # (..., k) bool: a match accepted while ambiguous at the smallest step


def _eigen_tol(lam: Tensor) -> Tensor:
    """``sqrt(eps) max(1, max |lambda|)`` (..., 1): eigenvalues closer than this are equal."""
    return math.sqrt(torch.finfo(lam.real.dtype).eps) * torch.clamp(
        lam.abs().amax(dim=-1, keepdim=True), min=1.0)


def _repeated_match(v: Tensor, lam_c: Tensor, V_c: Tensor, choice: Tensor,
                    opt: _Options) -> Tensor:
    """(..., k) bool: the chosen eigenvalue is repeated and the tracked vector lies in its
    eigenspace.

    Within the eigenspace of a repeated eigenvalue the eigenvectors are an arbitrary basis, so
    no single candidate has a high MAC, yet the eigenvalue is determined. The test is the MAC
    with the subspace ``S`` spanned by the candidates equal to the chosen one (within
    :func:`_eigen_tol`), ``v^H P_S v / v^H v`` with the orthogonal projector ``P_S``: at least
    ``mac_min``, and every candidate outside ``S`` at least ``margin`` below it.
    """
    vs, Vs = (v, V_c) if opt.scale is None else (opt.scale * v, opt.scale * V_c)
    chosen = torch.gather(lam_c, -1, choice)  # (..., k)
    member = (lam_c.unsqueeze(-2) - chosen.unsqueeze(-1)).abs() <= _eigen_tol(lam_c).unsqueeze(-1)
    m = member.to(Vs.dtype)  # (..., k, N)
    gram = Vs.conj().transpose(-1, -2) @ Vs  # (..., N, N)
    proj = Vs.conj().transpose(-1, -2) @ vs  # (..., N, k)
    b = proj.transpose(-1, -2) * m  # (..., k, N): the cluster's part
    G = gram.unsqueeze(-3) * (m.unsqueeze(-1) * m.unsqueeze(-2).conj())  # (..., k, N, N)
    x = (torch.linalg.pinv(G, hermitian=True) @ b.unsqueeze(-1)).squeeze(-1)
    mac_s = (b.conj() * x).sum(dim=-1).real / (vs.abs() ** 2).sum(dim=-2)
    outside = torch.where(member, torch.zeros_like(mac_s).unsqueeze(-1),
                          _mac(vs, Vs)).amax(dim=-1)
    return (member.sum(dim=-1) >= 2) & (mac_s >= opt.mac_min) & (outside <= mac_s - opt.margin)


def _walk(eig_at: Callable[[float], tuple[Tensor, Tensor]], a0: float, a1: float,
          cursor: _Cursor, opt: _Options, h: float, *, hmin: float, hmax: float, grow: float,
          strict: bool) -> _Leg:
    """Continue the modes of ``cursor`` (updated in place) from ``a0`` to ``a1``.

    Steps of ``h`` are halved while a match is ambiguous; a step that would fall below ``hmin``
    raises (``strict``) or is accepted with the best assignment, and then the modes whose match
    was ambiguous are flagged and no longer hold the step back until ``a1``.
    """
    direction = 1.0 if a1 > a0 else -1.0
    shape = cursor.lam.shape
    dev = cursor.lam.device
    active = torch.ones(shape, dtype=torch.bool, device=dev)
    ambiguous = torch.zeros(shape, dtype=torch.bool, device=dev)
    alphas: list[float] = []
    path: list[Tensor] = []
    macs: list[Tensor] = []
    choice = torch.zeros(shape, dtype=torch.int64, device=dev)
    a = a0
    while direction * (a1 - a) > 0:
        remaining = direction * (a1 - a)
        step = remaining if h >= remaining - 1e-9 * max(1.0, abs(a1)) else h
        a_new = a1 if step == remaining else a + direction * step
        lam_c, V_c = eig_at(a_new)
        lam_cur, lam_prev = cursor.lam, cursor.lam_prev
        pred = lam_cur if lam_prev is None else lam_cur + (lam_cur - lam_prev) * (
            step / cursor.h_prev)
        choice, good, mac, convention = _match(lam_cur, cursor.vec, pred, lam_c, V_c, opt)
        if opt.repeated and not bool((good | ~active).all()):
            good = good | _repeated_match(cursor.vec, lam_c, V_c, choice, opt)
        if not bool((good | ~active).all()):
            if h / 2.0 >= hmin:
                h = h / 2.0
                continue
            if strict:
                ok = good.all(dim=-1)
                flat = torch.nonzero(~ok.reshape(-1)).flatten()[:5].tolist()
                bad = [tuple(int(x) for x in np.unravel_index(f, tuple(ok.shape))) for f in flat]
                raise RuntimeError(
                    f"track_modes: tracking failed at alpha = {a:.6g} (no unambiguous match "
                    f"for a step to {a_new:.6g} with the step below min_step = {hmin:g}); "
                    f"ambiguous batch elements (first 5): {bad}"
                )
            ambiguous |= active & ~good
            active &= good
            logger.debug("continuation: ambiguous match accepted at %g (step %g)", a_new, step)
        cursor.lam_prev, cursor.h_prev = lam_cur, step
        cursor.lam = torch.gather(lam_c, -1, choice)
        cursor.vec = _take_columns(V_c, choice)
        a = a_new
        alphas.append(a)
        path.append(cursor.lam)
        macs.append(mac)
        if bool(((mac >= 0.5 * (1.0 + opt.mac_min)) | ~active).all()) and not bool(
                convention.any()):
            h = min(h * grow, hmax)
    return _Leg(alphas=alphas, path=path, macs=macs, choice=choice, ambiguous=ambiguous)


def _check_positive(name: str, value: float) -> float:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite positive number, got {value!r}")
    return float(value)


def track_modes(
    matrix_fn: Callable[[float], Tensor],
    start: Tensor | Sequence[Any],
    *,
    alpha: tuple[float, float] = (0.0, 1.0),
    initial_step: float = 0.02,
    min_step: float = 1e-4,
    max_step: float = 0.02,
    mac_min: float = 0.8,
    margin: float = 0.1,
    proximity_weight: float = 0.5,
    symmetry_tol: float = 0.1,
    grow: float = 1.5,
) -> ModeTrack:
    """Follow chosen eigenvalues of ``A(alpha)`` from ``alpha[0]`` to ``alpha[1]``.

    At every trial step the eigen-decomposition of ``A(alpha + h)`` is computed and each tracked
    mode is matched to the candidate maximising ``score = MAC + proximity_weight * rho / (rho
    + d)``: the modal assurance criterion ``MAC(v_a, v_b) = |v_a^H v_b|^2 / (|v_a|^2 |v_b|^2)``
    between the tracked right eigenvector and the candidate's (Allemang 2003), plus proximity
    to the secant prediction (``d`` the distance, ``rho`` the predicted move). The step is
    accepted when every match of every batch element is unambiguous (chosen MAC ``>= mac_min``
    and every other candidate scoring at least ``margin`` less), else it is halved; after a step
    with every MAC ``>= (1 + mac_min) / 2`` it grows by ``grow`` (up to ``max_step``).

    Coalescing pairs (a complex pair meeting the real axis, or two real modes splitting into a
    pair): there the two eigenvectors become parallel and MAC cannot tell them apart. Candidates
    that are complex conjugates of each other or both real, and whose MAC with the tracked
    vector is ``>= mac_min``, are therefore decided by position: a tracked mode never jumps to
    the other half plane (a path of a real matrix can only leave it through the real axis), the
    nearest candidate to the prediction wins, and where the two nearest are symmetric
    (distances equal within ``symmetry_tol`` times their separation, as at the branch point)
    the tracked mode of larger ``(Im, Re)`` takes the candidate of larger ``(Im, Re)``: the upper
    member of a pair continues as the less damped real mode, and the larger real mode of a pair
    that splits continues as the upper member. Track both members of a pair to follow both
    branches.

    Parameters
    ----------
    matrix_fn : callable
        ``alpha (float) -> Tensor (..., N, N)``, real float32/float64; the shape must not depend
        on ``alpha``. Called under ``torch.no_grad()``; the track is not differentiable.
    start : Tensor or sequence, shape (..., k)
        The modes to follow at ``alpha[0]``: integer indices into
        ``torch.linalg.eigvals(matrix_fn(alpha[0]))`` (LAPACK order), or complex/real target
        values (the nearest eigenvalue is taken). Leading dims broadcast to the batch shape.
    alpha : (float, float), default (0.0, 1.0)
        Start and end of the continuation (either direction).
    initial_step, min_step, max_step : float
        Step control in ``alpha``; tracking fails below ``min_step``. The default ``max_step``
        (0.02: at least 50 steps over ``[0, 1]``) is small enough that on the study plant with
        the grid-side farm a real branch of an overdamped swing pair does not jump onto a
        nearby real farm mode (a step of 0.1 did at 8 m/s with a strong lead-lag, where 0.05
        and everything finer agree).
    mac_min : float in (0, 1), default 0.8
        Smallest MAC accepted for a match.
    margin : float, default 0.1
        Required score lead of the chosen candidate over every candidate outside its
        coalescing pair.
    proximity_weight : float, default 0.5
        Weight of proximity in the score (MAC has weight 1, so proximity alone cannot override a
        clear MAC difference: two modes crossing in frequency keep their identity).
    symmetry_tol : float, default 0.1
        Relative tolerance deciding that two pair candidates are symmetric (branch point).
    grow : float, default 1.5
        Step growth factor after an easy step (> 1).

    Returns
    -------
    ModeTrack
        ``alpha`` (n_steps,), ``path`` (..., n_steps, k), ``eigenvalue`` (..., k), ``vectors``
        (..., N, k), ``mac`` (..., n_steps, k); real/complex dtype of ``matrix_fn``'s output.

    Raises
    ------
    RuntimeError
        When the step falls below ``min_step``; the message names the ``alpha`` where tracking
        failed and the batch elements that were ambiguous.
    ValueError, TypeError
        Bad ``start``, ``alpha`` or step options, or ``matrix_fn`` returning a non-square,
        non-finite or shape-changing tensor.

    Examples
    --------
    >>> import torch
    >>> fn = lambda a: torch.tensor([[0.0, 1.0], [-4.0, -8.0 * a]], dtype=torch.float64)
    >>> tr = track_modes(fn, torch.tensor([2j, -2j]))
    >>> [round(complex(z).real, 4) for z in tr.eigenvalue]  # -4 +- sqrt(12)
    [-0.5359, -7.4641]
    """
    try:
        a0, a1 = (float(x) for x in alpha)
    except (TypeError, ValueError):
        raise ValueError(f"alpha must be a pair (alpha0, alpha1) of numbers, got {alpha!r}"
                         ) from None
    if not (math.isfinite(a0) and math.isfinite(a1)) or a0 == a1:
        raise ValueError(f"alpha must be two different finite numbers, got {alpha!r}")
    h0 = _check_positive("initial_step", initial_step)
    hmin = _check_positive("min_step", min_step)
    hmax = _check_positive("max_step", max_step)
    if not hmin <= h0 <= hmax:
        raise ValueError(f"need min_step <= initial_step <= max_step, got {min_step!r}, "
                         f"{initial_step!r}, {max_step!r}")
    if not 0.0 < mac_min < 1.0:
        raise ValueError(f"mac_min must lie in (0, 1), got {mac_min!r}")
    if not (grow > 1.0 and math.isfinite(grow)):
        raise ValueError(f"grow must be a finite number > 1, got {grow!r}")
    opt = _Options(mac_min=float(mac_min), margin=_check_positive("margin", margin),
                   proximity_weight=_check_positive("proximity_weight", proximity_weight),
                   symmetry_tol=_check_positive("symmetry_tol", symmetry_tol))
    with torch.no_grad():
        A = _check_matrix(matrix_fn(a0), a0, None)
        shape = A.shape
        lam, V = torch.linalg.eig(A)
        idx = _start_indices(start, lam)
        cursor = _Cursor(lam=torch.gather(lam, -1, idx), vec=_take_columns(V, idx))

        def eig_at(a: float) -> tuple[Tensor, Tensor]:
            return torch.linalg.eig(_check_matrix(matrix_fn(a), a, shape))

        leg = _walk(eig_at, a0, a1, cursor, opt, h0, hmin=hmin, hmax=hmax, grow=grow,
                    strict=True)
    logger.debug("track_modes: %d steps from %g to %g, batch %s", 1 + len(leg.alphas), a0, a1,
                 tuple(shape[:-2]))
    return ModeTrack(
        alpha=torch.tensor([a0, *leg.alphas], dtype=A.dtype, device=A.device),
        path=torch.stack([torch.gather(lam, -1, idx), *leg.path], dim=-2),
        vectors=cursor.vec,
        mac=torch.stack([torch.ones(idx.shape, dtype=A.dtype, device=A.device), *leg.macs],
                        dim=-2),
    )


# --------------------------------------------------------------------------------------------
# the swing mode
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class SwingMode:
    """The open-loop electromechanical mode followed to the closed loop (:func:`track_swing_mode`).

    Attributes
    ----------
    eigenvalue : Tensor, shape (...), complex
        The swing mode at ``alpha = 1``: the member with positive imaginary part, or, where the
        pair has become two real modes, the less damped (larger) of them.
    zeta : Tensor, shape (...), real
        Damping ratio of ``eigenvalue`` (1 for a stable overdamped pair).
    freq_hz : Tensor, shape (...), real
        ``|Im eigenvalue| / 2 pi`` (0 when overdamped).
    overdamped : Tensor, shape (...), bool
        The pair is real (two real modes) at ``alpha = 1``.
    coalesced : Tensor, shape (...), bool
        The pair met the real axis somewhere along the path (it may have split again).
    real_modes : Tensor, shape (..., 2), real
        The two real modes (larger first) where overdamped, NaN elsewhere.
    open_loop : Tensor, shape (...), complex
        The swing mode at ``alpha = 0`` (open loop, positive imaginary part).
    path : ModeTrack
        Both members tracked (``k = 2``: the upper one, then its conjugate).
    """

    eigenvalue: Tensor
    zeta: Tensor
    freq_hz: Tensor
    overdamped: Tensor
    coalesced: Tensor
    real_modes: Tensor
    open_loop: Tensor
    path: ModeTrack

    @property
    def batch_shape(self) -> torch.Size:
        """Leading batch shape ``(...)``."""
        return self.eigenvalue.shape

    def _one(self, index: Index) -> tuple[Tensor, ...]:
        if index is None:
            index = ()
        if isinstance(index, (int, np.integer)):
            index = (int(index),)
        if not (isinstance(index, tuple) and len(index) == len(self.batch_shape)):
            raise ValueError(f"index must select one system of the batch shape "
                             f"{tuple(self.batch_shape)}, got index={index!r}")
        for i, size in zip(index, self.batch_shape, strict=True):
            if not -size <= i < size:
                raise ValueError(f"index {index} is out of range for batch shape "
                                 f"{tuple(self.batch_shape)}")
        return (self.eigenvalue[index], self.zeta[index], self.freq_hz[index],
                self.overdamped[index], self.real_modes[index])

    def describe(self, index: Index = None) -> str:
        """One line, e.g. ``"-6.97 ± j5.16 (ζ 0.80, 0.82 Hz)"`` or
        ``"overdamped: real modes -3.98, -6.11"``.

        Parameters
        ----------
        index : int or tuple of int or None
            Which system of the batch; required unless the batch shape is ``()``.
        """
        lam, zeta, f, over, real = self._one(index)
        if bool(over):
            r = real.detach().cpu().double().tolist()
            return f"overdamped: real modes {r[0]:.2f}, {r[1]:.2f}"
        z = complex(lam.detach().cpu().to(torch.complex128))
        return f"{z.real:.2f} ± j{abs(z.imag):.2f} (ζ {float(zeta):.2f}, {float(f):.2f} Hz)"

    def indices_in(self, result: ModalResult) -> Tensor:
        """Indices (..., 2) of the two tracked eigenvalues in ``result.eigenvalues`` (nearest).

        Use them as ``swing_index`` of :func:`powersys.modal.label_modes`; ``result`` must be the
        modal analysis of the closed loop at ``alpha = 1`` with the same batch shape.
        """
        lam = result.eigenvalues.detach()
        end = self.path.eigenvalue.to(lam.dtype)
        if lam.shape[:-1] != end.shape[:-1]:
            raise ValueError(f"result has batch shape {tuple(lam.shape[:-1])}, the swing mode "
                             f"{tuple(end.shape[:-1])}")
        return (lam.unsqueeze(-2) - end.unsqueeze(-1)).abs().argmin(dim=-1)


def _swing_matrix_fn(plant: LinearModel, pss, tcsc) -> Callable[[float], Tensor]:
    def matrix_fn(a: float) -> Tensor:
        scaled = dataclasses.replace(plant, B=plant.B * a)
        return closed_loop_matrix(scaled, pss, tcsc).detach()

    return matrix_fn


def track_swing_mode(
    plant: LinearModel,
    *,
    pss: Any = None,
    tcsc: Any = None,
    em_states: Sequence[str] = ("delta", "omega"),
    min_participation: float = 0.5,
    **track_options: Any,
) -> SwingMode:
    """The open-loop electromechanical mode followed to the closed loop by continuation in gain.

    ``A(alpha) = closed_loop_matrix(plant with B scaled by alpha, pss, tcsc)``: at ``alpha = 0``
    the controllers are decoupled (their poles are the controllers' own) and the plant is open
    loop, where the EM mode is the oscillatory mode with the largest ``em_states``
    participation (Pérez-Arriaga et al. 1982); scaling ``B`` by ``alpha`` scales every loop
    gain by ``alpha``, so ``alpha = 1`` is the closed loop. Both members of the pair are tracked
    with :func:`track_modes` (they may meet the real axis and continue as two real modes).

    Parameters
    ----------
    plant : LinearModel
        The open-loop linearisation (``powersys.linear.linearize(None, op)``), batch ``(...)``.
    pss, tcsc : controller, optional
        As for :func:`powersys.objectives.closed_loop_matrix`; their batch shapes broadcast
        with the plant's.
    em_states : sequence of str, default ("delta", "omega")
        States whose participation picks the open-loop EM mode.
    min_participation : float, default 0.5
        A ``RuntimeWarning`` is emitted where the open-loop EM mode's ``em_states``
        participation is below this (the pick is then not unambiguous).
    **track_options
        Passed to :func:`track_modes` (``initial_step``, ``mac_min``, ...).

    Returns
    -------
    SwingMode
        Batch shape = the broadcast of the plant's and the controllers' batch shapes.
    """
    if not isinstance(plant, LinearModel):
        raise TypeError(f"plant must be a powersys.linear.LinearModel, got {type(plant).__name__}")
    if "alpha" in track_options:
        raise ValueError("alpha is fixed to (0, 1) for the swing mode; use track_modes directly")
    min_participation = finite_real(min_participation, "min_participation")
    if not 0.0 <= min_participation <= 1.0:
        raise ValueError(f"min_participation must lie in [0, 1], got {min_participation!r}")
    matrix_fn = _swing_matrix_fn(plant, pss, tcsc)
    with torch.no_grad():
        A0 = matrix_fn(0.0)
        with warnings.catch_warnings():
            # repeated real poles elsewhere in the plant (e.g. two 1/T = 20 lags) make V
            # ill-conditioned without affecting the simple EM pair, whose participation is
            # checked below
            warnings.filterwarnings("ignore", message="A is close to defective",
                                    category=RuntimeWarning)
            open_loop = modal_analysis(plant.A.detach(), plant.state_names, em_states)
    rows = [plant.state_names.index(s) for s in open_loop.em_states]
    em = open_loop.em_eigenvalue
    part = open_loop._take_em(open_loop.participation[..., rows, :].sum(dim=-2))
    if bool((em.imag <= 0).any()):
        raise ValueError("the open-loop plant has no oscillatory mode to follow as the swing mode")
    if bool((part < min_participation).any()):
        warnings.warn(f"open-loop EM mode: {', '.join(open_loop.em_states)} participation "
                      f"{float(part.min()):.2f} < {min_participation}: the swing mode is not "
                      "unambiguous", RuntimeWarning, stacklevel=2)
    em = em.expand(A0.shape[:-2])
    targets = torch.stack([em, em.conj()], dim=-1)
    track = track_modes(matrix_fn, targets, **track_options)
    return _swing_from_track(track)


def _swing_from_track(track: ModeTrack) -> SwingMode:
    path = track.path
    rdt = path.real.dtype
    tol = math.sqrt(torch.finfo(rdt).eps) * torch.clamp(path.abs().amax(dim=(-1, -2)), min=1.0)
    real_along = (path.imag.abs() <= tol[..., None, None]).all(dim=-1)  # (..., n_steps)
    end = track.eigenvalue  # (..., 2)
    overdamped = real_along[..., -1]
    coalesced = real_along.any(dim=-1)
    upper = torch.where(end[..., 0].imag >= end[..., 1].imag, end[..., 0], end[..., 1])
    larger = torch.where(end[..., 0].real >= end[..., 1].real, end[..., 0], end[..., 1])
    eig = torch.where(overdamped, torch.complex(larger.real, torch.zeros_like(larger.real)),
                      upper)
    real_sorted = end.real.sort(dim=-1, descending=True).values
    nan = torch.full_like(real_sorted, math.nan)
    return SwingMode(
        eigenvalue=eig,
        zeta=damping_ratio(eig.unsqueeze(-1)).squeeze(-1),
        freq_hz=eig.imag.abs() / (2 * math.pi),
        overdamped=overdamped,
        coalesced=coalesced,
        real_modes=torch.where(overdamped.unsqueeze(-1), real_sorted, nan),
        open_loop=track.start[..., 0],
        path=track,
    )


# --------------------------------------------------------------------------------------------
# continuation across operating points (a sweep)
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class SweepTrack:
    """Modes followed across the points of a sweep (returned by :func:`track_sweep`).

    Per-point values refer to the interval between the point and its neighbour towards the
    ``anchor`` (the point the continuation started from); at the anchor they are trivial.

    Attributes
    ----------
    points : Tensor, shape (n_points,), real
        The sweep parameter (e.g. wind speed), in the order given.
    eigenvalue : Tensor, shape (..., n_points, k), complex
        ``eigenvalue[..., p, j]``: the ``j``-th tracked mode at ``points[p]``.
    damping : Tensor, shape (..., n_points, k), real
        ``zeta = -Re / |lambda|``.
    frequency_hz : Tensor, shape (..., n_points, k), real
        ``|Im lambda| / 2 pi``.
    rotor_participation : Tensor or None, shape (..., n_points, k), real
        The summed participation of the rotor states (None without ``state_names``).
    mac : Tensor, shape (..., n_points, k), real
        MAC between the mode's right eigenvectors at the point and at its anchor-side
        neighbour (1 at the anchor).
    ambiguous : Tensor, shape (..., n_points, k), bool
        The match into this point stayed ambiguous at the smallest step (flagged: the mode may
        have changed branch here).
    crossed : Tensor, shape (..., n_points, k), bool
        On the way into this point a chosen candidate was not the eigenvalue nearest the
        mode's previous value: tracking by the nearest eigenvalue would have changed branch
        here (two modes crossed, an avoided crossing narrower than the step was passed by
        eigenvector character, or a pair met the real axis).
    n_steps : Tensor, shape (n_points,), int64
        Accepted continuation steps into each point (1: the neighbours matched directly; more:
        the interval was refined; 0 at the anchor).
    vectors : Tensor, shape (..., n_points, N, k), complex
        Unit right eigenvectors of the tracked modes.
    anchor : int
        Index of the starting point.
    rotor_states : tuple of str
        The states summed into ``rotor_participation`` (empty without ``state_names``).
    path : ModeTrack
        Every accepted continuation point (sweep points and refinements) in the order of
        ``points``: ``alpha`` the parameter, ``path`` (..., n_fine, k), ``mac`` of each step,
        ``vectors`` at the last point.
    """

    points: Tensor
    eigenvalue: Tensor
    damping: Tensor
    frequency_hz: Tensor
    rotor_participation: Tensor | None
    mac: Tensor
    ambiguous: Tensor
    crossed: Tensor
    n_steps: Tensor
    vectors: Tensor
    anchor: int
    rotor_states: tuple[str, ...]
    path: ModeTrack

    @property
    def batch_shape(self) -> torch.Size:
        """Leading batch shape ``(...)``."""
        return self.eigenvalue.shape[:-2]

    @property
    def n_points(self) -> int:
        """Number of sweep points."""
        return self.points.shape[0]

    def ambiguous_points(self) -> list[float]:
        """The sweep parameters where any tracked mode of any batch element was flagged."""
        flagged = self.ambiguous.reshape(-1, self.n_points, self.eigenvalue.shape[-1])
        hit = flagged.any(dim=-1).any(dim=0)
        return [float(p) for p in self.points[hit.to(self.points.device)].tolist()]


def _sweep_points(points: Any, n: int | None) -> Tensor:
    """``points`` as a float64 CPU tensor (n_points,), checked (``n``: the expected length)."""
    try:
        p = torch.as_tensor(np.asarray(points.detach().cpu() if isinstance(points, Tensor)
                                       else points, dtype=float))
    except (TypeError, ValueError):
        raise ValueError(f"points must be a 1-D sequence of numbers, got {points!r}") from None
    if p.ndim != 1 or (n is not None and p.shape[0] != n):
        want = "(n_points,)" if n is None else f"(n_points,) = ({n},)"
        raise ValueError(f"points must have shape {want}, got {tuple(p.shape)}")
    if p.shape[0] < 2:
        raise ValueError(f"points must hold at least 2 sweep points, got {p.shape[0]}")
    if not bool(torch.isfinite(p).all()):
        raise ValueError("points must be finite")
    d = p[1:] - p[:-1]
    if not (bool((d > 0).all()) or bool((d < 0).all())):
        raise ValueError("points must be strictly increasing or strictly decreasing")
    return p


def _sweep_matrices(matrices: Any, points: Any) -> tuple[Tensor, Tensor]:
    """The sweep's matrices (..., n_points, N, N) and points (n_points,) in their dtype."""
    if callable(matrices) and not isinstance(matrices, Tensor):
        if points is None:
            raise ValueError("points must be given when matrices is a callable")
        p = _sweep_points(points, None)
        mats: list[Tensor] = []
        for x in p.tolist():
            mats.append(_check_matrix(matrices(x), x, mats[0].shape if mats else None,
                                      name="matrices"))
        A = torch.stack(mats, dim=-3)
    else:
        if not isinstance(matrices, Tensor):
            raise TypeError(f"matrices must be a torch.Tensor (..., n_points, N, N) or a "
                            f"callable, got {type(matrices).__name__}")
        if not matrices.is_floating_point():
            raise TypeError(f"matrices must be a real floating tensor, got {matrices.dtype}")
        if matrices.ndim < 3 or matrices.shape[-1] != matrices.shape[-2] or (
                matrices.shape[-1] == 0):
            raise ValueError(f"matrices must have shape (..., n_points, N, N) (square), got "
                             f"{tuple(matrices.shape)}")
        if matrices.shape[-3] < 2:
            raise ValueError(f"matrices must hold at least 2 sweep points, got "
                             f"{matrices.shape[-3]}")
        if not bool(torch.isfinite(matrices).all()):
            raise ValueError("matrices must be finite, got NaN or inf entries")
        A = matrices.detach()
        n = A.shape[-3]
        p = torch.arange(n, dtype=torch.float64) if points is None else _sweep_points(points, n)
    return A, p.to(dtype=A.dtype, device=A.device)


def _state_weights(state_scale: Tensor | str | None, V: Tensor) -> Tensor | None:
    """The MAC weights (..., N, 1) of ``state_scale`` (V: the anchor's eigenvectors)."""
    if state_scale is None:
        return None
    if isinstance(state_scale, str):
        if state_scale != "equilibrate":
            raise ValueError(f"state_scale must be 'equilibrate', a tensor (..., N) or None, "
                             f"got {state_scale!r}")
        rows = torch.linalg.vector_norm(V, dim=-1, keepdim=True)  # (..., N, 1)
        return 1.0 / torch.clamp(rows, min=torch.finfo(rows.dtype).tiny)
    d = torch.as_tensor(state_scale, device=V.device)
    if d.is_complex() or not (d.is_floating_point() or d.dtype in (torch.int32, torch.int64)):
        raise ValueError(f"state_scale must be real, got dtype {d.dtype}")
    d = d.to(V.real.dtype)
    if d.ndim < 1 or d.shape[-1] != V.shape[-1]:
        raise ValueError(f"state_scale must have shape (..., N = {V.shape[-1]}), got "
                         f"{tuple(d.shape)}")
    if not bool((torch.isfinite(d) & (d > 0)).all()):
        raise ValueError("state_scale must be finite and positive")
    try:
        return d.expand(*V.shape[:-1]).unsqueeze(-1)
    except RuntimeError:
        raise ValueError(f"state_scale has shape {tuple(d.shape)}, which does not broadcast "
                         f"to the batch (..., N) = {tuple(V.shape[:-1])}") from None


def _neighbour_mac(vec: Tensor, nb: Tensor) -> Tensor:
    """MAC (..., n_points, k) of ``vec`` (..., n_points, N, k) with its points ``nb``."""
    other = vec.index_select(-3, nb)
    g = (other.conj() * vec).sum(dim=-2).abs() ** 2
    return g / ((vec.abs() ** 2).sum(dim=-2) * (other.abs() ** 2).sum(dim=-2))


def track_sweep(
    matrices: Tensor | Callable[[float], Tensor],
    points: Tensor | Sequence[float] | None = None,
    start: Tensor | Sequence[Any] | None = None,
    *,
    matrix_fn: Callable[[float], Tensor] | None = None,
    anchor: int = 0,
    state_names: Sequence[str] | None = None,
    rotor_states: Sequence[str] = ("delta", "omega"),
    state_scale: Tensor | str | None = "equilibrate",
    max_halvings: int = 10,
    mac_min: float = 0.8,
    margin: float = 0.1,
    proximity_weight: float = 0.5,
    symmetry_tol: float = 0.1,
    grow: float = 1.5,
) -> SweepTrack:
    """Follow modes across the points of a sweep (operating points, e.g. wind speeds).

    From the ``anchor`` point the continuation of :func:`track_modes` runs to the last point
    and back to the first: each tracked mode is matched to the eigenvalue of the neighbouring
    point with the largest ``MAC + proximity_weight * rho / (rho + d)`` (the modal assurance
    criterion of the right eigenvectors, Allemang 2003, plus proximity to the secant
    prediction). Neighbours are first matched directly (one batched eigen-decomposition of
    all the points); where a match is ambiguous (chosen MAC below ``mac_min``, or another
    candidate within ``margin`` of its score) the interval is refined by halving the step in
    the sweep parameter, down to ``1 / 2**max_halvings`` of the interval. A match still
    ambiguous there is accepted with the best assignment and flagged (``ambiguous``); that mode
    then no longer holds the step back until the next point. Coalescing pairs follow the
    convention of :func:`track_modes`.

    Parameters
    ----------
    matrices : Tensor, shape (..., n_points, N, N), or callable
        The state matrices at the sweep points (real float32/float64), or ``p (float) ->
        Tensor (..., N, N)`` evaluated at ``points``.
    points : Tensor or sequence, shape (n_points,), optional
        The sweep parameter, strictly monotonic (default ``0, 1, ...`` for a tensor; required
        for a callable).
    start : Tensor or sequence, shape (..., k), optional
        The modes to follow at ``points[anchor]``: integer indices into
        ``torch.linalg.eigvals`` of that matrix (LAPACK order) or target eigenvalues (the
        nearest is taken), as for :func:`track_modes`. Default: every mode (``k = N``).
    matrix_fn : callable, optional
        ``p -> Tensor (..., N, N)`` for the parameters between two points of a tensor
        ``matrices`` (e.g. linearise the plant there). Default: the straight line between the
        two neighbouring matrices (a homotopy that joins them; exact for ``A`` affine in
        ``p``). Ignored for a callable ``matrices``.
    anchor : int, default 0
        Index of the point where ``start`` picks the modes (negative counts from the end).
    state_names : sequence of str, optional
        Names of the ``N`` states; with them the rotor participation is reported.
    rotor_states : sequence of str, default ("delta", "omega")
        The rotor states (matched exactly, else as ``"<device>.<state>"``: every machine of
        a network model), whose participation factors are summed.
    state_scale : "equilibrate", Tensor of shape (..., N), or None
        Weights ``d`` of the states in the MAC, ``MAC(d * v_a, d * v_b)``, fixed over the
        sweep. The MAC of raw state vectors depends on the states' units: in the study plant
        the exciter voltage dominates every eigenvector and all MACs are near 1.
        ``"equilibrate"`` (default): ``d_k = 1 / ||V_k,:||`` from the unit right eigenvectors
        ``V`` at the anchor (every state row of ``diag(d) V`` of unit norm: the diagonal
        scaling that brings ``V`` nearest to orthogonal within ``sqrt(N)``, van der Sluis
        1969). None: raw state vectors (as :func:`track_modes`).
    max_halvings : int, default 10
        The deepest refinement of an interval.
    mac_min, margin, proximity_weight, symmetry_tol, grow
        As for :func:`track_modes`.

    Returns
    -------
    SweepTrack
        Per point: ``eigenvalue``, ``damping``, ``frequency_hz``, ``rotor_participation``,
        ``mac`` with the neighbour, ``ambiguous`` and ``crossed`` flags, shape (..., n_points,
        k); the complex/real dtype of the matrices.

    Raises
    ------
    ValueError
        Bad ``matrices`` (shape, non-finite), ``points`` (shape, not monotonic), ``start``,
        ``anchor``, ``state_names``, ``rotor_states`` or options; each message names the
        argument.
    TypeError
        ``matrices`` neither a real floating tensor nor a callable.

    Examples
    --------
    >>> import torch
    >>> def A(p):  # two oscillators whose frequencies cross at p = 1
    ...     return torch.tensor([[-0.5, 1 + p, 0, 0], [-1 - p, -0.5, 0, 0],
    ...                          [0, 0, -0.6, 3 - p], [0, 0, p - 3, -0.6]], dtype=torch.float64)
    >>> tr = track_sweep(A, [0.0, 0.5, 1.5, 2.0], start=torch.tensor([-0.5 + 1j]))
    >>> [round(complex(z).imag, 3) for z in tr.eigenvalue[:, 0]]  # not the nearest: 2.5 -> 1.5
    [1.0, 1.5, 2.5, 3.0]
    """
    A, p = _sweep_matrices(matrices, points)
    n_points, N = A.shape[-3], A.shape[-1]
    anchor = integer(anchor, "anchor", -n_points, n_points - 1) % n_points
    max_halvings = integer(max_halvings, "max_halvings", 0, 50)
    if not 0.0 < mac_min < 1.0:
        raise ValueError(f"mac_min must lie in (0, 1), got {mac_min!r}")
    if not (grow > 1.0 and math.isfinite(grow)):
        raise ValueError(f"grow must be a finite number > 1, got {grow!r}")
    opt = _Options(mac_min=float(mac_min), margin=_check_positive("margin", margin),
                   proximity_weight=_check_positive("proximity_weight", proximity_weight),
                   symmetry_tol=_check_positive("symmetry_tol", symmetry_tol))
    rows: list[int] = []
    states: tuple[str, ...] = ()
    if state_names is not None:
        if isinstance(state_names, str) or not isinstance(state_names, Sequence) or not all(
                isinstance(s, str) for s in state_names):
            raise ValueError("state_names must be a sequence of str")
        names = tuple(state_names)
        if len(names) != N:
            raise ValueError(f"state_names has {len(names)} names, but the matrices have N = "
                             f"{N} states")
        states = _match_states(names, rotor_states, "rotor_states")
        rows = [names.index(s) for s in states]
    pts = p.tolist()
    between = matrix_fn if (matrix_fn is not None and not callable(matrices)) else (
        matrices if callable(matrices) else None)
    if between is not None and not callable(between):
        raise ValueError(f"matrix_fn must be a callable p -> Tensor (..., N, N), got "
                         f"{type(between).__name__}")

    with torch.no_grad():
        lam_all, V_all = torch.linalg.eig(A)  # one batched decomposition of every point
        batch = A.shape[:-3]
        if start is None:
            idx0 = torch.arange(N, device=A.device).expand(*batch, N)
        else:
            idx0 = _start_indices(start, lam_all[..., anchor, :])
        k = idx0.shape[-1]
        opt = dataclasses.replace(opt, repeated=True,
                                  scale=_state_weights(state_scale, V_all[..., anchor, :, :]))
        cols: list[Tensor | None] = [None] * n_points
        cols[anchor] = idx0
        ambiguous = [torch.zeros(*batch, k, dtype=torch.bool, device=A.device)
                     for _ in range(n_points)]
        n_steps = [0] * n_points
        fine: dict[int, tuple[list[float], list[Tensor], list[Tensor]]] = {}

        def eig_between(i: int, j: int) -> Callable[[float], tuple[Tensor, Tensor]]:
            def eig_at(a: float) -> tuple[Tensor, Tensor]:
                if a == pts[j]:
                    return lam_all[..., j, :], V_all[..., j, :, :]
                if between is not None:
                    M = _check_matrix(between(a), a, A.shape[:-3] + A.shape[-2:],
                                      name="matrix_fn")
                else:
                    t = (a - pts[i]) / (pts[j] - pts[i])
                    M = torch.lerp(A[..., i, :, :], A[..., j, :, :], t)
                return torch.linalg.eig(M)

            return eig_at

        for forward in (True, False):  # anchor -> last point, then anchor -> first point
            cursor = _Cursor(lam=torch.gather(lam_all[..., anchor, :], -1, idx0),
                             vec=_take_columns(V_all[..., anchor, :, :], idx0))
            for i in (range(anchor, n_points - 1) if forward else range(anchor, 0, -1)):
                j = i + 1 if forward else i - 1
                h = abs(pts[j] - pts[i])
                leg = _walk(eig_between(i, j), pts[i], pts[j], cursor, opt, h,
                            hmin=h / 2.0**max_halvings, hmax=h, grow=grow, strict=False)
                cols[j] = leg.choice
                ambiguous[j] = leg.ambiguous
                n_steps[j] = len(leg.alphas)
                fine[j] = (leg.alphas, leg.path, leg.macs)

        col = torch.stack([c for c in cols if c is not None], dim=-2)  # (..., n_points, k)
        eig = torch.gather(lam_all, -1, col)
        vec = torch.gather(V_all, -1, col.unsqueeze(-2).expand(*batch, n_points, N, k))
        nb = torch.tensor([i - 1 if i > anchor else (i + 1 if i < anchor else i)
                           for i in range(n_points)], device=A.device)
        mac = _neighbour_mac(vec if opt.scale is None else opt.scale.unsqueeze(-3) * vec, nb)
        mac[..., anchor, :] = 1.0
        # where a nearest-eigenvalue tracker on the points would have gone instead
        prev = eig.index_select(-2, nb)  # (..., n_points, k)
        near = (lam_all.unsqueeze(-2) - prev.unsqueeze(-1)).abs().argmin(dim=-1)
        crossed = (torch.gather(lam_all, -1, near) - eig).abs() > _eigen_tol(lam_all)
        rotor = None
        if rows:
            try:
                left = torch.linalg.inv(V_all)
            except RuntimeError as exc:  # torch.linalg.LinAlgError subclasses RuntimeError
                raise ValueError("a matrix of the sweep is defective (singular eigenvector "
                                 "matrix): participation factors are undefined") from exc
            part = _participation(V_all, left)[..., rows, :].sum(dim=-2)
            rotor = torch.gather(part, -1, col)
        path = _fine_path(fine, anchor, n_points, pts, eig, vec)
        ambiguous_t = torch.stack(ambiguous, dim=-2)
    if bool(ambiguous_t.any()):
        logger.warning("track_sweep: the match stayed ambiguous at the smallest step (1/%d of "
                       "the interval) into the points %s", 2**max_halvings,
                       [pts[i] for i in range(n_points) if bool(ambiguous_t[..., i, :].any())])
    logger.debug("track_sweep: %d points, %d modes, %d continuation steps, batch %s",
                 n_points, k, sum(n_steps), tuple(batch))
    return SweepTrack(
        points=p, eigenvalue=eig, damping=damping_ratio(eig),
        frequency_hz=eig.imag.abs() / (2 * math.pi), rotor_participation=rotor, mac=mac,
        ambiguous=ambiguous_t, crossed=crossed,
        n_steps=torch.tensor(n_steps, dtype=torch.int64, device=A.device), vectors=vec,
        anchor=anchor, rotor_states=states, path=path,
    )


def _fine_path(fine: dict[int, tuple[list[float], list[Tensor], list[Tensor]]], anchor: int,
               n_points: int, pts: list[float], eig: Tensor, vec: Tensor) -> ModeTrack:
    """The accepted continuation points of every interval, in the order of the points."""
    alphas, path, macs = [pts[anchor]], [eig[..., anchor, :]], [
        torch.ones(eig[..., anchor, :].shape, dtype=eig.real.dtype, device=eig.device)]
    for j in range(anchor + 1, n_points):  # forwards: each interval in its own order
        a, z, m = fine[j]
        alphas += a
        path += z
        macs += m
    for j in range(anchor - 1, -1, -1):  # backwards: prepend, reversed
        a, z, m = fine[j]
        alphas = a[::-1] + alphas
        path = z[::-1] + path
        macs = m[::-1] + macs
    return ModeTrack(alpha=torch.tensor(alphas, dtype=eig.real.dtype, device=eig.device),
                     path=torch.stack(path, dim=-2), vectors=vec[..., -1, :, :],
                     mac=torch.stack(macs, dim=-2))


@dataclass(frozen=True, eq=False)
class SwingSweep:
    """The swing mode followed across a sweep of operating points (:func:`track_swing_sweep`).

    Attributes
    ----------
    points : Tensor, shape (n_points,), real
        The sweep parameter.
    eigenvalue : Tensor, shape (..., n_points), complex
        The swing mode at each point: the tracked member with positive imaginary part, or,
        where the pair is two real modes, the less damped (larger) one.
    zeta : Tensor, shape (..., n_points), real
    freq_hz : Tensor, shape (..., n_points), real
    overdamped : Tensor, shape (..., n_points), bool
        Both tracked members are real.
    rotor_participation : Tensor, shape (..., n_points), real
        The rotor states' share of ``eigenvalue``'s mode.
    ambiguous : Tensor, shape (..., n_points), bool
        Either member's match into the point stayed ambiguous (:class:`SweepTrack`).
    branch_switch : Tensor, shape (..., n_points), bool
        The per-point loop-gain continuation (:func:`track_swing_mode` at that operating point
        alone, ``gain_track``) ends on another eigenvalue than this sweep continuation.
    gain_track : SwingMode
        :func:`track_swing_mode` at every point, batch ``(..., n_points)``.
    track : SweepTrack
        Both members followed across the sweep (``k = 2``).
    """

    points: Tensor
    eigenvalue: Tensor
    zeta: Tensor
    freq_hz: Tensor
    overdamped: Tensor
    rotor_participation: Tensor
    ambiguous: Tensor
    branch_switch: Tensor
    gain_track: SwingMode
    track: SweepTrack

    @property
    def batch_shape(self) -> torch.Size:
        """Leading batch shape ``(...)`` (without the sweep)."""
        return self.eigenvalue.shape[:-1]

    def describe(self, point: int, index: Index = None) -> str:
        """One line for one point, e.g. ``"-8.11 ± j4.27 (ζ 0.88, 0.68 Hz, rotor 0.21)"``.

        Parameters
        ----------
        point : int
            Index into ``points``.
        index : int or tuple of int or None
            Which system of the batch; required unless the batch shape is ``()``.
        """
        idx = () if index is None else ((int(index),) if isinstance(index, (int, np.integer))
                                        else tuple(index))
        if len(idx) != len(self.batch_shape):
            raise ValueError(f"index must select one system of the batch shape "
                             f"{tuple(self.batch_shape)}, got index={index!r}")
        n = self.points.shape[0]
        point = integer(point, "point", -n, n - 1)
        at = (*idx, point)
        z = complex(self.eigenvalue[at].detach().cpu().to(torch.complex128))
        rotor = float(self.rotor_participation[at])
        if bool(self.overdamped[at]):
            pair = self.track.eigenvalue[at].real.detach().cpu().double().sort(
                descending=True).values.tolist()
            text = f"overdamped: real modes {pair[0]:.2f}, {pair[1]:.2f} (rotor {rotor:.2f})"
        else:
            text = (f"{z.real:.2f} ± j{abs(z.imag):.2f} (ζ {float(self.zeta[at]):.2f}, "
                    f"{float(self.freq_hz[at]):.2f} Hz, rotor {rotor:.2f})")
        return text + (" [ambiguous]" if bool(self.ambiguous[at]) else "")


def track_swing_sweep(
    plant: LinearModel,
    points: Tensor | Sequence[float],
    *,
    pss: Any = None,
    tcsc: Any = None,
    anchor: int = 0,
    plant_at: Callable[[float], LinearModel] | None = None,
    rotor_states: Sequence[str] = ("delta", "omega"),
    **sweep_options: Any,
) -> SwingSweep:
    """The swing mode of the closed loop followed across a sweep of operating points.

    At the ``anchor`` point the swing mode is the open-loop electromechanical mode followed
    in loop gain to the closed loop (:func:`track_swing_mode`); from there both members of the
    pair are followed across the closed-loop matrices of the sweep with :func:`track_sweep`,
    so that neighbouring points report the same branch. :func:`track_swing_mode` is also run
    at every point on its own (``gain_track``); ``branch_switch`` marks the points where the
    two definitions disagree (the per-point loop-gain continuation passed another side of a
    control mode there).

    Parameters
    ----------
    plant : LinearModel
        The open-loop linearisations at the sweep points, batch ``(..., n_points)`` (the sweep
        on the last batch axis).
    points : Tensor or sequence, shape (n_points,)
        The sweep parameter (e.g. the wind speeds the plant was linearised at).
    pss, tcsc : controller, optional
        As for :func:`powersys.linear.close_loop`; their batch shapes broadcast with the
        plant's to ``(..., n_points)``.
    anchor : int, default 0
        The point where the swing mode is identified by the loop-gain continuation; choose
        one where the open-loop pick is unambiguous and the closed-loop mode is clearly
        rotor-dominated.
    plant_at : callable, optional
        ``p -> LinearModel`` (batch ``(...)``) for the parameters between two points, used to
        refine an ambiguous interval (e.g. ``lambda v: linearize(None, operating_point(case,
        P=0.9, Vt=1.0, wind_speed=v))``). Default: the straight line between the neighbouring
        closed-loop matrices.
    rotor_states : sequence of str, default ("delta", "omega")
        The rotor states whose participation is reported (and that pick the open-loop mode).
    **sweep_options
        Passed to :func:`track_sweep` (``max_halvings``, ``mac_min``, ...).

    Returns
    -------
    SwingSweep
        Batch shape ``(...)``, one value per point.

    Raises
    ------
    TypeError
        ``plant`` not a :class:`LinearModel`.
    ValueError
        The plant's last batch axis not ``len(points)``, or bad arguments of
        :func:`track_sweep` (named).
    """
    if not isinstance(plant, LinearModel):
        raise TypeError(f"plant must be a powersys.linear.LinearModel, got {type(plant).__name__}")
    for key in ("start", "matrix_fn", "state_names", "anchor"):
        if key in sweep_options:
            raise ValueError(f"{key} is set by track_swing_sweep; use track_sweep directly")
    n_points = len(points)
    anchor = integer(anchor, "anchor", -n_points, n_points - 1) % n_points
    if plant.A.ndim < 3 or plant.A.shape[-3] != n_points:
        raise ValueError(f"plant must have the sweep on its last batch axis: points has "
                         f"{n_points} entries, plant.A has shape {tuple(plant.A.shape)}")
    with torch.no_grad():
        loop = close_loop(plant, pss, tcsc)
        A = loop.A.detach()
        if A.shape[-3] != n_points:
            raise ValueError(f"the controllers' batch shapes must broadcast with the plant's "
                             f"to (..., n_points = {n_points}); the closed loop has "
                             f"{tuple(A.shape[:-2])}")
        gain = track_swing_mode(plant, pss=pss, tcsc=tcsc, em_states=rotor_states)
        start = gain.path.eigenvalue.expand(*A.shape[:-2], 2).select(-2, anchor)
        fn = None if plant_at is None else (
            lambda p: close_loop(plant_at(p), pss, tcsc).A.detach())
        track = track_sweep(A, points, start, matrix_fn=fn, anchor=anchor,
                            state_names=loop.state_names, rotor_states=rotor_states,
                            **sweep_options)
    end = track.eigenvalue  # (..., n_points, 2)
    tol = math.sqrt(torch.finfo(end.real.dtype).eps) * torch.clamp(
        end.abs().amax(dim=-1), min=1.0)
    overdamped = (end.imag.abs() <= tol.unsqueeze(-1)).all(dim=-1)
    upper = torch.where(end[..., 0].imag >= end[..., 1].imag, 0, 1)
    larger = torch.where(end[..., 0].real >= end[..., 1].real, 0, 1)
    member = torch.where(overdamped, larger, upper).unsqueeze(-1)
    eig = torch.gather(end, -1, member).squeeze(-1)
    eig = torch.where(overdamped, torch.complex(eig.real, torch.zeros_like(eig.real)), eig)
    rotor = torch.gather(track.rotor_participation, -1, member).squeeze(-1)
    switch = (gain.eigenvalue.expand(eig.shape) - eig).abs() > tol
    return SwingSweep(
        points=track.points, eigenvalue=eig, zeta=damping_ratio(eig.unsqueeze(-1)).squeeze(-1),
        freq_hz=eig.imag.abs() / (2 * math.pi), overdamped=overdamped, rotor_participation=rotor,
        ambiguous=track.ambiguous.any(dim=-1), branch_switch=switch, gain_track=gain,
        track=track,
    )


# --------------------------------------------------------------------------------------------
# residues
# --------------------------------------------------------------------------------------------
def _nearest_eigvec(M: Tensor, mode: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    lam, V = torch.linalg.eig(M)
    idx = (lam - mode.unsqueeze(-1)).abs().argmin(dim=-1, keepdim=True)
    vec = torch.gather(V, -1, idx.unsqueeze(-2).expand(*V.shape[:-1], 1)).squeeze(-1)
    return torch.gather(lam, -1, idx).squeeze(-1), vec, lam


def residues(A: Tensor, B: Tensor, C: Tensor, mode: Tensor | complex) -> Tensor:
    """Modal residues ``R = C v w B`` of one mode for every input/output pair.

    With the right eigenvector ``v`` (``A v = lambda v``) and the left one ``w`` (``w A =
    lambda w``) scaled so that ``w v = 1``, the transfer function ``C (sI - A)^{-1} B`` has the
    partial-fraction term ``R / (s - lambda)`` (Kundur 1994, section 12.5; Rogers 2000,
    chapter 4). For feedback ``u = K H(s) y`` (the positive-feedback convention of
    :func:`powersys.objectives.closed_loop_matrix`) the eigenvalue moves by
    ``d lambda = R_ij H_ji(lambda) dK`` to first order.

    Parameters
    ----------
    A : Tensor, shape (..., n, n), real
    B : Tensor, shape (..., n, n_in), real
    C : Tensor, shape (..., n_out, n), real
    mode : Tensor, shape (...), complex, or complex
        The eigenvalue of ``A`` whose residues are wanted (e.g. ``SwingMode.eigenvalue`` with
        ``A`` the closed loop); the nearest eigenvalue of ``A`` is used, which must lie within
        ``100 sqrt(eps) max(1, |mode|)``.

    Returns
    -------
    Tensor, shape (..., n_out, n_in), complex
        Differentiable w.r.t. ``A``, ``B``, ``C`` (through ``torch.linalg.eig``).

    Raises
    ------
    ValueError
        Shapes that do not fit (named), non-finite input, or ``mode`` not an eigenvalue of ``A``.
    """
    for name, M in (("A", A), ("B", B), ("C", C)):
        if not isinstance(M, Tensor) or not M.is_floating_point() or M.ndim < 2:
            raise TypeError(f"{name} must be a real floating tensor with at least 2 dims")
        if not bool(torch.isfinite(M).all()):
            raise ValueError(f"{name} must be finite")
    n = A.shape[-1]
    if A.shape[-2] != n:
        raise ValueError(f"A must have shape (..., n, n), got {tuple(A.shape)}")
    if B.shape[-2] != n:
        raise ValueError(f"B must have shape (..., n={n}, n_in), got {tuple(B.shape)}")
    if C.shape[-1] != n:
        raise ValueError(f"C must have shape (..., n_out, n={n}), got {tuple(C.shape)}")
    cdt = torch.complex128 if A.dtype == torch.float64 else torch.complex64
    m = torch.as_tensor(mode, dtype=cdt, device=A.device)
    try:
        batch = torch.broadcast_shapes(A.shape[:-2], B.shape[:-2], C.shape[:-2], m.shape)
    except RuntimeError:
        raise ValueError(f"batch shapes of A {tuple(A.shape[:-2])}, B {tuple(B.shape[:-2])}, "
                         f"C {tuple(C.shape[:-2])} and mode {tuple(m.shape)} do not broadcast"
                         ) from None
    Ab = A.expand(*batch, n, n)
    m = m.expand(batch)
    lam, v, _ = _nearest_eigvec(Ab, m)
    lam_t, u, _ = _nearest_eigvec(Ab.transpose(-1, -2), m)  # A^T u = lam u  ->  u^T A = lam u^T
    tol = 100 * math.sqrt(torch.finfo(A.dtype).eps) * torch.clamp(m.abs(), min=1.0)
    if bool(((lam.detach() - m).abs() > tol).any()):
        raise ValueError("mode is not an eigenvalue of A (nearest eigenvalue too far): pass the "
                         "eigenvalue of the same matrix A")
    w = u / (u * v).sum(dim=-1, keepdim=True)  # w v = 1 (no conjugation: w is a row vector)
    Cv = (C.to(cdt) @ v.unsqueeze(-1))  # (..., n_out, 1)
    wB = (w.unsqueeze(-2) @ B.to(cdt))  # (..., 1, n_in)
    return Cv @ wB


def residue_angle(R: Tensor) -> Tensor:
    """Phase [deg] a damping controller must supply at the mode: ``180 - arg(R)``, in (-180, 180].

    With ``d lambda = R H(lambda) dK`` (see :func:`residues`), a controller whose phase at the
    mode is ``180 deg - arg R`` moves the eigenvalue straight to the left (``d lambda`` real
    negative), the lead-lag design rule of Kundur 1994, section 12.5 and Rogers 2000. Positive
    values call for phase lead, negative for lag.

    Parameters
    ----------
    R : Tensor, complex, any shape

    Returns
    -------
    Tensor, same shape, real, degrees in (-180, 180]
    """
    if not isinstance(R, Tensor) or not R.is_complex():
        raise TypeError("R must be a complex tensor of residues")
    phi = 180.0 - torch.rad2deg(torch.angle(R))
    wrapped = torch.remainder(phi + 180.0, 360.0) - 180.0  # [-180, 180)
    return torch.where(wrapped == -180.0, torch.full_like(wrapped, 180.0), wrapped)


# --------------------------------------------------------------------------------------------
# plots
# --------------------------------------------------------------------------------------------
def _new_axes(ax: Any):
    from matplotlib.figure import Figure

    if ax is None:
        fig = Figure(figsize=(6.4, 4.8), layout="constrained")
        return fig, fig.add_subplot()
    return ax.figure, ax


def _ray_label_point(zeta: float, x_lo: float, y_hi: float) -> tuple[float, float]:
    """Where the label of the ζ ray goes: on the ray, at 85 % of the upper limit ``y_hi`` or,
    where the ray leaves the view through its left edge ``x_lo`` first, at 85 % of that."""
    if zeta >= 1.0:
        return 0.85 * x_lo, 0.0
    w = 0.85 * y_hi
    s = -zeta / math.sqrt(1.0 - zeta * zeta) * w
    if s < x_lo:  # the ray reaches the left edge below the top
        s = 0.85 * x_lo
        w = -s * math.sqrt(1.0 - zeta * zeta) / max(zeta, 1e-12)
    return s, w


def _s_plane_decor(ax: Any, zeta_lines: Sequence[float], reach: float) -> None:
    """Axes, and the constant-damping rays ``zeta_lines`` each labelled ``ζ = ...`` inside the
    view (call after the limits are set)."""
    ax.axvline(0.0, color="k", linewidth=0.9, label="_imaginary axis")
    ax.axhline(0.0, color="0.6", linewidth=0.6, label="_real axis")
    (x_lo, _), (_, y_hi) = ax.get_xlim(), ax.get_ylim()
    for zeta in zeta_lines:
        if not 0.0 <= float(zeta) <= 1.0:
            raise ValueError(f"zeta_lines must lie in [0, 1], got {zeta!r}")
        s, w = -zeta * reach, math.sqrt(1.0 - zeta * zeta) * reach
        ax.plot([s, 0.0, s], [w, 0.0, -w], linestyle=(0, (5, 3)), linewidth=0.8, color="0.5",
                label=f"_ζ = {zeta:g}")
        ax.text(*_ray_label_point(float(zeta), x_lo, y_hi), f"ζ = {zeta:g}", fontsize=7,
                color="0.35", ha="right", va="bottom")
    ax.set_xlabel("σ [1/s]")
    ax.set_ylabel("jω [rad/s]")
    ax.grid(True, linewidth=0.3, alpha=0.5)


def _limits(ax: Any, z: np.ndarray, max_freq_hz: float | None) -> float:
    if max_freq_hz is not None and not (max_freq_hz > 0 and math.isfinite(max_freq_hz)):
        raise ValueError(f"max_freq_hz must be a finite positive number, got {max_freq_hz!r}")
    x_lo, x_hi = min(z.real.min(), 0.0), max(z.real.max(), 0.0)
    y_hi = np.abs(z.imag).max() if max_freq_hz is None else 2 * math.pi * float(max_freq_hz)
    span = max(x_hi - x_lo, y_hi, 1e-12)
    ax.set_xlim(x_lo - 0.08 * span, x_hi + 0.08 * span)
    y = y_hi + (0.08 * span if max_freq_hz is None else 0.0)
    ax.set_ylim(-y, y)
    return 4.0 * math.hypot(x_hi - x_lo + span, 2 * y)


def plot_root_locus(
    track: ModeTrack | SwingMode,
    *,
    index: Index = None,
    labels: Sequence[str] | None = None,
    cmap: str = "viridis",
    zeta_lines: Sequence[float] = (0.1, 0.3),
    max_freq_hz: float | None = None,
    ax: Any = None,
    title: str | None = None,
):
    """Tracked eigenvalues against the gain ``alpha`` in the s-plane (a numerical root locus).

    Parameters
    ----------
    track : ModeTrack or SwingMode
        A :class:`SwingMode` draws its two tracked branches.
    index : int or tuple of int or None
        Which system of the batch; required unless the batch shape is ``()``.
    labels : sequence of str, optional
        One legend label per tracked mode (default ``mode 1``, ...).
    cmap : str
        Colour map for ``alpha`` (a colour bar is added).
    zeta_lines : sequence of float in [0, 1]
        Constant-damping rays.
    max_freq_hz : float, optional
        Show ``|ω| <= 2 pi max_freq_hz`` (default: fit the data).
    ax : matplotlib.axes.Axes, optional
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
        Markers: ``x`` at the smaller gain (the open loop where it is 0), ``o`` at the larger
        (the closed loop where it is 1), whichever direction the track ran.
    """
    mt = track.path if isinstance(track, SwingMode) else track
    if not isinstance(mt, ModeTrack):
        raise TypeError(f"track must be a ModeTrack or SwingMode, got {type(track).__name__}")
    idx = () if index is None else (
        (int(index),) if isinstance(index, (int, np.integer)) else tuple(index))
    if len(idx) != len(mt.batch_shape):
        raise ValueError(f"index must select one system of the batch shape "
                         f"{tuple(mt.batch_shape)}, got index={index!r}")
    path = mt.path[idx].detach().cpu().to(torch.complex128).numpy()  # (n_steps, k)
    alpha = mt.alpha.detach().cpu().double().numpy()
    k = path.shape[-1]
    names = [f"mode {j + 1}" for j in range(k)] if labels is None else [str(s) for s in labels]
    if len(names) != k:
        raise ValueError(f"labels has {len(names)} entries but the track has k = {k} modes")
    fig, ax = _new_axes(ax)
    reach = _limits(ax, path.reshape(-1), max_freq_hz)
    _s_plane_decor(ax, zeta_lines, reach)
    sc = None
    for j in range(k):
        z = path[:, j]
        ax.plot(z.real, z.imag, color=f"C{j % 10}", linewidth=1.0, label=names[j])
        sc = ax.scatter(z.real, z.imag, c=alpha, cmap=cmap, s=12, zorder=3,
                        vmin=float(alpha.min()), vmax=float(alpha.max()))
    # x at the smaller gain (the open loop at α = 0), o at the larger (the closed loop at 1),
    # whichever way the track ran
    lo, hi = (0, -1) if alpha[0] <= alpha[-1] else (-1, 0)

    def name(a: float) -> str:
        return f"α = {a:g}" + {0.0: " (open loop)", 1.0: " (closed loop)"}.get(float(a), "")

    ax.plot(path[lo].real, path[lo].imag, "kx", markersize=8, linestyle="none",
            label=name(alpha[lo]))
    ax.plot(path[hi].real, path[hi].imag, "ko", markersize=8, fillstyle="none",
            linestyle="none", label=name(alpha[hi]))
    fig.colorbar(sc, ax=ax, label="loop gain α")
    if title is not None:
        ax.set_title(title)
    ax.legend(loc="best", fontsize="small")
    return fig


def plot_mode_loci(
    eigenvalues: Tensor | np.ndarray,
    parameter: Tensor | np.ndarray | Sequence[float],
    *,
    parameter_name: str = "parameter",
    labels: Sequence[str] | None = None,
    cmap: str = "plasma",
    zeta_lines: Sequence[float] = (0.1, 0.3),
    max_freq_hz: float | None = None,
    ax: Any = None,
    title: str | None = None,
):
    """Loci of modes over operating points (e.g. the swing mode against P or wind speed).

    Parameters
    ----------
    eigenvalues : Tensor or array, shape (m,) or (m, c), complex
        ``c`` curves (e.g. one per controller) of ``m`` eigenvalues, one per value of
        ``parameter``.
    parameter : array, shape (m,)
        The operating-point parameter (colours the points; the ends are annotated).
    parameter_name : str
        Its name for the colour bar (e.g. ``"wind speed [m/s]"``).
    labels : sequence of str, optional
        One legend label per curve.
    cmap, zeta_lines, max_freq_hz, ax, title
        As for :func:`plot_root_locus`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    z = eigenvalues.detach().cpu().numpy() if isinstance(eigenvalues, Tensor) else np.asarray(
        eigenvalues)
    z = z.astype(np.complex128)
    if z.ndim == 1:
        z = z[:, None]
    if z.ndim != 2:
        raise ValueError(f"eigenvalues must have shape (m,) or (m, c), got {z.shape}")
    p = (parameter.detach().cpu().numpy() if isinstance(parameter, Tensor)
         else np.asarray(parameter, dtype=float)).astype(float)
    if p.shape != (z.shape[0],):
        raise ValueError(f"parameter must have shape (m,) = ({z.shape[0]},), got {p.shape}")
    if not (np.all(np.isfinite(z)) and np.all(np.isfinite(p))):
        raise ValueError("eigenvalues and parameter must be finite")
    names = [f"curve {j + 1}" for j in range(z.shape[1])] if labels is None else list(labels)
    if len(names) != z.shape[1]:
        raise ValueError(f"labels has {len(names)} entries but eigenvalues has {z.shape[1]} "
                         "curves")
    fig, ax = _new_axes(ax)
    reach = _limits(ax, z.reshape(-1), max_freq_hz)
    _s_plane_decor(ax, zeta_lines, reach)
    sc = None
    for j in range(z.shape[1]):
        ax.plot(z[:, j].real, z[:, j].imag, color=f"C{j % 10}", linewidth=1.0, label=names[j])
        sc = ax.scatter(z[:, j].real, z[:, j].imag, c=p, cmap=cmap, s=18, zorder=3,
                        vmin=float(p.min()), vmax=float(p.max()))
        for end in (0, -1):
            ax.annotate(f"{p[end]:g}", (z[end, j].real, z[end, j].imag), fontsize="x-small",
                        textcoords="offset points", xytext=(4, 4))
    fig.colorbar(sc, ax=ax, label=parameter_name)
    if title is not None:
        ax.set_title(title)
    ax.legend(loc="best", fontsize="small")
    return fig
