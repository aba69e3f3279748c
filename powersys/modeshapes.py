"""Mode shapes of multi-machine systems: which machines swing against which, in which mode.

State names of a multi-machine model are ``"<device>.<state>"`` (``"G1.delta"``, ``"G1.omega"``,
``"G2.omega"``, ``"EX1.Efd"``, ``"TCSC1.X"``, ...). Given a :class:`powersys.modal.ModalResult`
of such a model:

- :func:`machine_states` finds the machines (the devices that have a ``<m>.omega`` state) and
  the rows of their speed states;
- :func:`mode_shape` reads a mode's right-eigenvector entries on the machine speeds, normalised
  so that the largest-modulus entry is 1 (the *mode shape*, Kundur 1994, section 12.2 and
  Example 12.6; Rogers 2000, chapter 2);
- :func:`classify_modes` lists the oscillatory electromechanical modes of one system, splits the
  swinging machines into two coherent groups by the angle of their shape entries and calls the
  mode ``"local"`` or ``"inter-area"``; :func:`modes_table` prints the list;
- :func:`plot_compass` draws a mode shape as arrows from the origin (a compass plot);
- :func:`track_named_mode` picks a mode by its kind at the first point of a sweep and follows it
  through the sweep with the continuation of :func:`powersys.tracking.track_modes`.

Conventions (see also ``docs/modal.md``): mode indices are indices into the sorted
``ModalResult.eigenvalues`` (real part descending, a conjugate pair adjacent with the positive
imaginary part first); only the member with positive imaginary part of each pair is classified
(the other member's shape is the complex conjugate).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import Tensor

from .modal import ModalResult, modal_analysis

__all__ = [
    "ModeInfo",
    "NamedModeTrack",
    "machine_states",
    "mode_shape",
    "classify_modes",
    "modes_table",
    "plot_compass",
    "track_named_mode",
    "MODE_KINDS",
]

#: The kinds :func:`classify_modes` gives an electromechanical mode.
MODE_KINDS = ("local", "inter-area")


# --------------------------------------------------------------------------------------------
# machines and mode shapes
# --------------------------------------------------------------------------------------------
def _check_names(state_names: Any) -> tuple[str, ...]:
    if isinstance(state_names, str) or not isinstance(state_names, Sequence):
        raise TypeError(f"state_names must be a sequence of str, got {type(state_names).__name__}")
    names = tuple(state_names)
    if not all(isinstance(s, str) for s in names):
        raise TypeError("state_names must contain only str")
    return names


def _check_state(state: Any, name: str = "state") -> str:
    if not isinstance(state, str) or not state or "." in state:
        raise ValueError(f"{name} must be a non-empty state name without '.', e.g. 'omega', "
                         f"got {state!r}")
    return state


def machine_states(state_names: Sequence[str], state: str = "omega"
                   ) -> tuple[tuple[str, ...], Tensor]:
    """The machines that have a state ``"<m>.<state>"`` and the rows of those states.

    A machine is the part of a state name before its last ``"."`` (``"G1.omega"`` -> ``"G1"``,
    ``"area1.G3.omega"`` -> ``"area1.G3"``); names without a ``"."`` belong to no machine.

    Parameters
    ----------
    state_names : sequence of str, length n
        The state names (e.g. ``ModalResult.state_names``).
    state : str, default "omega"
        The state that makes a device a machine (its rotor speed).

    Returns
    -------
    machines : tuple of str, length n_machines
        In the order of their ``state`` rows in ``state_names``.
    index : torch.LongTensor, shape (n_machines,)
        ``state_names[index[i]] == f"{machines[i]}.{state}"``.

    Raises
    ------
    ValueError
        When no name is ``"<m>.<state>"`` (the message lists a few of the names), or ``state``
        is empty or contains ``"."``.

    Examples
    --------
    >>> machine_states(["G1.delta", "G1.omega", "EX1.Efd", "G2.delta", "G2.omega"])
    (('G1', 'G2'), tensor([1, 4]))
    """
    names = _check_names(state_names)
    state = _check_state(state)
    machines, rows = [], []
    for i, nm in enumerate(names):
        head, dot, tail = nm.rpartition(".")
        if dot and head and tail == state:
            machines.append(head)
            rows.append(i)
    if not machines:
        shown = ", ".join(repr(s) for s in names[:6]) + (", ..." if len(names) > 6 else "")
        raise ValueError(f"state {state!r} is not present: no state name is '<machine>.{state}' "
                         f"(state_names: {shown})")
    return tuple(machines), torch.tensor(rows, dtype=torch.int64)


def _machine_index(result: ModalResult, state: str, index: Any) -> Tensor:
    if index is None:
        return machine_states(result.state_names, state)[1]
    idx = torch.as_tensor(index)
    if idx.ndim != 1 or idx.numel() == 0 or idx.is_floating_point() or idx.is_complex() \
            or idx.dtype == torch.bool:
        raise ValueError(f"index must be a 1-D integer tensor of state rows (machine_states' "
                         f"index), got {index!r}")
    n = result.n_states
    if bool(((idx < 0) | (idx >= n)).any()):
        raise ValueError(f"index must hold state rows in [0, {n}), got {idx.tolist()}")
    return idx.to(torch.int64)


def _mode_tensor(result: ModalResult, mode: Any) -> Tensor:
    n = result.n_states
    if isinstance(mode, bool) or (isinstance(mode, Tensor) and mode.dtype == torch.bool):
        raise TypeError(f"mode must be an int or an integer tensor of mode indices, got {mode!r}")
    if isinstance(mode, (int, np.integer)):
        m = torch.tensor(int(mode), dtype=torch.int64)
    elif isinstance(mode, Tensor):
        if mode.is_floating_point() or mode.is_complex():
            raise TypeError(f"mode must hold integer mode indices, got dtype {mode.dtype}")
        m = mode.to(torch.int64).cpu()
    else:
        raise TypeError(f"mode must be an int or an integer tensor of mode indices, got "
                        f"{type(mode).__name__}")
    if bool(((m < -n) | (m >= n)).any()):
        raise ValueError(f"mode index out of range: mode must lie in [-{n}, {n}) for "
                         f"n = {n} modes, got {m.tolist()}")
    return torch.remainder(m, n)


def _reference(mag: Tensor) -> Tensor:
    """Index (..., 1) of the largest entry of ``mag`` (..., n_machines): the first of the entries
    within ``sqrt(eps)`` of the largest, so that symmetric systems get a deterministic one."""
    top = mag.amax(dim=-1, keepdim=True)
    near = mag >= top * (1.0 - math.sqrt(torch.finfo(mag.dtype).eps))
    return torch.argmax(near.to(torch.int8), dim=-1, keepdim=True)  # argmax: the first maximum


def _normalise(v: Tensor) -> Tensor:
    """Divide each vector (last dim) by its largest-modulus entry (:func:`_reference`)."""
    mag = v.abs()
    top = mag.detach().amax(dim=-1, keepdim=True)
    pivot = torch.gather(v, -1, _reference(mag.detach()))
    nonzero = top > 0
    safe = torch.where(nonzero, pivot, torch.ones_like(pivot))  # a mode without speed entries
    return torch.where(nonzero, v / safe, torch.zeros_like(v))


def mode_shape(result: ModalResult, mode: int | Tensor, state: str = "omega",
               index: Tensor | Sequence[int] | None = None) -> Tensor:
    """The right-eigenvector entries of a mode on the machines' speeds, largest entry 1.

    Parameters
    ----------
    result : ModalResult
        From :func:`powersys.modal.modal_analysis`, batch shape ``(...)``, ``n`` modes.
    mode : int or Tensor of int, shape broadcasting with ``(...)``
        Index (or indices) into the sorted ``result.eigenvalues``; negative values count from
        the end. A tensor of shape ``(...)`` picks one mode per system of the batch; a tensor
        of shape ``(k,)`` with a single system picks ``k`` modes.
    state : str, default "omega"
        The machines' state to read (see :func:`machine_states`); ``"delta"`` gives the angle
        shape (equal to the speed shape of an oscillatory mode in the classical model,
        ``d delta/dt = omega_b omega``).
    index : LongTensor, shape (n_machines,), optional
        The rows of the machines' states, as returned by :func:`machine_states` (computed from
        ``result.state_names`` and ``state`` when omitted).

    Returns
    -------
    Tensor, shape (broadcast of (...) and mode's shape, n_machines), complex
        ``v[index, mode] / v[r, mode]`` with ``r`` the machine of largest ``|v|`` (the first of
        entries equal within ``sqrt(eps)``), so that entry is exactly 1. The machine order is
        that of :func:`machine_states`. A mode with no speed entry at all (exactly zero) gives
        zeros. Differentiable w.r.t. the eigenvectors (the choice of ``r`` is discrete).

    Raises
    ------
    ValueError
        ``state`` not present in the state names, ``mode`` out of range, ``mode``'s shape not
        broadcasting with the batch shape, or a bad ``index``.
    TypeError
        ``result`` not a ModalResult, ``mode`` not integer.
    """
    if not isinstance(result, ModalResult):
        raise TypeError(f"result must be a ModalResult, got {type(result).__name__}")
    rows = _machine_index(result, _check_state(state), index).to(result.right.device)
    m = _mode_tensor(result, mode).to(result.right.device)
    batch = result.batch_shape
    try:
        shape = torch.broadcast_shapes(batch, m.shape)
    except RuntimeError:
        raise ValueError(f"mode has shape {tuple(m.shape)}, which does not broadcast with the "
                         f"batch shape {tuple(batch)} of result") from None
    V = result.right.index_select(-2, rows)  # (..., n_machines, n)
    nm, n = V.shape[-2], V.shape[-1]
    V = V.expand(*shape, nm, n)
    v = torch.gather(V, -1, m.expand(shape)[..., None, None].expand(*shape, nm, 1)).squeeze(-1)
    return _normalise(v)


# --------------------------------------------------------------------------------------------
# classification
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ModeInfo:
    """An oscillatory electromechanical mode of one system (returned by :func:`classify_modes`).

    Attributes
    ----------
    index : int
        Index of the mode in the sorted ``ModalResult.eigenvalues`` (positive imaginary part).
    eigenvalue : complex
        ``sigma + j omega`` [1/s].
    frequency_hz : float
        ``omega / 2 pi``.
    damping : float
        Damping ratio ``zeta = -sigma / |lambda|``.
    kind : str
        ``"local"`` or ``"inter-area"`` (the rule: :func:`classify_modes`).
    group_a : tuple of str
        The machines swinging with the machine of largest ``|shape|`` (it comes first; the
        others in machine order). Empty only for a mode without speed entries.
    group_b : tuple of str
        The machines swinging against group A (may be empty).
    shape : numpy.ndarray, shape (n_machines,), complex128
        The mode shape over *all* machines (:func:`mode_shape`; largest entry 1), read-only.
    participation : dict of str -> float
        The most participating states of the mode, largest first.
    machines : tuple of str
        The machine names, in the order of ``shape``.
    """

    index: int
    eigenvalue: complex
    frequency_hz: float
    damping: float
    kind: str
    group_a: tuple[str, ...]
    group_b: tuple[str, ...]
    shape: np.ndarray
    participation: dict[str, float]
    machines: tuple[str, ...] = ()


def _band(f_band: Any) -> tuple[float, float]:
    try:
        lo, hi = (float(x) for x in f_band)
    except (TypeError, ValueError):
        raise ValueError(f"f_band must be a pair (f_low, f_high) in Hz, got {f_band!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo < hi):
        raise ValueError(f"f_band must be two finite frequencies 0 <= f_low < f_high, got "
                         f"{f_band!r}")
    return lo, hi


def _dominant_areas(group: Sequence[int], mags: np.ndarray, area_of: Sequence[Any]) -> set:
    weight: dict[Any, float] = {}
    for i in group:
        weight[area_of[i]] = weight.get(area_of[i], 0.0) + float(mags[i])
    top = max(weight.values())
    return {a for a, w in weight.items() if w >= top * (1.0 - 1e-9)}


def _kind(group_a: list[int], group_b: list[int], mags: np.ndarray,
          area_of: Sequence[Any] | None) -> str:
    if not group_a or not group_b:
        return "local"
    if area_of is None:
        return "inter-area" if min(len(group_a), len(group_b)) >= 2 else "local"
    dom_a = _dominant_areas(group_a, mags, area_of)
    dom_b = _dominant_areas(group_b, mags, area_of)
    return "inter-area" if dom_a.isdisjoint(dom_b) else "local"


def classify_modes(
    result: ModalResult,
    *,
    state: str = "omega",
    f_band: tuple[float, float] = (0.1, 2.5),
    min_participation: float = 0.1,
    coherency_angle: float = 90.0,
    areas: Mapping[str, int | str] | None = None,
    shape_threshold: float = 0.3,
    participation_states: Sequence[str] = ("delta", "omega"),
    top: int = 5,
    osc_tol: float | None = None,
) -> list[ModeInfo]:
    """The oscillatory electromechanical modes of one system and which machines swing together.

    A mode is listed when it is oscillatory (``Im lambda > osc_tol``; only the member of a
    conjugate pair with positive imaginary part), its frequency lies in ``f_band`` (inclusive)
    and the machines' ``participation_states`` (``"<m>.delta"``, ``"<m>.omega"`` for every
    machine ``m``) together have participation ``>= min_participation`` in it.

    Coherent groups: the machines with ``|shape| > shape_threshold`` (the shape is normalised,
    its largest entry is 1) are split by the angle of their shape entry relative to the largest
    one: within ``±coherency_angle`` of it, group A (the reference machine included), otherwise
    group B. Machines below the threshold belong to neither group. Two groups is a
    simplification: a mode in which three areas swing against each other is still split in two.

    Kind:

    - with ``areas`` (machine -> area): each group's *dominant areas* are the areas holding the
      largest sum of ``|shape|`` over the group's machines (all of them where several tie);
      ``"inter-area"`` when the dominant areas of A and B are disjoint (the groups lie in
      different areas), ``"local"`` otherwise (the machines swinging against each other are in
      the same area; a small entry from another area above the threshold does not change it);
    - without ``areas``: ``"inter-area"`` when *both* groups have at least two machines,
      ``"local"`` when one of them is a single machine (a machine swinging against the others).
      This is a heuristic for systems whose areas are unknown; pass ``areas`` where they are.
    - either way, a mode with group B empty (every swinging machine in phase, e.g. against an
      infinite bus) is ``"local"``.

    Parameters
    ----------
    result : ModalResult
        Of *one* system (batch shape ``()``); for a batch pass ``result.select(i)``.
    state : str, default "omega"
        The machines' speed state (:func:`machine_states`); the shape is read on it.
    f_band : (float, float), default (0.1, 2.5)
        Frequency band [Hz] of electromechanical modes (Kundur 1994, section 12.1).
    min_participation : float in [0, 1], default 0.1
        Smallest summed participation of the machines' ``participation_states``.
    coherency_angle : float in (0, 180), default 90.0
        Half-width [deg] of the coherent cone around the reference machine.
    areas : mapping of str -> int or str, optional
        The area of every machine (missing machines raise ``ValueError``).
    shape_threshold : float in [0, 1), default 0.3
        Machines with ``|shape| <= shape_threshold`` are not grouped (in Kundur's two-area
        system the local mode of one area moves the other area's machines by 0.1-0.25 of its
        own: a lower threshold lists them in its groups).
    participation_states : sequence of str, default ("delta", "omega")
        The machine states whose participation makes a mode electromechanical (names not
        present are ignored; at least one must be present).
    top : int, default 5
        How many states ``ModeInfo.participation`` lists.
    osc_tol : float, optional
        A mode is oscillatory when ``Im lambda > osc_tol`` (default ``sqrt(eps) max(1,
        max |lambda|)``).

    Returns
    -------
    list of ModeInfo
        In the order of ``result.eigenvalues`` (least stable first); empty when no mode
        qualifies.

    Raises
    ------
    ValueError
        A batch where one system is expected, ``state`` or every ``participation_states`` not
        present, machines missing from ``areas``, or out-of-range options (each named).
    TypeError
        ``result`` not a ModalResult.
    """
    if not isinstance(result, ModalResult):
        raise TypeError(f"result must be a ModalResult, got {type(result).__name__}")
    if len(result.batch_shape) != 0:
        raise ValueError(f"result must be the modal analysis of one system, got batch shape "
                         f"{tuple(result.batch_shape)}: pass result.select(i) for system i")
    lo, hi = _band(f_band)
    if not (isinstance(min_participation, (int, float)) and 0.0 <= min_participation <= 1.0):
        raise ValueError(f"min_participation must lie in [0, 1], got {min_participation!r}")
    if not (isinstance(coherency_angle, (int, float)) and 0.0 < coherency_angle < 180.0):
        raise ValueError(f"coherency_angle must lie in (0, 180) degrees, got {coherency_angle!r}")
    if not (isinstance(shape_threshold, (int, float)) and 0.0 <= shape_threshold < 1.0):
        raise ValueError(f"shape_threshold must lie in [0, 1), got {shape_threshold!r}")
    if isinstance(top, bool) or not isinstance(top, (int, np.integer)) or top < 1:
        raise ValueError(f"top must be a positive int, got {top!r}")
    if isinstance(participation_states, str):
        participation_states = (participation_states,)
    names = result.state_names
    machines, rows = machine_states(names, state)
    area_of = None
    if areas is not None:
        if not isinstance(areas, Mapping):
            raise TypeError(f"areas must be a mapping machine name -> area, got "
                            f"{type(areas).__name__}")
        missing = [m for m in machines if m not in areas]
        if missing:
            raise ValueError(f"areas has no area for the machines {missing} (areas must map "
                             f"every machine of {machines})")
        area_of = [areas[m] for m in machines]
    part_rows = [names.index(f"{m}.{s}") for m in machines for s in participation_states
                 if f"{m}.{s}" in names]
    if not part_rows:
        raise ValueError(f"participation_states {tuple(participation_states)} match no state "
                         f"'<machine>.<state>' of the machines {machines}")

    lam = result.eigenvalues.detach().cpu().to(torch.complex128)
    if osc_tol is None:
        tol = math.sqrt(torch.finfo(result.eigenvalues.real.dtype).eps) * max(
            1.0, float(lam.abs().max()))
    else:
        if not (isinstance(osc_tol, (int, float)) and math.isfinite(osc_tol) and osc_tol >= 0):
            raise ValueError(f"osc_tol must be a finite non-negative number, got {osc_tol!r}")
        tol = float(osc_tol)
    part = result.participation.detach().cpu().double()
    em_part = part[part_rows].sum(dim=0)
    freq = lam.imag / (2 * math.pi)
    candidates = [k for k in range(result.n_states)
                  if lam[k].imag > tol and lo <= float(freq[k]) <= hi
                  and float(em_part[k]) >= min_participation]
    if not candidates:
        return []
    shapes_t = mode_shape(result, torch.tensor(candidates), state, rows).detach()
    refs = _reference(shapes_t.abs()).squeeze(-1).cpu().tolist()
    shapes = shapes_t.cpu().to(torch.complex128).numpy()
    zeta = result.damping.detach().cpu().double()
    infos = []
    for k, shape, ref in zip(candidates, shapes, refs, strict=True):
        mags = np.abs(shape)
        rel = np.degrees(np.angle(shape * np.conj(shape[ref])))
        # the reference (|shape| = 1) first; nobody swings in a mode without speed entries
        swinging = [ref] + [i for i in range(len(machines)) if i != ref]
        swinging = [i for i in swinging if mags[i] > shape_threshold]
        group_a = [i for i in swinging if abs(rel[i]) <= coherency_angle]
        group_b = [i for i in swinging if abs(rel[i]) > coherency_angle]
        order = torch.argsort(part[:, k], descending=True, stable=True)[: int(top)].tolist()
        shape = shape.copy()
        shape.setflags(write=False)
        infos.append(ModeInfo(
            index=k,
            eigenvalue=complex(lam[k]),
            frequency_hz=float(freq[k]),
            damping=float(zeta[k]),
            kind=_kind(group_a, group_b, mags, area_of),
            group_a=tuple(machines[i] for i in group_a),
            group_b=tuple(machines[i] for i in group_b),
            shape=shape,
            participation={names[i]: float(part[i, k]) for i in order},
            machines=machines,
        ))
    return infos


def modes_table(infos: Sequence[ModeInfo], top: int = 3) -> str:
    """A printable table of classified modes (one line each), like ``ModalResult.table``.

    Parameters
    ----------
    infos : sequence of ModeInfo
        From :func:`classify_modes`.
    top : int, default 3
        How many participating states to list per mode.

    Returns
    -------
    str
        Header and one line per mode: index, real and imaginary part, ``zeta``, ``f``, kind,
        ``group A vs group B`` and the most participating states.

    Examples
    --------
    >>> info = ModeInfo(3, complex(-0.1, 4.0), 0.6366, 0.025, "inter-area", ("G1", "G2"),
    ...                 ("G3", "G4"), np.ones(4, complex), {"G1.omega": 0.3},
    ...                 ("G1", "G2", "G3", "G4"))
    >>> print(modes_table([info]))
    Electromechanical modes: 1; groups A vs B swing against each other
     mode    real [1/s]   imag [rad/s]      zeta    f [Hz]  kind        groups (A vs B)  ...
        3      -0.10000       +4.00000    0.0250    0.6366  inter-area  G1, G2 vs G3, G4  ...
    """
    if isinstance(top, bool) or not isinstance(top, (int, np.integer)) or top < 1:
        raise ValueError(f"top must be a positive int, got {top!r}")
    infos = list(infos)
    for i, info in enumerate(infos):
        if not isinstance(info, ModeInfo):
            raise TypeError(f"infos[{i}] must be a ModeInfo, got {type(info).__name__}")
    groups = [f"{', '.join(m.group_a)} vs {', '.join(m.group_b) or '-'}" for m in infos]
    width = max([len("groups (A vs B)")] + [len(g) for g in groups])
    lines = [
        f"Electromechanical modes: {len(infos)}; groups A vs B swing against each other",
        f"{'mode':>5}  {'real [1/s]':>12}  {'imag [rad/s]':>13}  {'zeta':>8}  {'f [Hz]':>8}  "
        f"{'kind':<10}  {'groups (A vs B)':<{width}}  most participating states (factor)",
    ]
    for info, grp in zip(infos, groups, strict=True):
        states = ", ".join(f"{nm} {p:.3f}" for nm, p in list(info.participation.items())[:top])
        lam = info.eigenvalue
        lines.append(
            f"{info.index:>5}  {lam.real:>12.5f}  {lam.imag:>+13.5f}  {info.damping:>8.4f}  "
            f"{info.frequency_hz:>8.4f}  {info.kind:<10}  {grp:<{width}}  {states}"
        )
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------
# compass plot
# --------------------------------------------------------------------------------------------
def plot_compass(shape: Tensor | np.ndarray | Sequence[complex], machines: Sequence[str],
                 ax: Any = None, title: str | None = None):
    """A mode shape as a compass plot: one arrow from the origin per machine, labelled.

    Parameters
    ----------
    shape : Tensor or array, shape (n_machines,), complex
        E.g. :func:`mode_shape` of one mode or ``ModeInfo.shape``.
    machines : sequence of str, length n_machines
        The labels (e.g. ``ModeInfo.machines``).
    ax : matplotlib.axes.Axes, optional
        Draw into this axes; by default a new ``Figure`` is built (object-oriented API, no
        pyplot state, Agg-safe).
    title : str, optional
        Axes title.

    Returns
    -------
    matplotlib.figure.Figure
        The arrows are annotations (``ax.texts`` with an ``arrow_patch``, ``xy`` the tip) in
        colours ``C0``, ``C1``, ...; a dashed circle of radius ``max |shape|``, equal aspect,
        axes ``Re`` and ``Im``.
    """
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    z = shape.detach().cpu().numpy() if isinstance(shape, Tensor) else np.asarray(shape)
    if z.dtype == object or not np.issubdtype(z.dtype, np.number):
        raise TypeError(f"shape must be a numeric (complex) array, got dtype {z.dtype}")
    z = z.astype(np.complex128)
    if z.ndim != 1 or z.size == 0:
        raise ValueError(f"shape must have shape (n_machines,), got {z.shape}")
    if not np.all(np.isfinite(z)):
        raise ValueError("shape must be finite")
    if isinstance(machines, str) or not isinstance(machines, Sequence):
        raise TypeError(f"machines must be a sequence of str, got {type(machines).__name__}")
    labels = [str(m) for m in machines]
    if len(labels) != z.size:
        raise ValueError(f"machines has {len(labels)} names but shape has {z.size} entries")

    if ax is None:
        fig = Figure(figsize=(5.0, 5.0), layout="constrained")
        ax = fig.add_subplot()
    else:
        fig = ax.figure
    radius = float(np.abs(z).max()) or 1.0
    ax.add_patch(Circle((0.0, 0.0), radius, fill=False, linestyle=(0, (4, 3)), linewidth=0.7,
                        edgecolor="0.6"))
    ax.axhline(0.0, color="0.75", linewidth=0.6)
    ax.axvline(0.0, color="0.75", linewidth=0.6)
    for i, (w, name) in enumerate(zip(z, labels, strict=True)):
        color = f"C{i % 10}"
        ax.annotate("", xy=(w.real, w.imag), xytext=(0.0, 0.0),
                    arrowprops=dict(arrowstyle="-|>", color=color, linewidth=1.6,
                                    shrinkA=0.0, shrinkB=0.0))
        tip = w / abs(w) if abs(w) > 0 else 1.0 + 0j
        ax.text(w.real + 0.06 * radius * tip.real, w.imag + 0.06 * radius * tip.imag, name,
                color=color, fontsize="small", ha="center", va="center")
    lim = 1.25 * radius
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.set_xlabel("Re")
    ax.set_ylabel("Im")
    if title is not None:
        ax.set_title(title)
    return fig


# --------------------------------------------------------------------------------------------
# tracking a named mode through a sweep
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class NamedModeTrack:
    """A mode picked by its kind at the first point and followed through a sweep.

    Attributes
    ----------
    info : ModeInfo
        The picked mode at the first point (:func:`classify_modes`).
    points : Tensor, shape (m, 2), complex
        The tracked pair at each of the ``m`` points of the sweep: column 0 the member that
        starts with positive imaginary part, column 1 its conjugate (where the pair meets the
        real axis they continue as two real modes, :func:`powersys.tracking.track_modes`).
    track : ModeTrack
        The whole continuation, ``alpha`` from 0 to ``m - 1`` (point ``i`` at ``alpha = i``).
    """

    info: ModeInfo
    points: Tensor
    track: Any

    @property
    def eigenvalue(self) -> Tensor:
        """The tracked mode (column 0 of ``points``) at each point, shape (m,), complex."""
        return self.points[:, 0]

    @property
    def frequency_hz(self) -> Tensor:
        """``|Im| / 2 pi`` of :attr:`eigenvalue`, shape (m,)."""
        return self.eigenvalue.imag.abs() / (2 * math.pi)

    @property
    def damping(self) -> Tensor:
        """Damping ratio of :attr:`eigenvalue`, shape (m,) (0 at the origin)."""
        lam = self.eigenvalue
        mag = lam.abs()
        return torch.where(mag > 0, -lam.real / torch.where(mag > 0, mag, 1.0),
                           torch.zeros_like(mag))


def _stack_points(As: Any) -> Tensor:
    if isinstance(As, Tensor):
        A = As
    elif isinstance(As, np.ndarray):
        A = torch.as_tensor(As)
    elif isinstance(As, Sequence) and not isinstance(As, str) and len(As) > 0:
        A = torch.stack([a if isinstance(a, Tensor) else torch.as_tensor(np.asarray(a))
                         for a in As])
    else:
        raise TypeError(f"As must be a tensor (m, n, n) or a sequence of (n, n) matrices, got "
                        f"{type(As).__name__}")
    if A.ndim != 3 or A.shape[-1] != A.shape[-2] or A.shape[0] < 2:
        raise ValueError(f"As must hold m >= 2 state matrices of one system, shape (m, n, n), "
                         f"got {tuple(A.shape)} (for a batch, call once per system)")
    if not A.is_floating_point():
        A = A.to(torch.get_default_dtype())
    return A.detach()


def track_named_mode(
    As: Tensor | Sequence[Tensor] | np.ndarray,
    state_names: Sequence[str],
    kind: str = "inter-area",
    *,
    areas: Mapping[str, int | str] | None = None,
    classify_options: Mapping[str, Any] | None = None,
    **track_options: Any,
) -> NamedModeTrack:
    """Pick the least-damped mode of a kind at the first point of a sweep and follow it.

    The mode is chosen by :func:`classify_modes` on ``As[0]`` (among the modes of ``kind``, the
    least damped), then both members of its pair are followed through the sweep by
    :func:`powersys.tracking.track_modes` (MAC + proximity continuation) on the piecewise
    linear path ``A(alpha) = (1 - t) As[i] + t As[i + 1]``, ``alpha = i + t``, one segment per
    pair of neighbouring points (restarting each segment at the exact eigenvalues it ended
    with). The interpolated matrices between the points are not systems of the sweep; a
    sweep too coarse for the mode's changes can follow the wrong branch where two modes pass
    close, as any continuation can.

    Parameters
    ----------
    As : Tensor or array, shape (m, n, n), or sequence of m (n, n) matrices, m >= 2
        State matrices of one system at the points of the sweep (e.g. over loading).
    state_names : sequence of str, length n
        ``"<device>.<state>"`` names (see :func:`machine_states`).
    kind : {"inter-area", "local"}, default "inter-area"
        Which kind of mode to follow.
    areas : mapping of str -> int or str, optional
        Passed to :func:`classify_modes`.
    classify_options : mapping, optional
        Other keyword arguments of :func:`classify_modes` (``f_band``, ``state``, ...).
    **track_options
        Passed to :func:`powersys.tracking.track_modes` (``max_step``, ``mac_min``, ...; not
        ``alpha``).

    Returns
    -------
    NamedModeTrack
        ``info`` at the first point, ``points`` (m, 2), ``track`` (the joined continuation).

    Raises
    ------
    ValueError
        ``kind`` unknown, no mode of that kind at the first point (the kinds found are named),
        ``As`` not ``(m, n, n)``, ``alpha`` among ``track_options``.
    RuntimeError
        From :func:`powersys.tracking.track_modes` where the continuation fails.
    """
    from .tracking import ModeTrack, track_modes  # the existing continuation (same layer)

    if kind not in MODE_KINDS:
        raise ValueError(f"kind must be one of {MODE_KINDS}, got {kind!r}")
    if "alpha" in track_options:
        raise ValueError("alpha is set by the sweep (0 ... m - 1); remove it from track_options")
    A = _stack_points(As)
    opts = dict(classify_options or {})
    if "areas" in opts:
        raise ValueError("pass areas as the areas argument, not in classify_options")
    speed_rows = machine_states(_check_names(state_names), opts.get("state", "omega"))[1]
    first = modal_analysis(A[0], state_names,
                           em_states=tuple(state_names[int(r)] for r in speed_rows))
    infos = classify_modes(first, areas=areas, **opts)
    chosen = [m for m in infos if m.kind == kind]
    if not chosen:
        found = sorted({m.kind for m in infos})
        raise ValueError(f"no {kind} mode at the first point of the sweep (classify_modes found "
                         f"{len(infos)} modes, kinds {found})")
    info = min(chosen, key=lambda m: m.damping)
    lam0 = complex(info.eigenvalue)
    cdt = torch.complex128 if A.dtype == torch.float64 else torch.complex64
    current = torch.tensor([lam0, lam0.conjugate()], dtype=cdt)
    points = [current.to(torch.complex128)]
    alphas = [torch.zeros(1, dtype=torch.float64)]
    paths = [current.to(torch.complex128)[None]]
    macs = [torch.ones(1, 2, dtype=torch.float64)]
    vectors = None
    for i in range(A.shape[0] - 1):
        A0, A1 = A[i], A[i + 1]

        def matrix_fn(a: float, A0: Tensor = A0, A1: Tensor = A1, i: int = i) -> Tensor:
            t = a - i
            return (1.0 - t) * A0 + t * A1

        seg = track_modes(matrix_fn, current, alpha=(float(i), float(i + 1)), **track_options)
        current = seg.eigenvalue
        points.append(current.to(torch.complex128).cpu())
        alphas.append(seg.alpha[1:].double().cpu())
        paths.append(seg.path[1:].to(torch.complex128).cpu())
        macs.append(seg.mac[1:].double().cpu())
        vectors = seg.vectors
    track = ModeTrack(alpha=torch.cat(alphas), path=torch.cat(paths), vectors=vectors,
                      mac=torch.cat(macs))
    return NamedModeTrack(info=info, points=torch.stack(points), track=track)
