"""Eigen-analysis of linearised systems: modes, damping, frequency and participation factors.

Given state matrices ``A`` of shape ``(..., n, n)`` (any leading batch shape, e.g. GA individuals
x operating points), :func:`modal_analysis` returns every mode with its damping ratio, frequency,
right and left eigenvectors and participation factors naming the states, and picks the
electromechanical (EM) mode by the participation of the rotor angle and speed states.

Conventions (see ``docs/modal.md``):

- ``A = V diag(lambda) W`` with the right eigenvectors ``V`` as columns, the left eigenvectors
  ``W`` as rows and ``W = V^{-1}`` (Kundur 1994, section 12.2: ``Phi`` and ``Psi = Phi^{-1}``).
- Modes are sorted by real part descending (least stable first); equal real parts by ``|Im|``
  descending; a conjugate pair is adjacent with the positive imaginary part first.
- Damping ratio ``zeta = -sigma / |lambda|`` (1 for a negative real eigenvalue, -1 for a positive
  one, 0 for ``lambda = 0`` and for every eigenvalue on the imaginary axis).
- Participation ``p_ki = |v_ki w_ik| / sum_j |v_ji w_ij|`` (magnitude form of the participation
  factors of Perez-Arriaga, Verghese & Schweppe 1982): each mode's column sums to 1.

:func:`label_modes` names each mode (swing / washout / farm / exciter-control / other) from its
participation; the swing mode itself is best given by continuation from the open loop
(:func:`powersys.tracking.track_swing_mode`), not by the largest participation.
:func:`rotor_modes` lists every mode with a rotor (δ + ω) participation of at least 0.1, says
whether any is a dominant swing mode (rotor share above 0.5), and gives ζ_min over all
oscillatory modes and over the electromechanical band.

Everything is pure torch and differentiable where it makes sense: :func:`damping_ratio` and
:func:`min_damping` are meant for objectives; ``ModalResult.em_damping`` keeps the autograd graph
of ``A`` (the EM *choice* is discrete).
"""

from __future__ import annotations

import logging
import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from .params import real_number

__all__ = [
    "ModalResult",
    "modal_analysis",
    "damping_ratio",
    "min_damping",
    "label_modes",
    "MODE_LABELS",
    "RotorModes",
    "rotor_modes",
    "ROTOR_THRESHOLD",
    "DOMINANT_THRESHOLD",
    "EM_BAND_HZ",
    "plot_s_plane",
]

logger = logging.getLogger(__name__)

Index = int | tuple[int, ...] | None


# --------------------------------------------------------------------------------------------
# differentiable helpers
# --------------------------------------------------------------------------------------------
def _as_complex(eigs: Any, name: str) -> torch.Tensor:
    if isinstance(eigs, np.ndarray) or not isinstance(eigs, torch.Tensor):
        arr = np.asarray(eigs)
        if arr.dtype.kind not in "biufc":
            raise TypeError(f"{name} must be a complex or real array of eigenvalues, got dtype "
                            f"{arr.dtype} from {type(eigs).__name__}")
        eigs = torch.as_tensor(arr)
    if eigs.dtype == torch.bool:
        raise TypeError(f"{name} must be a complex or real floating tensor, got dtype bool")
    if not (eigs.is_complex() or eigs.is_floating_point()):
        eigs = eigs.to(torch.get_default_dtype())
    if not eigs.is_complex():
        eigs = torch.complex(eigs, torch.zeros_like(eigs))
    if eigs.ndim < 1:
        raise ValueError(f"{name} must have shape (..., n), got a scalar")
    return eigs


def damping_ratio(eigs: torch.Tensor, zero_tol: float = 0.0) -> torch.Tensor:
    """Damping ratio ``zeta = -Re(lambda) / |lambda|`` of each eigenvalue, differentiably.

    Parameters
    ----------
    eigs : torch.Tensor, shape (..., n), complex (a real tensor is read as real eigenvalues)
        Eigenvalues.
    zero_tol : float, default 0.0
        Eigenvalues with ``|lambda| <= zero_tol`` get ``zeta = 0`` (a zero eigenvalue is
        marginally stable; ``zeta = 0`` continues the value on the imaginary axis). Raise it to
        e.g. ``1e-6`` in float32 to stop rounding noise around a structural zero eigenvalue from
        reading as any value in [-1, 1].

    Returns
    -------
    torch.Tensor, shape (..., n), real dtype of ``eigs``
        ``zeta`` in [-1, 1]: 1 for negative real, -1 for positive real eigenvalues, 0 on the
        imaginary axis and at the origin. Never NaN; the gradient is finite everywhere (zero
        at the origin).
    """
    lam = _as_complex(eigs, "eigs")
    if not (zero_tol >= 0 and math.isfinite(zero_tol)):
        raise ValueError(f"zero_tol must be a finite non-negative number, got {zero_tol!r}")
    mag = torch.abs(lam)
    nonzero = mag > zero_tol
    safe = torch.where(nonzero, mag, torch.ones_like(mag))  # double-where: no 0/0 in backward
    return torch.where(nonzero, -lam.real / safe, torch.zeros_like(mag))


def min_damping(
    eigs: torch.Tensor, min_freq_hz: float = 0.0, max_freq_hz: float = math.inf
) -> torch.Tensor:
    """Smallest damping ratio over the modes in a frequency band, differentiably.

    Parameters
    ----------
    eigs : torch.Tensor, shape (..., n), complex
        Eigenvalues (e.g. ``torch.linalg.eigvals(A)`` or ``ModalResult.eigenvalues``).
    min_freq_hz : float, default 0.0
        Only modes with ``|Im lambda| / 2 pi >= min_freq_hz`` count. With 0 every mode counts,
        real ones included (a positive real eigenvalue gives -1). With e.g. 0.1 only oscillatory
        modes count.
    max_freq_hz : float, default inf
        Only modes with ``|Im lambda| / 2 pi <= max_freq_hz`` count. ``min_damping(eigs, 0.1,
        2.0)`` is ``zeta_min`` over the electromechanical band 0.1-2 Hz (Kundur 1994, section
        12.1; Rogers 2000), ``min_damping(eigs, 0.1)`` over all oscillatory modes.

    Returns
    -------
    torch.Tensor, shape (...,), real
        ``min zeta`` over the counted modes; 1.0 (nothing to damp) where no mode counts. The
        gradient flows to the minimising mode(s) (split evenly between the members of a
        conjugate pair, which share ``zeta``).
    """
    lam = _as_complex(eigs, "eigs")
    min_freq_hz = real_number(min_freq_hz, "min_freq_hz")
    max_freq_hz = real_number(max_freq_hz, "max_freq_hz")
    if not (min_freq_hz >= 0 and math.isfinite(min_freq_hz)):
        raise ValueError(f"min_freq_hz must be a finite non-negative number, got {min_freq_hz!r}")
    if not (max_freq_hz > min_freq_hz):  # also rejects NaN
        raise ValueError(
            f"max_freq_hz must be greater than min_freq_hz = {min_freq_hz!r}, got {max_freq_hz!r}"
        )
    zeta = damping_ratio(lam)
    if min_freq_hz > 0 or math.isfinite(max_freq_hz):
        f = lam.imag.abs() / (2 * math.pi)
        counted = (f >= min_freq_hz) & (f <= max_freq_hz)
        zeta = torch.where(counted, zeta, torch.ones_like(zeta))
    if zeta.shape[-1] == 0:
        return torch.ones(zeta.shape[:-1], dtype=zeta.dtype, device=zeta.device)
    # modes that do not count are set to 1 = the largest possible zeta, so they never win
    # unless nothing counts, and then the result is 1 with zero gradient to eigs
    return torch.amin(zeta, dim=-1)


# --------------------------------------------------------------------------------------------
# modal analysis
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ModalResult:
    """Modes of a batch of state matrices (returned by :func:`modal_analysis`).

    Attributes
    ----------
    eigenvalues : torch.Tensor, shape (..., n), complex
        Sorted by real part descending; equal real parts by ``|Im|`` descending; a conjugate
        pair adjacent with the positive imaginary part first.
    damping : torch.Tensor, shape (..., n), real
        ``zeta = -Re(lambda)/|lambda|`` (0 at ``lambda = 0``).
    frequency_hz : torch.Tensor, shape (..., n), real
        ``|Im lambda| / 2 pi``.
    right : torch.Tensor, shape (..., n, n), complex
        Right eigenvectors as columns, ``A right[..., :, i] = lambda_i right[..., :, i]``; each
        column has unit 2-norm and its largest-modulus entry real positive.
    left : torch.Tensor, shape (..., n, n), complex
        Left eigenvectors as rows, ``left = right^{-1}`` (so ``left @ right = I`` and
        ``left[..., i, :] A = lambda_i left[..., i, :]``).
    participation : torch.Tensor, shape (..., n_states, n_modes), real
        ``p_ki = |right_ki left_ik|`` normalised so each mode's column sums to 1.
    state_names : tuple of str
        Names of the ``n`` states (rows of ``participation``).
    em_index : torch.Tensor, shape (...,), int64
        Index (into the sorted modes) of the electromechanical mode.
    em_states : tuple of str
        The names of ``state_names`` whose participation picked the EM mode.
    """

    eigenvalues: torch.Tensor
    damping: torch.Tensor
    frequency_hz: torch.Tensor
    right: torch.Tensor
    left: torch.Tensor
    participation: torch.Tensor
    state_names: tuple[str, ...]
    em_index: torch.Tensor
    em_states: tuple[str, ...] = ("delta", "omega")

    # ---- shapes and EM mode -----------------------------------------------------------------
    @property
    def batch_shape(self) -> torch.Size:
        """Leading batch shape ``(...)``."""
        return self.eigenvalues.shape[:-1]

    @property
    def n_states(self) -> int:
        """Number of states ``n`` (= number of modes)."""
        return self.eigenvalues.shape[-1]

    def _take_em(self, values: torch.Tensor) -> torch.Tensor:
        return torch.gather(values, -1, self.em_index.unsqueeze(-1)).squeeze(-1)

    @property
    def em_eigenvalue(self) -> torch.Tensor:
        """Eigenvalue of the EM mode, shape (...,), complex (positive imaginary part if any)."""
        return self._take_em(self.eigenvalues)

    @property
    def em_damping(self) -> torch.Tensor:
        """Damping ratio of the EM mode, shape (...,), real; differentiable w.r.t. ``A``."""
        return self._take_em(self.damping)

    @property
    def em_frequency_hz(self) -> torch.Tensor:
        """Frequency of the EM mode in Hz, shape (...,), real."""
        return self._take_em(self.frequency_hz)

    # ---- one system of the batch ------------------------------------------------------------
    def select(self, index: Index = None) -> ModalResult:
        """The result of one system (or sub-batch) of the batch: every tensor indexed by ``index``.

        Parameters
        ----------
        index : int or tuple of int or None
            Index into the batch shape ``(...)``; None keeps the whole batch.
        """
        if index is None:
            return self
        if isinstance(index, (int, np.integer)):
            index = (int(index),)
        if not (isinstance(index, tuple) and all(isinstance(i, (int, np.integer)) for i in index)):
            raise TypeError(f"index must be an int or a tuple of ints, got {index!r}")
        if len(index) > len(self.batch_shape):
            raise ValueError(
                f"index {index} has more entries than the batch shape {tuple(self.batch_shape)}"
            )
        for i, size in zip(index, self.batch_shape, strict=False):
            if not -size <= i < size:
                raise ValueError(
                    f"index {index} is out of range for batch shape {tuple(self.batch_shape)}"
                )
        return ModalResult(
            eigenvalues=self.eigenvalues[index],
            damping=self.damping[index],
            frequency_hz=self.frequency_hz[index],
            right=self.right[index],
            left=self.left[index],
            participation=self.participation[index],
            state_names=self.state_names,
            em_index=self.em_index[index],
            em_states=self.em_states,
        )

    def _single(self, index: Index) -> ModalResult:
        one = self.select(index)
        if len(one.batch_shape) != 0:
            raise ValueError(
                f"index must select one system of the batch shape {tuple(self.batch_shape)}, "
                f"got index={index!r}"
            )
        return one

    def _mode(self, k: int | None) -> int:
        n = self.n_states
        if k is None:
            return int(self.em_index)
        if not isinstance(k, (int, np.integer)) or isinstance(k, bool):
            raise TypeError(f"k must be an int mode index or None (EM mode), got {k!r}")
        if not -n <= k < n:
            raise ValueError(f"k must be a mode index in [-{n}, {n}), got {k}")
        return int(k) % n

    def dominant_states(
        self, k: int | None = None, top: int = 3, index: Index = None
    ) -> list[tuple[str, float]]:
        """The states that participate most in mode ``k``, largest first.

        Parameters
        ----------
        k : int or None
            Mode index into the sorted ``eigenvalues`` (0-based, as in :meth:`table`); None
            means the EM mode.
        top : int, default 3
            How many states to return (at most ``n``).
        index : int or tuple of int or None
            Which system of the batch; required when the batch shape is not ``()``.

        Returns
        -------
        list of (str, float)
            ``(state name, participation factor)`` pairs.
        """
        if not isinstance(top, (int, np.integer)) or top < 1:
            raise ValueError(f"top must be a positive int, got {top!r}")
        one = self._single(index)
        mode = one._mode(k)
        col = one.participation[:, mode].detach().cpu().double()
        order = torch.argsort(col, descending=True, stable=True)[: int(top)]
        return [(one.state_names[int(i)], float(col[i])) for i in order]

    def table(self, index: Index = None, top: int = 3, *,
              labels: Sequence[str] | None = None) -> str:
        """A printable modal table of one system (mode, real, imag, zeta, f, top states).

        Parameters
        ----------
        index : int or tuple of int or None
            Which system of the batch; required when the batch shape is not ``()``.
        top : int, default 3
            How many participating states to list per mode.
        labels : sequence of str, optional
            One label per mode of this system (e.g. :func:`label_modes`'s row): the table then
            has a label column and the EM states' share of each mode (the sum of their
            participation factors), and ``*`` marks the modes labelled ``"swing"`` (the upper
            member of a pair) instead of the largest-participation mode.

        Returns
        -------
        str
            One line per mode; the EM mode (or the ``"swing"``-labelled modes) marked ``*``.

        Raises
        ------
        ValueError
            ``labels`` not one per mode.
        """
        one = self._single(index)
        lam = one.eigenvalues.detach().cpu().to(torch.complex128)
        zeta = one.damping.detach().cpu().double()
        freq = one.frequency_hz.detach().cpu().double()
        if labels is None:
            marked = {int(one.em_index)}
            head = (f"* = electromechanical mode (largest participation of "
                    f"{', '.join(one.em_states)})")
        else:
            labels = [str(lab) for lab in labels]
            if len(labels) != one.n_states:
                raise ValueError(f"labels must give one label per mode ({one.n_states}), got "
                                 f"{len(labels)}")
            marked = {i for i, lab in enumerate(labels) if lab == "swing" and lam[i].imag >= 0}
            rows = [one.state_names.index(name) for name in one.em_states]
            share = one.participation[rows].detach().cpu().double().sum(0)
            head = ("* = the modes labelled swing; em share = participation of "
                    f"{', '.join(one.em_states)}")
        lines = [
            f"Modal analysis: {one.n_states} states; {head}",
            f"{'mode':>5}  {'real [1/s]':>12}  {'imag [rad/s]':>13}  {'zeta':>8}  {'f [Hz]':>8}"
            + ("" if labels is None else f"  {'label':<16}  {'em share':>8}")
            + "  most participating states (factor)",
        ]
        for i in range(one.n_states):
            states = ", ".join(f"{name} {p:.3f}" for name, p in one.dominant_states(i, top))
            mark = "*" if i in marked else " "
            extra = "" if labels is None else f"  {labels[i]:<16}  {share[i].item():>8.3f}"
            lines.append(
                f"{i:>4}{mark}  {lam[i].real.item():>12.5f}  {lam[i].imag.item():>+13.5f}  "
                f"{zeta[i].item():>8.4f}  {freq[i].item():>8.4f}{extra}  {states}"
            )
        return "\n".join(lines)

    def to_dict(self, index: Index = None) -> dict[str, Any]:
        """Plain-Python (JSON-ready) summary: floats, ints, strings and nested lists.

        Parameters
        ----------
        index : int or tuple of int or None
            Which system (or sub-batch) of the batch; None keeps the whole batch, and then
            every per-system value below is a nested list over the batch shape.

        Returns
        -------
        dict
            ``state_names``, ``em_states``, ``batch_shape``, ``eigenvalues_real``,
            ``eigenvalues_imag``, ``damping``, ``frequency_hz`` (lists over modes),
            ``participation`` (``[state][mode]``), ``em_index``, ``em_eigenvalue_real``,
            ``em_eigenvalue_imag``, ``em_damping``, ``em_frequency_hz``; for a single system
            also ``em_dominant_states`` (list of ``[name, factor]``).
        """
        one = self.select(index)

        def plain(t: torch.Tensor) -> Any:
            t = t.detach().cpu()
            return t.double().tolist() if t.is_floating_point() else t.tolist()

        lam = one.eigenvalues.detach().cpu()
        em = one.em_eigenvalue.detach().cpu()
        out: dict[str, Any] = {
            "state_names": list(one.state_names),
            "em_states": list(one.em_states),
            "batch_shape": list(one.batch_shape),
            "eigenvalues_real": plain(lam.real),
            "eigenvalues_imag": plain(lam.imag),
            "damping": plain(one.damping),
            "frequency_hz": plain(one.frequency_hz),
            "participation": plain(one.participation),
            "em_index": one.em_index.detach().cpu().tolist(),
            "em_eigenvalue_real": plain(em.real),
            "em_eigenvalue_imag": plain(em.imag),
            "em_damping": plain(one.em_damping),
            "em_frequency_hz": plain(one.em_frequency_hz),
        }
        if len(one.batch_shape) == 0:
            out["em_dominant_states"] = [[n, p] for n, p in one.dominant_states(None, 3)]
        return out

    def __repr__(self) -> str:
        return (
            f"ModalResult(batch_shape={tuple(self.batch_shape)}, n_states={self.n_states}, "
            f"dtype={self.eigenvalues.dtype}, state_names={self.state_names})"
        )


def _check_inputs(
    A: Any, state_names: Sequence[str], em_states: Sequence[str] | str
) -> tuple[torch.Tensor, tuple[str, ...], tuple[str, ...]]:
    if isinstance(A, torch.Tensor):
        a = A
    else:
        try:
            a = torch.as_tensor(np.asarray(A))
        except (TypeError, ValueError) as exc:
            raise TypeError(
                f"A must be a real tensor or array of shape (..., n, n): {exc}"
            ) from exc
    if a.is_complex():
        raise TypeError(f"A must be real (float32/float64), got dtype {a.dtype}")
    if a.dtype == torch.bool:
        raise TypeError("A must be real (float32/float64), got dtype bool")
    if not a.is_floating_point():
        a = a.to(torch.get_default_dtype())
    if a.ndim < 2 or a.shape[-1] != a.shape[-2]:
        raise ValueError(f"A must have shape (..., n, n) (square), got {tuple(a.shape)}")
    n = a.shape[-1]
    if n == 0:
        raise ValueError("A must have at least one state, got shape (..., 0, 0)")
    if not bool(torch.isfinite(a).all()):
        raise ValueError("A must be finite, got NaN or inf entries")

    if isinstance(state_names, str) or not isinstance(state_names, Sequence):
        raise TypeError(f"state_names must be a sequence of str, got {type(state_names).__name__}")
    names = tuple(state_names)
    if not all(isinstance(s, str) for s in names):
        raise TypeError("state_names must contain only str")
    if len(names) != n:
        raise ValueError(f"state_names has {len(names)} names, but A has n = {n} states")
    if len(set(names)) != len(names):
        dup = sorted({s for s in names if names.count(s) > 1})
        raise ValueError(f"state_names must be unique, got duplicates {dup}")

    return a, names, _match_states(names, em_states, "em_states")


def _match_states(
    state_names: Sequence[str], states: Sequence[str] | str, name: str = "states"
) -> tuple[str, ...]:
    """The entries of ``state_names`` that ``states`` names (the rotor states of any model).

    Parameters
    ----------
    state_names : sequence of str
        The model's state names.
    states : sequence of str or str
        Wanted names, e.g. ``("delta", "omega")``. Matched exactly; where none matches exactly,
        every ``"<device>.<state>"`` name whose last part is one of them (a multi-machine
        model's ``"G1.delta"``, ``"G2.omega"``, ...).
    name : str
        The argument's name for the error messages.

    Returns
    -------
    tuple of str
        The matching names in the order of ``states`` (exact) or of ``state_names`` (devices).

    Raises
    ------
    TypeError
        ``states`` not a string or a sequence of strings.
    ValueError
        Nothing matches.
    """
    if isinstance(states, str):
        states = (states,)
    if not isinstance(states, Sequence) or not all(isinstance(s, str) for s in states):
        raise TypeError(f"{name} must be a sequence of str, got {states!r}")
    names = tuple(state_names)
    present = tuple(s for s in states if s in names)
    if not present:  # a multi-machine model's "<device>.<state>" names
        present = tuple(n for n in names if any(n.endswith("." + s) for s in states))
    if not present:
        raise ValueError(
            f"{name} {tuple(states)} matches none of state_names {names} (names are "
            "matched exactly, else as '<device>.<state>')"
        )
    return present


def _participation(right: torch.Tensor, left: torch.Tensor) -> torch.Tensor:
    """Participation factors ``p_ki = |v_ki w_ik| / sum_j |v_ji w_ij|`` from the eigenvectors.

    Parameters
    ----------
    right : torch.Tensor, shape (..., n, n), complex
        Right eigenvectors as columns.
    left : torch.Tensor, shape (..., n, n), complex
        Left eigenvectors as rows, ``left = right^{-1}``.

    Returns
    -------
    torch.Tensor, shape (..., n_states, n_modes), real
        Each mode's column sums to 1 (Pérez-Arriaga et al. 1982, magnitude form).
    """
    raw = (right * left.transpose(-1, -2)).abs()  # raw[k, i] = |v_ki w_ik|
    return raw / raw.sum(dim=-2, keepdim=True)


def _sort_order(lam: torch.Tensor) -> torch.Tensor:
    """Permutation (..., n): Re descending, then |Im| descending, then Im descending."""
    idx = torch.argsort(-lam.imag, dim=-1, stable=True)
    for key in (-lam.imag.abs(), -lam.real):  # least significant key first (lexsort)
        perm = torch.argsort(torch.gather(key, -1, idx), dim=-1, stable=True)
        idx = torch.gather(idx, -1, perm)
    return idx


def modal_analysis(
    A: torch.Tensor | np.ndarray,
    state_names: Sequence[str],
    em_states: Sequence[str] | str = ("delta", "omega"),
    osc_tol: float | None = None,
) -> ModalResult:
    """Eigenvalues, damping, frequencies, eigenvectors and participation factors of ``A``.

    Parameters
    ----------
    A : torch.Tensor or numpy.ndarray, shape (..., n, n), real
        State matrices, any leading batch shape. float32 and float64 keep their precision
        (integers become the default float dtype); results follow ``A``'s device.
    state_names : sequence of str, length n
        Unique names of the states (rows/columns of ``A``).
    em_states : sequence of str, default ("delta", "omega")
        States whose total participation picks the electromechanical mode, matched exactly
        against ``state_names``; names not present are ignored, but at least one must be. Where
        none matches exactly, every state named ``"<device>.<state>"`` with one of them as its
        last part counts (``"G1.delta"``, ``"G2.omega"``...: a multi-machine model's).
    osc_tol : float or None
        A mode is oscillatory when ``Im lambda > osc_tol``. None: ``sqrt(eps) * max(1, max
        |lambda|)`` per system (LAPACK returns exact zeros for real eigenvalues of real
        matrices, so this only guards against rounding).

    Returns
    -------
    ModalResult
        See :class:`ModalResult` for the fields and their shapes. ``em_index``: among the
        oscillatory modes with positive imaginary part, the one with the largest
        ``sum_{k in em_states} p_k,i``; where no mode is oscillatory, the mode with the largest
        such sum (ties: the first in the sorted order).

    Raises
    ------
    ValueError
        ``A`` not square, empty or not finite; ``state_names`` count/uniqueness wrong;
        ``em_states`` matching no state; the eigenvector matrix singular (``A`` defective).
    TypeError
        ``A`` complex or not numeric; names not strings.

    Warns
    -----
    RuntimeWarning
        When the eigenvector matrix is ill-conditioned, ``||V||_F ||V^{-1}||_F > 1/sqrt(eps)``
        (``A`` defective or close to it: eigenvectors and participation factors are then
        unreliable; the eigenvalues themselves may still be usable).

    Examples
    --------
    >>> import torch
    >>> w, z = 2 * torch.pi, 0.1
    >>> A = torch.tensor([[0.0, 1.0], [-w**2, -2 * z * w]], dtype=torch.float64)
    >>> res = modal_analysis(A, ["delta", "omega"])
    >>> round(float(res.em_damping), 6), round(float(res.em_frequency_hz), 6)
    (0.1, 0.994987)
    """
    a, names, present = _check_inputs(A, state_names, em_states)
    n = a.shape[-1]
    eps = torch.finfo(a.dtype).eps

    lam_raw, vec_raw = torch.linalg.eig(a)
    order = _sort_order(lam_raw.detach())
    lam = torch.gather(lam_raw, -1, order)
    right = torch.gather(vec_raw, -1, order.unsqueeze(-2).expand(vec_raw.shape))

    # deterministic phase: the largest-modulus entry of each right eigenvector real positive
    # (conjugate columns stay exact conjugates; the scaling leaves participation unchanged)
    mags = right.abs()
    k_max = torch.argmax(mags.detach(), dim=-2, keepdim=True)
    pivot = torch.gather(right, -2, k_max)
    right = right * (pivot.conj() / torch.gather(mags, -2, k_max))

    try:
        left = torch.linalg.inv(right)
    except RuntimeError as exc:  # torch.linalg.LinAlgError subclasses RuntimeError
        raise ValueError(
            "A is defective (its eigenvector matrix is singular): modes and participation "
            "factors are undefined"
        ) from exc
    # condition estimate kappa_F(V) = ||V||_F ||V^-1||_F >= kappa_2(V): large near a defective A
    kappa = torch.linalg.matrix_norm(right.detach()) * torch.linalg.matrix_norm(left.detach())
    worst = float(kappa.amax()) if kappa.numel() else 1.0
    if not math.isfinite(worst) or worst > 1.0 / math.sqrt(eps):
        warnings.warn(
            f"A is close to defective: eigenvector condition number {worst:.3g} > 1/sqrt(eps) "
            f"= {1.0 / math.sqrt(eps):.3g}; eigenvectors and participation factors are unreliable",
            RuntimeWarning,
            stacklevel=2,
        )

    participation = _participation(right, left)
    if not bool(torch.isfinite(participation.detach()).all()):
        raise ValueError("A is defective (participation factors are not finite)")

    damping = damping_ratio(lam)
    frequency_hz = lam.imag.abs() / (2 * math.pi)

    # ---- the electromechanical mode -------------------------------------------------------
    rows = torch.tensor([names.index(s) for s in present], device=a.device)
    em_part = participation.detach().index_select(-2, rows).sum(dim=-2)  # (..., n)
    lam_d = lam.detach()
    if osc_tol is None:
        scale = torch.clamp(lam_d.abs().amax(dim=-1, keepdim=True), min=1.0)
        tol = math.sqrt(eps) * scale
    else:
        if not (osc_tol >= 0 and math.isfinite(osc_tol)):
            raise ValueError(f"osc_tol must be a finite non-negative number, got {osc_tol!r}")
        tol = torch.full_like(lam_d.real[..., :1], float(osc_tol))
    oscillatory = lam_d.imag > tol
    masked = torch.where(oscillatory, em_part, torch.full_like(em_part, -math.inf))
    em_index = torch.where(
        oscillatory.any(dim=-1), torch.argmax(masked, dim=-1), torch.argmax(em_part, dim=-1)
    ).to(torch.int64)
    logger.debug("modal_analysis: batch %s, n = %d, em_states %s", tuple(a.shape[:-2]), n, present)

    return ModalResult(
        eigenvalues=lam,
        damping=damping,
        frequency_hz=frequency_hz,
        right=right,
        left=left,
        participation=participation,
        state_names=names,
        em_index=em_index,
        em_states=present,
    )


# --------------------------------------------------------------------------------------------
# mode labels
# --------------------------------------------------------------------------------------------
MODE_LABELS = ("swing", "washout", "farm", "exciter/control", "other")


def _swing_mask(result: ModalResult, swing_index: Any) -> torch.Tensor:
    """Bool (..., n): the given swing modes and their exact conjugates."""
    lam = result.eigenvalues.detach()
    batch, n = lam.shape[:-1], lam.shape[-1]
    mask = torch.zeros(lam.shape, dtype=torch.bool, device=lam.device)
    if swing_index is None:
        return mask
    idx = torch.as_tensor(swing_index, device=lam.device)
    if idx.is_floating_point() or idx.is_complex() or idx.dtype == torch.bool:
        raise TypeError(f"swing_index must be integer mode indices, got dtype {idx.dtype}")
    idx = idx.to(torch.int64)
    if idx.ndim == 0 or idx.ndim == len(batch):  # one index (for every system) or (...)
        idx = idx.unsqueeze(-1)
    try:
        idx = idx.expand(*batch, idx.shape[-1])
    except RuntimeError:
        raise ValueError(
            f"swing_index must have shape (...) or (..., m) with (...) = {tuple(batch)}, "
            f"got {tuple(torch.as_tensor(swing_index).shape)}"
        ) from None
    if bool(((idx < 0) | (idx >= n)).any()):
        raise ValueError(f"swing_index must lie in [0, {n}), got {idx.tolist()}")
    mask.scatter_(-1, idx, True)
    chosen = torch.gather(lam, -1, idx)  # (..., m)
    tol = math.sqrt(torch.finfo(lam.real.dtype).eps) * torch.clamp(lam.abs(), min=1.0)
    conj = (lam.unsqueeze(-1) - chosen.conj().unsqueeze(-2)).abs() <= tol.unsqueeze(-1)
    return mask | conj.any(dim=-1)


def label_modes(
    result: ModalResult,
    swing_index: Any = None,
    *,
    farm_prefix: str = "wind.",
    controller_prefixes: Sequence[str] = ("pss.", "tcsc."),
    exciter_states: Sequence[str] = ("Eq_p", "Efd", "X_tcsc"),
    washout_suffix: str = "washout",
    osc_tol: float | None = None,
) -> np.ndarray:
    """Label every mode by the states that participate in it (Pérez-Arriaga et al. 1982).

    The participation of each mode is summed over groups of states: the farm (names starting
    with ``farm_prefix``, the wind states of ``powersys.wind.STATE_NAMES``), controller washout
    states (controller states whose name ends with ``washout_suffix``), exciter and control
    (``exciter_states`` plus the other controller states) and the rotor (``delta``, ``omega``
    and anything else). Labels, in this priority:

    - ``"swing"``: the modes at ``swing_index`` and their conjugates (the tracked swing mode,
      :meth:`powersys.tracking.SwingMode.indices_in`);
    - ``"washout"``: a real mode (``|Im| <= osc_tol``) whose largest group is a washout;
    - ``"farm"``: the farm group is the largest;
    - ``"exciter/control"``: the exciter/control group (or, for an oscillatory mode, the
      washout group) is the largest;
    - ``"other"``: the rest (e.g. a rotor-dominated mode that is not the tracked swing mode).

    Parameters
    ----------
    result : ModalResult
        From :func:`modal_analysis`, batch shape ``(...)``, ``n`` modes.
    swing_index : int or Tensor of shape (...) or (..., m), optional
        Index (into the sorted modes) of the tracked swing mode(s); an int applies to every
        system of the batch.
    farm_prefix, controller_prefixes, exciter_states, washout_suffix : str / sequence of str
        The state groups (defaults: the study's names, ``powersys.plant``).
    osc_tol : float, optional
        ``|Im lambda|`` at or below which a mode is real (default ``sqrt(eps) max(1, |lambda|)``).

    Returns
    -------
    numpy.ndarray of str, shape (..., n)
        One of :data:`MODE_LABELS` per mode, in the order of ``result.eigenvalues``.
    """
    if not isinstance(result, ModalResult):
        raise TypeError(f"result must be a ModalResult, got {type(result).__name__}")
    names = result.state_names
    prefixes = tuple(controller_prefixes)
    is_ctrl = [nm.startswith(prefixes) for nm in names]
    groups = {
        "farm": [nm.startswith(farm_prefix) for nm in names],
        "washout": [
            c and nm.endswith(washout_suffix) for c, nm in zip(is_ctrl, names, strict=True)
        ],
        "exciter/control": [
            (nm in exciter_states) or (c and not nm.endswith(washout_suffix))
            for c, nm in zip(is_ctrl, names, strict=True)
        ],
    }
    groups["other"] = [not any(g[i] for g in groups.values()) for i in range(len(names))]
    part = result.participation.detach()
    sums = torch.stack(
        [(part * torch.tensor(g, dtype=part.dtype, device=part.device)[:, None]).sum(dim=-2)
         for g in groups.values()],
        dim=-1,
    )  # (..., n_modes, 4) in the order farm, washout, exciter/control, other
    top = sums.argmax(dim=-1)
    lam = result.eigenvalues.detach()
    if osc_tol is None:
        tol = math.sqrt(torch.finfo(lam.real.dtype).eps) * torch.clamp(lam.abs(), min=1.0)
    else:
        if not (osc_tol >= 0 and math.isfinite(osc_tol)):
            raise ValueError(f"osc_tol must be a finite non-negative number, got {osc_tol!r}")
        tol = torch.full_like(lam.real, float(osc_tol))
    real = lam.imag.abs() <= tol
    # codes into MODE_LABELS: farm 2, washout 1 (real) or 3 (oscillatory), exciter 3, other 4
    code = torch.tensor([2, 1, 3, 4], device=top.device)[top]
    code = torch.where((code == 1) & ~real, torch.full_like(code, 3), code)
    code = torch.where(_swing_mask(result, swing_index), torch.zeros_like(code), code)
    return np.asarray(MODE_LABELS, dtype=object)[code.cpu().numpy()]


# --------------------------------------------------------------------------------------------
# the modes of the rotor
# --------------------------------------------------------------------------------------------
#: Default rotor participation [0, 1] at or above which :func:`rotor_modes` lists a mode.
ROTOR_THRESHOLD = 0.1
#: Default rotor participation that a dominant swing mode must exceed (more than half of the
#: mode's participation in the rotor states: more than all the other states together).
DOMINANT_THRESHOLD = 0.5
#: Default electromechanical band [Hz] of the band-limited ζ_min (Kundur 1994, section 12.1).
EM_BAND_HZ = (0.1, 2.0)


@dataclass(frozen=True, eq=False)
class RotorModes:
    """The modes in which the rotor states participate (returned by :func:`rotor_modes`).

    Every mode of the :class:`ModalResult` is kept (same order); ``listed`` marks the ones to
    report. A conjugate pair counts once: only its member with positive imaginary part can be
    listed or dominant (both members have the same participation).

    Attributes
    ----------
    eigenvalues : torch.Tensor, shape (..., n), complex
        As ``ModalResult.eigenvalues``.
    damping : torch.Tensor, shape (..., n), real
        ``zeta`` of every mode.
    frequency_hz : torch.Tensor, shape (..., n), real
        ``|Im lambda| / 2 pi``.
    rotor_participation : torch.Tensor, shape (..., n), real
        ``sum_{k in rotor_states} p_ki``: the rotor states' share of each mode, in [0, 1].
    listed : torch.Tensor, shape (..., n), bool
        Upper member of a pair, or a real mode, with ``rotor_participation >= threshold``.
    dominant : torch.Tensor, shape (...,), bool
        Some mode's rotor participation exceeds ``dominant_threshold`` (a dominant swing
        mode exists); False reads "no dominant swing mode".
    dominant_index : torch.Tensor, shape (...,), int64
        The mode (upper member or real) with the largest rotor participation; the dominant
        swing mode where ``dominant``, else only the largest share.
    zeta_min_all : torch.Tensor, shape (...,), real
        Smallest ``zeta`` over every oscillatory mode (``Im lambda > osc_tol``); 1 where none.
    zeta_min_band : torch.Tensor, shape (...,), real
        Smallest ``zeta`` over the oscillatory modes with ``band_hz[0] <= f <= band_hz[1]``;
        1 where none.
    rotor_states : tuple of str
        The states summed (e.g. ``("delta", "omega")`` or every ``"G<i>.delta"``,
        ``"G<i>.omega"`` of a network model).
    threshold, dominant_threshold : float
        The listing and the dominance thresholds used.
    band_hz : (float, float)
        The band of ``zeta_min_band``.
    """

    eigenvalues: torch.Tensor
    damping: torch.Tensor
    frequency_hz: torch.Tensor
    rotor_participation: torch.Tensor
    listed: torch.Tensor
    dominant: torch.Tensor
    dominant_index: torch.Tensor
    zeta_min_all: torch.Tensor
    zeta_min_band: torch.Tensor
    rotor_states: tuple[str, ...]
    threshold: float
    dominant_threshold: float
    band_hz: tuple[float, float]

    @property
    def batch_shape(self) -> torch.Size:
        """Leading batch shape ``(...)``."""
        return self.eigenvalues.shape[:-1]

    def _index(self, index: Index) -> tuple[int, ...]:
        idx = () if index is None else ((int(index),) if isinstance(index, (int, np.integer))
                                        else tuple(index))
        if len(idx) != len(self.batch_shape) or not all(
                -s <= i < s for i, s in zip(idx, self.batch_shape, strict=True)):
            raise ValueError(f"index must select one system of the batch shape "
                             f"{tuple(self.batch_shape)}, got index={index!r}")
        return idx

    def modes(self, index: Index = None) -> list[dict[str, float]]:
        """The listed modes of one system, largest rotor participation first.

        Parameters
        ----------
        index : int or tuple of int or None
            Which system of the batch; required unless the batch shape is ``()``.

        Returns
        -------
        list of dict
            ``{"mode", "real", "imag", "hz", "zeta", "rotor_participation"}`` per listed mode
            (``mode``: the index into ``eigenvalues``; ``imag >= 0``).
        """
        idx = self._index(index)
        part = self.rotor_participation[idx].detach().cpu().double()
        keep = torch.nonzero(self.listed[idx].cpu()).flatten()
        keep = keep[torch.argsort(part[keep], descending=True, stable=True)]
        lam = self.eigenvalues[idx].detach().cpu().to(torch.complex128)
        return [{"mode": int(i), "real": float(lam[i].real), "imag": float(lam[i].imag),
                 "hz": float(self.frequency_hz[idx][i]), "zeta": float(self.damping[idx][i]),
                 "rotor_participation": float(part[i])} for i in keep.tolist()]

    def to_dict(self, index: Index = None) -> dict[str, Any]:
        """JSON-ready summary of one system: ``modes`` (:meth:`modes`), ``dominant``,
        ``dominant_mode`` (the mode's dict, None where not dominant), ``max_rotor_participation``,
        ``zeta_min_all``, ``zeta_min_band``, ``band_hz``, ``rotor_states``, ``threshold``,
        ``dominant_threshold``."""
        idx = self._index(index)
        j = int(self.dominant_index[idx])
        lam = complex(self.eigenvalues[idx][j].detach().cpu().to(torch.complex128))
        top = {"mode": j, "real": lam.real, "imag": lam.imag,
               "hz": float(self.frequency_hz[idx][j]), "zeta": float(self.damping[idx][j]),
               "rotor_participation": float(self.rotor_participation[idx][j])}
        return {
            "modes": self.modes(index),
            "dominant": bool(self.dominant[idx]),
            "dominant_mode": top if bool(self.dominant[idx]) else None,
            "max_rotor_participation": top["rotor_participation"],
            "zeta_min_all": float(self.zeta_min_all[idx]),
            "zeta_min_band": float(self.zeta_min_band[idx]),
            "band_hz": list(self.band_hz),
            "rotor_states": list(self.rotor_states),
            "threshold": self.threshold,
            "dominant_threshold": self.dominant_threshold,
        }

    def describe(self, index: Index = None) -> str:
        """A printable summary of one system: the listed modes, the dominance verdict (``"no
        dominant swing mode"`` where no mode's rotor share exceeds ``dominant_threshold``) and
        both ζ_min.

        Parameters
        ----------
        index : int or tuple of int or None
            Which system of the batch; required unless the batch shape is ``()``.
        """
        d = self.to_dict(index)
        who = "+".join(self.rotor_states) if len(self.rotor_states) <= 4 else (
            f"{len(self.rotor_states)} rotor states")
        lines = [f"modes with {who} participation >= {self.threshold:g}:"]
        for m in d["modes"]:
            eig = (f"{m['real']:.3f} ± j{m['imag']:.3f}" if m["imag"] > 0
                   else f"{m['real']:.3f} (real)")
            lines.append(f"  {eig:<22} f {m['hz']:.3f} Hz  ζ {m['zeta']:.3f}  "
                         f"participation {m['rotor_participation']:.3f}")
        if not d["modes"]:
            lines.append("  (none)")
        if d["dominant"]:
            m = d["dominant_mode"]
            lines.append(f"dominant swing mode: mode {m['mode']} (participation "
                         f"{m['rotor_participation']:.3f} > {self.dominant_threshold:g})")
        else:
            lines.append(f"no dominant swing mode: the largest rotor participation is "
                         f"{d['max_rotor_participation']:.3f} <= {self.dominant_threshold:g}")
        lo, hi = self.band_hz
        lines.append(f"ζ_min {d['zeta_min_all']:.3f} over all oscillatory modes, "
                     f"{d['zeta_min_band']:.3f} in {lo:g}-{hi:g} Hz")
        return "\n".join(lines)


def rotor_modes(
    result: ModalResult,
    threshold: float = ROTOR_THRESHOLD,
    *,
    dominant: float = DOMINANT_THRESHOLD,
    band_hz: tuple[float, float] = EM_BAND_HZ,
    rotor_states: Sequence[str] | None = None,
    osc_tol: float | None = None,
) -> RotorModes:
    """Every mode with a rotor (δ + ω) participation of at least ``threshold``, and ζ_min.

    The rotor participation of mode ``i`` is ``sum_{k in rotor states} p_ki`` with the
    participation factors of :func:`modal_analysis` (magnitude form, each mode's column summing
    to 1; Pérez-Arriaga et al. 1982, Kundur 1994 section 12.2), summed over every rotor state of
    the model (SMIB ``delta``, ``omega``; a network's ``G1.delta``, ``G1.omega``, ``G2.delta``
    ...). A mode is *dominant* when that share exceeds ``dominant``: with the default 0.5 the
    rotor states carry more of the mode than all the other states together. Where no mode
    qualifies there is **no dominant swing mode**: the rotor oscillation is shared between
    modes, and no single eigenvalue can be reported as "the" swing mode.

    ζ_min is reported twice: over every oscillatory mode (``Im lambda > osc_tol``, control
    modes above 2 Hz included) and over the band ``band_hz`` (default 0.1-2 Hz, the
    electromechanical band); a band-limited ζ_min alone can miss a poorly damped mode that
    shares the rotor participation just outside the band.

    Parameters
    ----------
    result : ModalResult
        From :func:`modal_analysis`, batch shape ``(...)``, ``n`` modes.
    threshold : float in [0, 1], default 0.1
        Rotor participation at or above which a mode is listed.
    dominant : float in [0, 1), default 0.5
        Rotor participation a dominant swing mode must exceed.
    band_hz : (float, float), default (0.1, 2.0)
        ``0 <= low < high``: the band of ``zeta_min_band`` (inclusive edges).
    rotor_states : sequence of str, optional
        The rotor states (matched like ``em_states`` of :func:`modal_analysis`: exactly, else as
        ``"<device>.<state>"``); default ``result.em_states``.
    osc_tol : float, optional
        ``|Im lambda|`` at or below which a mode is real (default ``sqrt(eps) max(1, max
        |lambda|)`` per system, as in :func:`modal_analysis`).

    Returns
    -------
    RotorModes
        Tensors of batch shape ``(...)``; ``zeta_min_all`` and ``zeta_min_band`` keep the
        autograd graph of ``result.eigenvalues``.

    Raises
    ------
    TypeError
        ``result`` not a :class:`ModalResult`.
    ValueError
        A threshold or the band out of range, ``rotor_states`` matching no state (each names
        the argument).

    Examples
    --------
    >>> import torch
    >>> A = torch.tensor([[0.0, 1.0, 0.0], [-25.0, -1.0, 2.0], [0.0, 0.0, -10.0]],
    ...                  dtype=torch.float64)
    >>> rm = rotor_modes(modal_analysis(A, ["delta", "omega", "Efd"]))
    >>> [round(m["rotor_participation"], 3) for m in rm.modes()], bool(rm.dominant)
    ([1.0], True)
    """
    if not isinstance(result, ModalResult):
        raise TypeError(f"result must be a ModalResult, got {type(result).__name__}")
    threshold = real_number(threshold, "threshold")
    if not 0.0 <= threshold <= 1.0:
        raise ValueError(f"threshold must lie in [0, 1], got {threshold!r}")
    dominant = real_number(dominant, "dominant")
    if not 0.0 <= dominant < 1.0:
        raise ValueError(f"dominant must lie in [0, 1), got {dominant!r}")
    try:
        lo, hi = (real_number(x, "band_hz") for x in band_hz)
    except (TypeError, ValueError):
        raise ValueError(f"band_hz must be a pair (low, high) of numbers, got {band_hz!r}"
                         ) from None
    if not (0.0 <= lo < hi and math.isfinite(lo)):
        raise ValueError(f"band_hz must satisfy 0 <= low < high, got {band_hz!r}")
    states = result.em_states if rotor_states is None else _match_states(
        result.state_names, rotor_states, "rotor_states")
    rows = torch.tensor([result.state_names.index(s) for s in states],
                        device=result.participation.device)
    part = result.participation.detach().index_select(-2, rows).sum(dim=-2)  # (..., n)
    lam = result.eigenvalues
    lam_d = lam.detach()
    if osc_tol is None:
        tol = math.sqrt(torch.finfo(lam_d.real.dtype).eps) * torch.clamp(
            lam_d.abs().amax(dim=-1, keepdim=True), min=1.0)
    else:
        if not (osc_tol >= 0 and math.isfinite(osc_tol)):
            raise ValueError(f"osc_tol must be a finite non-negative number, got {osc_tol!r}")
        tol = torch.full_like(lam_d.real[..., :1], float(osc_tol))
    oscillatory = lam_d.imag > tol
    eligible = lam_d.imag >= -tol  # one member per pair, and every real mode
    masked = torch.where(eligible, part, torch.full_like(part, -math.inf))
    top = torch.argmax(masked, dim=-1)  # ties: the first in the sorted order
    best = torch.gather(part, -1, top.unsqueeze(-1)).squeeze(-1)
    zeta = result.damping
    one = torch.ones_like(zeta)
    f = result.frequency_hz.detach()
    in_band = oscillatory & (f >= lo) & (f <= hi)
    zmin_all = torch.amin(torch.where(oscillatory, zeta, one), dim=-1)
    zmin_band = torch.amin(torch.where(in_band, zeta, one), dim=-1)
    logger.debug("rotor_modes: batch %s, rotor states %s", tuple(lam.shape[:-1]), states)
    return RotorModes(
        eigenvalues=lam,
        damping=zeta,
        frequency_hz=result.frequency_hz,
        rotor_participation=part,
        listed=eligible & (part >= threshold),
        dominant=best > dominant,
        dominant_index=top.to(torch.int64),
        zeta_min_all=zmin_all,
        zeta_min_band=zmin_band,
        rotor_states=tuple(states),
        threshold=threshold,
        dominant_threshold=dominant,
        band_hz=(lo, hi),
    )


# --------------------------------------------------------------------------------------------
# s-plane plot
# --------------------------------------------------------------------------------------------
_MARKERS = ("o", "x", "s", "^", "D", "v", "P", "*", "<", ">")


def _to_numpy_complex(values: Any, name: str) -> np.ndarray:
    if isinstance(values, torch.Tensor):
        values = values.detach().cpu().numpy()
    arr = np.asarray(values)
    if arr.dtype == object or not (np.iscomplexobj(arr) or np.issubdtype(arr.dtype, np.number)):
        raise TypeError(f"{name} must be a numeric array of eigenvalues, got dtype {arr.dtype}")
    arr = arr.astype(np.complex128).reshape(-1)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got NaN or inf")
    return arr


def plot_s_plane(
    eigenvalues: Mapping[str, Any] | Sequence[Any] | np.ndarray | torch.Tensor,
    labels: Sequence[str] | None = None,
    zeta_lines: Sequence[float] = (0.1, 0.3),
    ax: Any = None,
    title: str | None = None,
    max_freq_hz: float | None = None,
    xlim: tuple[float, float] | None = None,
):
    """Eigenvalues of one or more cases in the complex plane with constant-damping rays.

    Parameters
    ----------
    eigenvalues : dict of label -> array, or list of arrays, or one array
        Each array (numpy or torch, any shape, flattened) holds the complex eigenvalues of one
        case (e.g. one controller). A dict gives the legend labels.
    labels : sequence of str, optional
        Legend labels for a list (default ``case 1``, ``case 2``, ...); not allowed with a dict.
    zeta_lines : sequence of float in [0, 1], default (0.1, 0.3)
        Damping ratios drawn as dashed rays from the origin into the left half plane
        (``sigma = -zeta |lambda|``, both signs of ``omega``).
    ax : matplotlib.axes.Axes, optional
        Draw into this axes; by default a new ``Figure`` is built (object-oriented API, no
        pyplot state).
    title : str, optional
        Axes title.
    max_freq_hz : float, optional
        Show the frequency range ``|omega| <= 2 pi max_freq_hz`` (e.g. 5 Hz to include the
        exciter/control modes); eigenvalues outside are clipped by the frame. Default: fit the
        data.
    xlim : (float, float), optional
        Real-axis limits ``(sigma_low, sigma_high)``; default: fit the data.

    Returns
    -------
    matplotlib.figure.Figure
        The figure holding the axes (the caller saves it).
    """
    from matplotlib.figure import Figure

    if isinstance(eigenvalues, Mapping):
        if labels is not None:
            raise ValueError("labels must be None when eigenvalues is a dict (keys are labels)")
        names = [str(k) for k in eigenvalues]
        sets = [_to_numpy_complex(v, f"eigenvalues[{k!r}]") for k, v in eigenvalues.items()]
    else:
        if isinstance(eigenvalues, (np.ndarray, torch.Tensor)) and eigenvalues.ndim <= 1:
            eigenvalues = [eigenvalues]
        if not isinstance(eigenvalues, Sequence) or isinstance(eigenvalues, str):
            raise TypeError(
                "eigenvalues must be a dict label -> array, a list of arrays or one array"
            )
        sets = [_to_numpy_complex(v, f"eigenvalues[{i}]") for i, v in enumerate(eigenvalues)]
        if labels is None:
            names = [f"case {i + 1}" for i in range(len(sets))]
        else:
            names = [str(s) for s in labels]
            if len(names) != len(sets):
                raise ValueError(
                    f"labels has {len(names)} entries but eigenvalues has {len(sets)} sets"
                )
    if max_freq_hz is not None and not (max_freq_hz > 0 and math.isfinite(max_freq_hz)):
        raise ValueError(f"max_freq_hz must be a finite positive number, got {max_freq_hz!r}")
    if xlim is not None:
        lo_hi = tuple(float(x) for x in xlim)
        if len(lo_hi) != 2 or not (math.isfinite(lo_hi[0]) and lo_hi[0] < lo_hi[1] < math.inf):
            raise ValueError(f"xlim must be (low, high) finite with low < high, got {xlim!r}")
    zetas = [float(z) for z in zeta_lines]
    for z in zetas:
        if not 0.0 <= z <= 1.0:
            raise ValueError(f"zeta_lines must lie in [0, 1], got {z!r}")

    if ax is None:
        fig = Figure(figsize=(6.4, 4.8), layout="constrained")
        ax = fig.add_subplot()
    else:
        fig = ax.figure

    for i, (z, name) in enumerate(zip(sets, names, strict=True)):
        ax.plot(
            z.real,
            z.imag,
            linestyle="none",
            marker=_MARKERS[i % len(_MARKERS)],
            fillstyle="none",
            markersize=7,
            label=name,
        )

    allz = np.concatenate(sets) if sets else np.zeros(0, dtype=np.complex128)
    if allz.size:
        x_lo, x_hi = min(allz.real.min(), 0.0), max(allz.real.max(), 0.0)
        y_hi = np.abs(allz.imag).max()
    else:
        x_lo, x_hi, y_hi = -1.0, 0.0, 1.0
    span = max(x_hi - x_lo, y_hi, 1e-12)
    x_lo, x_hi = x_lo - 0.08 * span, x_hi + 0.08 * span
    y_hi = y_hi + 0.08 * span
    if max_freq_hz is not None:
        y_hi = 2 * math.pi * float(max_freq_hz)
    if xlim is not None:
        x_lo, x_hi = lo_hi
    reach = 4.0 * math.hypot(x_hi - x_lo, 2 * y_hi)  # long enough to leave the frame

    ax.axvline(0.0, color="k", linewidth=0.9, label="_imaginary axis")
    ax.axhline(0.0, color="0.6", linewidth=0.6, label="_real axis")
    for j, zeta in enumerate(zetas):
        s, w = -zeta * reach, math.sqrt(1.0 - zeta * zeta) * reach
        ax.plot(
            [s, 0.0, s],
            [w, 0.0, -w],
            linestyle=(0, (5, 3)),
            linewidth=0.9,
            color=f"C{(len(sets) + j) % 10}",
            label=f"ζ = {zeta:g}",
        )
    ax.set_xlim(x_lo, x_hi)
    ax.set_ylim(-y_hi, y_hi)
    ax.set_xlabel("σ [1/s]")
    ax.set_ylabel("jω [rad/s]")
    if title is not None:
        ax.set_title(title)
    ax.grid(True, linewidth=0.3, alpha=0.5)
    ax.legend(loc="best", fontsize="small")
    return fig
