"""The dynamics of a multi-machine system: named states, the network solve and the state equations.

:class:`GridModel` turns a :class:`powersys.system.System` into a batched, differentiable
differential-algebraic model (docs/network.md sections 2-5):

* every machine in its own dq frame (:mod:`powersys.machines`), its stator an EMF behind a 2x2
  impedance, i.e. a Norton source ``I = I_src(x) - Y_g(δ) V`` in the common frame;
* the network in the common (R, I) frame with the bus admittance matrix (lines, transformers,
  shunts, the constant-impedance share of the loads, fault shunts), the constant-current and
  constant-power shares of the loads as nonlinear injections, and infinite buses as fixed
  voltages;
* the algebraic network equations solved by Newton's method on the real 2n-vector of bus
  voltages, with an analytic Jacobian: to convergence for equilibria and linearisation (where
  one final step with the Jacobian held fixed gives the implicit-function derivative exactly),
  and a fixed number of warm-started iterations inside a simulation step;
* TCSC devices changing their branch's reactance, and controllers connected from named signals
  to ports (:class:`powersys.signals.Loop`);
* an angle reference: in a system without an infinite bus the rotor angles are measured in the
  frame of a reference machine (``reference``, by default the slack generator), whose own angle
  is then no state, so the system has no spurious zero eigenvalue from the angles' common
  rotation (the usual reference-machine formulation, e.g. Sauer & Pai 1998, ch. 7; with
  ``D = 0`` and no governor the uniform speed mode remains an exact zero: physical, not
  spurious).

States are named ``"<device>.<state>"`` (``"G1.delta"``, ``"G1.omega"``, ``"G1.Eq_p"``,
``"G1.exc.v_r"``, ``"TCSC1.X"``, ``"W1.omega_r"``, ``"G1.exciter.ctrl.washout"``...;
:attr:`GridModel.state_names`,
:meth:`GridModel.index`), laid out device group by device group, then the loops. Everything is
batched over the operating points of a power flow (and over the controllers' parameters), in
float32 or float64, and follows the model's device.

Examples
--------
>>> from powersys.cases import two_area
>>> model = GridModel(two_area())
>>> op = model.operating_point()
>>> model.reference, len(model.state_names), model.state_names[:3]
('G3', 23, ('G1.delta', 'G2.delta', 'G4.delta'))
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, NamedTuple

import torch
from torch import Tensor

from . import loadflow, ybus
from .facts import TCSCGroup
from .farms import FarmGroup
from .governors import GOVERNOR_GROUPS
from .machines import EXCITER_GROUPS, MACHINE_GROUPS, ExciterGroup
from .plant import Signals, prepare_controller
from .signals import Loop, pade_rates
from .system import System

__all__ = ["GridModel", "GridOperatingPoint", "NetworkSolveError", "PowerFlow", "power_flow"]

logger = logging.getLogger(__name__)


#: the farms' pole time constants [s] (those a farm model has; fastest_time_constant)
_FARM_TIME_CONSTANTS = ("T_conv", "T_pitch", "T_q", "T_rv", "T_g", "T_antiwindup")
#: power-flow rounds at most for farms whose steady output depends on their bus voltage
_FARM_ROUNDS = 30


class NetworkSolveError(RuntimeError):
    """The network equations did not converge (e.g. a voltage collapse after a disturbance)."""


@dataclass(frozen=True, eq=False)
class PowerFlow:
    """A system's power flow (:meth:`GridModel.power_flow`); tensors (..., n_bus / n_gen /
    n_load).

    Attributes
    ----------
    result : powersys.loadflow.LoadFlowResult
        The bus-level solution (``V``, ``theta``, net injections ``P``, ``Q``, ``at_limit``).
    P_gen, Q_gen : Tensor, shape (..., n_gen)
        Each generator's output [pu, system base]: a PV or PQ generator's own set point (a PQ
        one's Q too), the rest of its bus's generation shared among the bus's slack (P) and
        voltage-holding (Q) generators in proportion to their ratings.
    P_load, Q_load : Tensor, shape (..., n_load)
        The loads' nominal powers this flow was solved with [pu, system base].
    wind_speed : Tensor, shape (..., n_farm)
        The farms' wind speeds [m/s].
    farm_rotors : tuple of dict
        Each farm's steady state at its wind speed (and bus voltage, for a SCIG farm).
    """

    result: loadflow.LoadFlowResult
    P_gen: Tensor
    Q_gen: Tensor
    P_load: Tensor
    Q_load: Tensor
    wind_speed: Tensor
    farm_rotors: tuple = ()

    @property
    def V(self) -> Tensor:
        """Bus voltage magnitudes (..., n_bus) [pu]."""
        return self.result.V

    @property
    def theta(self) -> Tensor:
        """Bus voltage angles (..., n_bus) [rad]."""
        return self.result.theta


@dataclass(frozen=True, eq=False)
class GridOperatingPoint:
    """A (batched) equilibrium of a :class:`GridModel`; tensors have the batch shape ``(...)``.

    Attributes
    ----------
    model : GridModel
    flow : PowerFlow
        The power flow it was initialised from.
    x0 : Tensor, shape (..., n_states)
        The state vector.
    V0 : Tensor, shape (..., n_bus, 2)
        Bus voltages (real and imaginary part, common frame) [pu].
    torque : Tensor, shape (..., n_gen)
        Mechanical torque of each machine at the equilibrium [pu, machine base] (system order
        of generators; a governed machine's torque then follows its governor).
    efd : Tensor, shape (..., n_gen)
        Field voltage (constant EMF of a classical machine) [pu]; for a machine with an exciter
        the equilibrium value of the exciter's output.
    vref : Tensor, shape (..., n_exc)
        Voltage references of the exciters.
    pref : Tensor, shape (..., n_gov)
        Power references of the governors (system order of the governed machines).
    load_V0 : Tensor, shape (..., n_load)
        The power-flow voltage magnitude at each load (the reference of its ZIP laws).
    load_P, load_Q : Tensor, shape (..., n_load)
        The loads' powers at ``load_V0`` [pu, system base].
    delta_ref : Tensor, shape (...)
        The reference machine's (constant) rotor angle (zeros without a reference).
    signal0 : Tensor, shape (..., n_loops)
        The loops' signals at the equilibrium (their deviations are what the controllers see).
    farm_V_set : Tensor, shape (..., n_farm)
        The farms' voltage set points (their buses' power-flow voltages).
    farm_terms : tuple
        The farms' wind-speed factors (:func:`powersys.wind.speed_terms`).
    """

    model: GridModel
    flow: PowerFlow
    x0: Tensor
    V0: Tensor
    torque: Tensor
    efd: Tensor
    vref: Tensor
    pref: Tensor
    load_V0: Tensor
    load_P: Tensor
    load_Q: Tensor
    delta_ref: Tensor
    signal0: Tensor
    farm_V_set: Tensor
    farm_terms: tuple = ()

    @property
    def batch_shape(self) -> torch.Size:
        return self.x0.shape[:-1]

    def state(self, name: str) -> Tensor:
        """The equilibrium value of state ``name``, shape (...)."""
        return self.x0[..., self.model.index(name)]


@dataclass
class _Partition:
    """The rows (2n,) of the real network equations split three ways, and where the model's
    stamps land in the reduced equations (:class:`_Reduction`).

    A bus is fixed when it is an infinite bus (its voltage known), active when a block of its
    rows changes between evaluations (a load, farm, TCSC end, salient machine or fault at it:
    :attr:`GridModel._active_buses`), passive otherwise. ``matrix`` maps the model's constant
    flat positions in the (2n, 2n) matrix to positions in the active block (row-major) with one
    spare entry after it, where every entry outside the block goes; ``rows`` maps its constant
    row positions to the right-hand side ``cat(b_a, spare, b_p)``, the fixed rows to the spare.
    The fault shunts enter at ``fault_buses`` only (active buses), the others being zero.
    """

    act: Tensor  # rows (2 n_a,) of the active buses
    pas: Tensor  # rows (2 n_p,) of the passive buses
    fix: Tensor  # rows (2 n_f,) of the fixed (infinite) buses
    order: Tensor | None  # positions (2n,) that put cat(v_a, v_p, v_f) in bus order (None: it is)
    matrix: dict[int, Tensor]  # id of a flat-position tensor -> positions in the active block
    rows: dict[int, Tensor]  # id of a row-position tensor -> positions in cat(b_a, spare, b_p)
    buses: dict[int, Tensor | None]  # id of a bus tensor -> its places among the active buses
    # the TCSC entries in an active row and a fixed column: their right-hand-side positions and
    # the fixed voltage they multiply, negated (0 elsewhere); None where there are none
    tcsc_rhs: tuple[Tensor, Tensor] | None
    fault_buses: Tensor  # (n_fb,) the buses whose fault shunts enter the equations
    fault_blocks: Tensor  # (4 n_fb,) their diagonal blocks' positions in the active block


@dataclass
class _Reduction:
    """The network equations with the fixed buses' voltages moved to the right-hand side and
    the passive buses eliminated once (a Schur complement) for one branch status and fault.

    With ``a``, ``p`` and ``f`` the rows of :class:`_Partition`, ``J_ap``, ``J_pa``, ``J_pp``
    and ``J_pf`` are the static matrix's, and ``v_f`` is known, so ``(J_aa - C) v_a = b_a' -
    M b_p'`` and ``v_p = N b_p' - K v_a`` with ``b' = b - J_.f v_f`` and the constants ``N =
    J_pp^-1``, ``K = N J_pa``, ``M = J_ap N``, ``C = J_ap K``: one solve of the active rows per
    evaluation instead of all of them (Kron's reduction, generalised to keep the eliminated
    voltages; Kundur 1994 §12.1). Only the active block and the right-hand side are assembled
    per evaluation, into these constants."""

    part: _Partition
    base: Tensor  # (..., 4 n_a^2 + 1): the static J_aa - C row-major, then the spare entry (0)
    b0: Tensor  # (..., 2 n_a + 1 + 2 n_p): the static -J_.f v_f at cat(a, spare, p)
    v_f: Tensor  # (2 n_f,) the fixed voltages
    # the TCSC entries' constants E, K_g, K_b times the branches' status (..., n_tcsc, 16)
    tcsc: tuple[Tensor, Tensor, Tensor] | None
    M_T: Tensor | None  # (..., 2 n_p, 2 n_a + 1): M transposed, a zero column for the spare
    N_T: Tensor | None  # (..., 2 n_p, 2 n_p) (None, as M_T and K_T, without passive buses)
    K_T: Tensor | None  # (..., 2 n_a, 2 n_p)


@dataclass
class _LinearNetwork:
    """The network equations of one evaluation with the injections left out, reduced to the
    active rows: ``A v_a = r`` (:class:`_Reduction`), and the passive rows' right-hand side
    from which their voltages follow."""

    A: Tensor  # (..., 4 n_a^2 + 1): the active block row-major, then the spare entry
    r: Tensor  # (..., 2 n_a + 1): the right-hand side, then the spare entry
    b_p: Tensor | None  # (..., 2 n_p): the passive rows' b' (None without passive buses)
    red: _Reduction


@dataclass
class _Stator:
    """A machine group's stator admittance ``Z^-1 = [[a, b], [c, a]]`` (machine base) and its
    common-frame form ``T^T Z^-1 T`` on the system base: ``[[a_s + h sin 2δ, k - h cos 2δ],
    [-k - h cos 2δ, a_s - h sin 2δ]]`` with ``a_s, b_s, c_s`` = ``a, b, c`` times the machines'
    rating over the system base, ``h = (b_s + c_s)/2`` and ``k = (b_s - c_s)/2`` (``h = 0``: no
    saliency, a constant admittance)."""

    a: Tensor
    b: Tensor
    c: Tensor
    salient: bool  # any h != 0
    resistive: bool  # any R_a != 0
    blocks: tuple[Tensor, Tensor]  # positions and mask of the members' diagonal 2x2 blocks
    rows: Tensor  # positions (2 n,) of the members' buses in the real voltage vector
    # the source T^T Z^-1 E = sin δ (E_d P_d + E_q P_q) + cos δ (E_d Q_d + E_q Q_q), per member
    # (n, 2) with the rows of infinite buses zeroed: P_d = (a, c), Q_d = (c, -a), P_q = (b, a),
    # Q_q = (a, -b) (system base)
    src_Pd: Tensor
    src_Qd: Tensor
    src_Pq: Tensor
    src_Qq: Tensor
    # the salient admittance T^T Z^-1 T = base + sin 2δ H_s + cos 2δ H_c, per member (n, 4)
    # entries 00, 01, 10, 11, masked like ``blocks``: base = (a_s, k, -k, a_s),
    # H_s = h (1, 0, 0, -1), H_c = h (0, -1, -1, 0); with sin 2δ = 2 sin δ cos δ and
    # cos 2δ = 1 - 2 sin² δ it is adm_c + sin δ cos δ adm_sc + sin² δ adm_ss, adm_c = base +
    # H_c, adm_sc = 2 H_s, adm_ss = -2 H_c (no trigonometric call beyond sin δ and cos δ)
    adm_base: Tensor
    adm_c: Tensor
    adm_sc: Tensor
    adm_ss: Tensor


class _StatorTerms(NamedTuple):
    """A machine group's terms at its states (:meth:`GridModel._stator_terms`)."""

    sin: Tensor  # sin δ (..., n)
    cos: Tensor  # cos δ
    Ed: Tensor | None  # the EMF in the dq frames (None: the model has no d-axis EMF)
    Eq: Tensor
    source: Tensor  # Norton current T^T Z^-1 E (..., 2 n), system base
    admittance: Tensor | None  # entries (..., 4 n) of T^T Z^-1 T of a salient group, else None


def _broadcast(*shapes: Sequence[int]) -> torch.Size:
    """``torch.broadcast_shapes``, without its cost (some 20 µs a call) where the shapes that
    are not empty are equal (the usual case on the hot path)."""
    given = [shape for shape in shapes if len(shape)]
    if not given:
        return torch.Size(())
    first = given[0]
    if all(shape == first for shape in given[1:]):
        return torch.Size(first)
    return torch.broadcast_shapes(*shapes)


def _expanded(tensors: Sequence[Tensor], batch: torch.Size) -> list[Tensor]:
    """Each of ``tensors`` (..., k_i) expanded to the batch shape ``batch``."""
    return [t if t.shape[:-1] == batch else t.expand(*batch, t.shape[-1]) for t in tensors]


def _mul22(A: Tensor, B: Tensor) -> Tensor:
    """Products of 2x2 blocks, ``A (..., 2, 2) @ B (..., 2, k)``, as broadcast multiply-adds
    (which a compiler fuses, unlike a batched matmul of tiny matrices)."""
    return A[..., :, 0, None] * B[..., None, 0, :] + A[..., :, 1, None] * B[..., None, 1, :]


def _block_solve(A: Tensor, b: Tensor) -> Tensor:
    """Solve ``A x = b`` for a matrix of 2x2 blocks ``A`` (..., n, n, 2, 2) and ``b``
    (..., n, 2) by block Gaussian elimination without pivoting, unrolled over the n block rows.

    The pivots are the buses' 2x2 diagonal blocks of the real admittance form (with the
    machines' stator admittances, or identities at infinite buses), which the Schur
    complements keep nonsingular for a connected network with admittance to ground (the
    admittance matrix's leading blocks are those of the network with the later buses
    grounded); each pivot is inverted in closed form."""
    rows, rhs = [], []
    while A.shape[-3] > 0:
        P = A[..., 0, 0, :, :]
        p00, p01, p10, p11 = P[..., 0, 0], P[..., 0, 1], P[..., 1, 0], P[..., 1, 1]
        det = p00 * p11 - p01 * p10
        inv = torch.stack((torch.stack((p11, -p01), -1), torch.stack((-p10, p00), -1)),
                          -2) / det[..., None, None]
        R = _mul22(inv[..., None, :, :], A[..., 0, 1:, :, :])  # (..., m-1, 2, 2)
        c = _mul22(inv, b[..., 0, :, None])[..., 0]  # (..., 2)
        col = A[..., 1:, 0, :, :]  # (..., m-1, 2, 2)
        A = A[..., 1:, 1:, :, :] - _mul22(col[..., :, None, :, :], R[..., None, :, :, :])
        b = b[..., 1:, :] - _mul22(col, c[..., None, :, None])[..., 0]
        rows.append(R)
        rhs.append(c)
    x: list[Tensor] = []
    for R, c in zip(reversed(rows), reversed(rhs), strict=True):  # back substitution
        if x:
            later = torch.stack(x, -2)  # (..., m-1, 2), the solved later blocks in order
            c = c - _mul22(R, later[..., None]).sum(-3)[..., 0]
        x.insert(0, c)
    return torch.stack(x, -2)


def _cat(tensors: Sequence[Tensor]) -> Tensor:
    """``torch.cat(tensors, -1)``, without a copy for one tensor."""
    return tensors[0] if len(tensors) == 1 else torch.cat(list(tensors), -1)


def _take(t: Tensor, sel: Tensor | None, dim: int = -1) -> Tensor:
    """``t`` at the positions ``sel`` along ``dim`` (all of ``t`` for None)."""
    return t if sel is None else t.index_select(dim, sel)


def _gather(parts: Sequence[Tensor], members: Sequence[Tensor], like: Tensor) -> Tensor:
    """One (..., n_gen) tensor of the groups' ``parts`` (..., n_group) at their ``members``."""
    out = torch.zeros_like(like)
    for part, idx in zip(parts, members, strict=True):
        out = out.index_copy(-1, idx, part.expand(like[..., idx].shape))
    return out


@dataclass
class _Loads:
    """The nonlinear (constant-current and constant-power) shares of the loads."""

    bus: Tensor  # (n_load,) long
    c: dict[int, tuple[Tensor, Tensor]] = field(default_factory=dict)  # exponent -> (cr, ci)
    v_low2: Tensor | None = None  # V_low^2 (n_load,)


class GridModel:
    """The dynamic model of a :class:`~powersys.system.System` (see the module docstring).

    Parameters
    ----------
    system : System
    loops : sequence of powersys.signals.Loop
        Controllers from signals to ports (a PSS on ``"<gen>.exciter"``, a damping controller
        on a TCSC).
    reference : str, "auto" or None
        The generator whose rotor frame measures the angles; ``"auto"`` (default): the slack
        generator where the system has no infinite bus, none otherwise; None: every angle in
        the synchronous frame (as ANDES does; the angles' common rotation is then a zero
        eigenvalue).
    dtype : torch.dtype
        float64 (default) or float32.
    device : torch.device or str, optional

    Attributes
    ----------
    state_names : tuple of str
        ``"<device>.<state>"`` for every state, in state-vector order.
    machines, exciters, governors, tcscs : list of device groups
        One group per model type present (:mod:`powersys.devices`).
    farm_group : powersys.farms.FarmGroup or None
        The wind farms.
    generator_names : tuple of str
        The generators in system order (the order of ``torque``, ``efd`` and the outputs).
    exciter_names : tuple of str
        The generators with an exciter, in the order of the ``u_exc`` input.
    tcsc_names : tuple of str
        The TCSC devices, in the order of the ``u_tcsc`` input.

    Raises
    ------
    ValueError
        A loop on an unknown port, or a controller that reads its signal's rate connected to a
        signal without one (a network signal); an unknown reference generator.
    """

    #: Newton iterations of the network solve inside a simulation step (warm started)
    step_iterations = 3

    def __init__(self, system: System, *, loops: Sequence[Loop] = (),
                 reference: str | None = "auto", dtype: torch.dtype = torch.float64,
                 device: torch.device | str | None = None) -> None:
        if not isinstance(system, System):
            raise TypeError(f"system must be a powersys.system.System, got {type(system).__name__}")
        if dtype not in (torch.float32, torch.float64):
            raise TypeError(f"dtype must be torch.float32 or torch.float64, got {dtype}")
        if device is not None and torch.device(device).type == "meta":
            raise ValueError("device 'meta' holds no values: the model solves its equilibrium "
                             "on construction; give a device with memory ('cpu', 'cuda')")
        if isinstance(loops, (str, bytes)) or not isinstance(loops, Sequence):
            raise TypeError(f"loops must be a sequence of powersys.signals.Loop, got "
                            f"{type(loops).__name__}")
        self.system = system
        self.dtype, self.device = dtype, torch.device(device) if device is not None else None
        self.n_bus = len(system.buses)
        self.omega_b = 2.0 * torch.pi * system.f0
        gens = system.generators
        self.generator_names = tuple(g.name for g in gens)
        self.gen_bus = self._long([system.bus_index(g.bus) for g in gens])
        self.gen_scale = self._real([g.S_rated_mva / system.base_mva for g in gens])
        self.machines, self.machine_members = self._device_groups(MACHINE_GROUPS, "machine", "")
        self.exciters, self.exciter_members = self._device_groups(EXCITER_GROUPS, "exciter",
                                                                  ".exc")
        self.exciter_names = tuple(gens[int(i)].name for m in self.exciter_members for i in m)
        self.governors, self.governor_members = self._device_groups(GOVERNOR_GROUPS, "governor",
                                                                    ".gov")
        self.tcsc_names = tuple(t.name for t in system.tcscs)
        self.tcscs = ([TCSCGroup(self.tcsc_names, system.tcscs, dtype=dtype, device=device)]
                      if system.tcscs else [])
        self.farm_group = (FarmGroup(system.farms, dtype=dtype, device=device)
                           if system.farms else None)
        self.farm_bus = self._long([system.bus_index(f.bus) for f in system.farms])
        self.reference = self._reference(reference)
        self._groups: list = self.machines + self.exciters + self.governors + self.tcscs
        self._prepare_network()
        self._prepare_loops(loops)
        self._layout()
        #: :meth:`state_bounds`, computed once (the simulator's projection after every step)
        self.bounds = self.state_bounds()

    def _device_groups(self, registry: Mapping[type, type], attribute: str, suffix: str
                       ) -> tuple[list, list[Tensor]]:
        """One group per parameter class of the generators' ``attribute`` (their machine,
        exciter or governor) found in ``registry``, its devices named ``"<generator><suffix>"``,
        and each group's generator indices (system order)."""
        gens = self.system.generators
        groups, members = [], []
        for cls, group_cls in registry.items():
            found = [i for i, g in enumerate(gens) if type(getattr(g, attribute)) is cls]
            if found:
                groups.append(group_cls([gens[i].name + suffix for i in found],
                                        [getattr(gens[i], attribute) for i in found],
                                        dtype=self.dtype, device=self.device))
                members.append(self._long(found))
        return groups, members

    def _reference(self, reference: str | None) -> str | None:
        if reference == "auto":
            if self.system.infinite_buses:
                return None
            slack = [g.name for g in self.system.generators if g.control == "slack"]
            return slack[0] if slack else None
        if reference is not None and reference not in self.generator_names:
            raise ValueError(f"reference must be 'auto', None or a generator of the system "
                             f"{self.generator_names}, got {reference!r}")
        return reference

    def _layout(self) -> None:
        """The state vector: every group's states kind-major, the loops', less the reference
        machine's angle."""
        full: list[str] = []
        for grp in self._groups:
            full += grp.state_names
        if self.farm_group is not None:
            full += self.farm_group.state_names
        for loop in self.loops:
            full += loop.state_names
        self._full_names = tuple(full)
        ref = None if self.reference is None else f"{self.reference}.delta"
        self._ref_position = None if ref is None else full.index(ref)
        keep = [i for i, name in enumerate(full) if name != ref]
        self._keep = self._long(keep)
        self.state_names: tuple[str, ...] = tuple(full[i] for i in keep)
        self._index = {n: i for i, n in enumerate(self.state_names)}

    def _prepare_loops(self, loops: Sequence[Loop]) -> None:
        self.loops = tuple(loops)
        names = [loop.name for loop in self.loops]
        if len(set(names)) != len(names):
            raise ValueError(f"loop names must be unique, got {names}")
        self._loop_ports = []
        for loop in self.loops:
            if not isinstance(loop, Loop):
                raise TypeError(f"loops must hold powersys.signals.Loop objects, got {loop!r}")
            if loop.port.endswith(".exciter") and loop.port[:-8] in self.exciter_names:
                self._loop_ports.append(("exciter", self.exciter_names.index(loop.port[:-8])))
            elif loop.port in self.tcsc_names:
                self._loop_ports.append(("tcsc", self.tcsc_names.index(loop.port)))
            else:
                ports = [f"{g}.exciter" for g in self.exciter_names] + list(self.tcsc_names)
                raise ValueError(f"loop {loop.name!r}: unknown port {loop.port!r}; the ports of "
                                 f"system {self.system.name!r} are {ports}")
            self._check_signal(loop)
        self.prepare_loops()

    def prepare_loops(self) -> None:
        """Prepare the loops' controllers again from their current parameters
        (``controller.prepare()``, which may precompute from them).

        A controller's parameters changed in place (an optimiser's step) are seen by the
        model's state equations only after this; :func:`powersys.transient.simulate_system`
        and :func:`powersys.linear.linearize_system` call it at their start.
        """
        self._prepared = [prepare_controller(loop.controller) for loop in self.loops]

    def _check_signal(self, loop: Loop) -> None:
        sig = loop.signal
        for attr, kind in (("generator", "generator"), ("a", None), ("b", None),
                           ("branch", "branch")):
            name = getattr(sig, attr, None)
            if name is None:
                continue
            if kind == "branch":
                self.system.branch(name)
            elif kind == "generator" or type(sig).__name__.startswith("Speed"):
                self.system.generator(name)
            else:
                self.system.bus_index(name)
        if not sig.has_rate and loop.reads_rate():
            raise ValueError(f"loop {loop.name!r}: {type(loop.controller).__name__} reads the "
                             f"rate of its signal, which {type(sig).__name__} does not have "
                             "(connect it to a speed signal, or use a controller of the signal "
                             "alone such as a LeadLag)")

    # ---- helpers ----------------------------------------------------------------------
    def _real(self, values) -> Tensor:
        return torch.tensor(values, dtype=self.dtype, device=self.device)

    def _long(self, values) -> Tensor:
        return torch.tensor(values, dtype=torch.long, device=self.device)

    @property
    def n_states(self) -> int:
        return len(self.state_names)

    @property
    def n_gen(self) -> int:
        return len(self.generator_names)

    def state_bounds(self) -> tuple[Tensor, Tensor]:
        """Lower and upper bounds (n_states,) of the states: the limits of the states a
        non-windup limiter holds (the static exciter's and SEXS's field voltage, the TCSC's
        reactance, TGOV1's valve), else infinite.

        The non-windup rates stop a limited state at its limit in continuous time, but an RK4
        step can carry it past; the simulator projects every step back onto these bounds, as
        the SMIB simulator does (``ClosedLoop.state_bounds``).
        """
        lo = torch.full((len(self._full_names),), -math.inf, dtype=self.dtype,
                        device=self.device)
        hi = torch.full_like(lo, math.inf)
        off = 0
        for grp in self._groups:
            for i, kind in enumerate(grp.state_kinds):
                if kind in grp.bounds:
                    low, high = grp.bounds[kind]
                    sl = slice(off + i * grp.n, off + (i + 1) * grp.n)
                    lo[sl], hi[sl] = getattr(grp, low), getattr(grp, high)
            off += grp.n_states
        return lo[self._keep], hi[self._keep]

    def fastest_time_constant(self) -> tuple[float, str]:
        """The smallest pole time constant of the devices [s] and ``"<device>.<parameter>"``
        naming it (an explicit integrator needs a step well below it; RK4 is stable for
        ``dt < 2.78 T`` on a mode ``-1/T``). Zero time constants (bypassed blocks) and the
        controllers' own time constants are not counted."""
        best = (math.inf, "")
        for grp in self._groups:
            for name in grp.time_constants:
                for device, value in zip(grp.names, getattr(grp, name).tolist(), strict=True):
                    if 0.0 < value < best[0]:
                        best = (value, f"{device}.{name}")
        for site in self.system.farms:
            for name in _FARM_TIME_CONSTANTS:
                value = getattr(site.farm, name, 0.0)
                if 0.0 < value < best[0]:
                    best = (value, f"{site.name}.{name}")
        return best

    def index(self, name: str) -> int:
        """Position of state ``name`` in the state vector (``KeyError`` listing a few names)."""
        try:
            return self._index[name]
        except KeyError:
            hint = (f" (the angle of the reference machine {self.reference!r} is no state)"
                    if name == f"{self.reference}.delta" else "")
            raise KeyError(f"no state {name!r}{hint}; states are e.g. "
                           f"{self.state_names[:6]}") from None

    def indices(self, names: Sequence[str]) -> Tensor:
        """Positions of several states, a LongTensor."""
        return self._long([self.index(n) for n in names])

    def unpack(self, x: Tensor, delta_ref: Tensor | None = None
               ) -> tuple[list[dict[str, Tensor]], list[Tensor]]:
        """The states of each device group by kind, each (..., n_devices of the group), then the
        farms' block (..., n_farm_states) where the system has farms, and each loop's states
        (..., n_loop_states); ``delta_ref`` (...) fills in the reference machine's angle."""
        if self._ref_position is not None:
            if delta_ref is None:
                raise ValueError("unpack needs delta_ref with a reference machine")
            batch = _broadcast(x.shape[:-1], delta_ref.shape)
            x = x.expand(*batch, x.shape[-1])
            p = self._ref_position
            x = torch.cat((x[..., :p], delta_ref.expand(batch)[..., None], x[..., p:]), -1)
        out, off = [], 0
        for grp in self._groups:  # a slice per kind (cheaper than unflatten and unbind)
            n = grp.n
            out.append({k: x[..., off + i * n:off + (i + 1) * n]
                        for i, k in enumerate(grp.state_kinds)})
            off += grp.n_states
        if self.farm_group is not None:
            out.append(x[..., off:off + self.farm_group.n_states])
            off += self.farm_group.n_states
        loops = []
        for loop in self.loops:
            n = len(loop.state_names)
            loops.append(x[..., off:off + n])
            off += n
        return out, loops

    def pack(self, states: Sequence[Mapping[str, Tensor]],
             loops: Sequence[Tensor] = ()) -> Tensor:
        """Inverse of :meth:`unpack` (broadcasting to a common batch shape; the reference
        machine's angle dropped); the farms' entry is their per-farm state lists."""
        parts = []
        for grp, s in zip(self._groups, states, strict=False):
            parts += [s[k] for k in grp.state_kinds]
        if self.farm_group is not None:
            parts += self.farm_group.join(states[len(self._groups)])
        parts += list(loops)
        batch = _broadcast(*(p.shape[:-1] for p in parts))
        full = torch.cat(_expanded(parts, batch), dim=-1)
        return full if self._ref_position is None else full[..., self._keep]

    # ---- network ----------------------------------------------------------------------
    def _prepare_network(self) -> None:
        sys = self.system
        br = sys.branches
        self.branch_names = tuple(b.name for b in br)
        self.br_from = self._long([sys.bus_index(b.from_bus) for b in br])
        self.br_to = self._long([sys.bus_index(b.to_bus) for b in br])
        self.br_r = self._real([b.r for b in br])
        self.br_x = self._real([b.x for b in br])
        self.br_b = self._real([getattr(b, "b", 0.0) for b in br])
        self.br_tap = self._real([getattr(b, "tap", 1.0) for b in br])
        self.br_shift = self._real([math.radians(getattr(b, "shift_deg", 0.0)) for b in br])
        self.br_status = self._real([float(b.in_service) for b in br])
        self.tcsc_branch = self._long([self.branch_names.index(t.branch) for t in sys.tcscs])
        f, t = self.br_from[self.tcsc_branch], self.br_to[self.tcsc_branch]
        n = self.n_bus
        self._tcsc_flat = torch.cat([f * n + f, f * n + t, t * n + f, t * n + t])
        self._Y_static: tuple[Tensor | None, Tensor | None] = (None, None)
        self._L_static: tuple[Tensor | None, Tensor | None] = (None, None)
        g = [0.0] * self.n_bus
        bsh = [0.0] * self.n_bus
        for s in sys.shunts:
            g[sys.bus_index(s.bus)] += s.g
            bsh[sys.bus_index(s.bus)] += s.b
        self.shunt_g, self.shunt_b = self._real(g), self._real(bsh)
        self.load_bus = self._long([sys.bus_index(ld.bus) for ld in sys.loads])
        self.load_P = self._real([ld.P for ld in sys.loads])
        self.load_Q = self._real([ld.Q for ld in sys.loads])
        self.load_pmix = self._real([list(ld.p_mix) for ld in sys.loads]).reshape(-1, 3)
        self.load_qmix = self._real([list(ld.q_mix) for ld in sys.loads]).reshape(-1, 3)
        self.load_vlow = self._real([ld.V_low for ld in sys.loads])
        self._load_vlow2 = self.load_vlow * self.load_vlow
        self.inf_bus = self._long([sys.bus_index(s.bus) for s in sys.infinite_buses])
        self.inf_V = self._real([[s.V * math.cos(math.radians(s.angle_deg)),
                                  s.V * math.sin(math.radians(s.angle_deg))]
                                 for s in sys.infinite_buses]).reshape(-1, 2)
        fixed = torch.zeros(self.n_bus, dtype=torch.bool, device=self.device)
        fixed[self.inf_bus] = True
        self.fixed_bus = fixed
        self._load_blocks = self._block_positions(self.load_bus, self.load_bus)
        f, t = self.br_from[self.tcsc_branch], self.br_to[self.tcsc_branch]
        self._prepare_tcsc_stamps()
        self._free_rows = (~fixed).to(self.dtype).repeat_interleave(2)  # (2n,)
        v_fixed = torch.zeros(self.n_bus, 2, dtype=self.dtype, device=self.device)
        if len(self.inf_bus):
            v_fixed = v_fixed.index_copy(0, self.inf_bus, self.inf_V)
        self._v_fixed = v_fixed.flatten()
        self._load_rows = self._row_positions(self.load_bus)
        self._farm_blocks = self._block_positions(self.farm_bus, self.farm_bus)
        self._farm_rows = self._row_positions(self.farm_bus)
        #: per injection's block positions (by id): the negated block mask and the row mask,
        #: each None where it is all ones (no injection at an infinite bus: nothing to mask)
        self._injection_masks = {
            id(pos): (None if bool(mask.all()) else -mask,
                      None if bool(mask.all()) else mask[::2])
            for pos, mask in (self._load_blocks, self._farm_blocks)}
        # the machines' buses as a slice where they are consecutive (a view, not a gather)
        gb = self.gen_bus.tolist()
        consecutive = gb == list(range(gb[0], gb[0] + len(gb))) if gb else False
        self._gen_rows: Tensor | slice = slice(gb[0], gb[0] + len(gb)) if consecutive else \
            self.gen_bus
        self._stators = [self._stator(grp, members)
                         for grp, members in zip(self.machines, self.machine_members, strict=True)]
        # a group's members as an index into system order, None where they are all of them
        every = list(range(self.n_gen))
        self._machine_sel = [None if m.tolist() == every else m for m in self.machine_members]
        self._exciter_sel = [None if m.tolist() == every else m for m in self.exciter_members]
        self._joined_cache: dict[tuple[int, ...], Tensor] = {}
        #: the loads' nonlinear shares present: (exponent, column of p_mix/q_mix)
        self._load_exponents = tuple(
            (k, col) for k, col in ((1, 1), (0, 2))
            if bool((self.load_pmix[:, col] != 0).any() or (self.load_qmix[:, col] != 0).any()))
        # the buses whose blocks of the network matrix change between evaluations (without a
        # fault); the others are eliminated once per branch status and faulted buses (_reduction)
        active = torch.zeros(self.n_bus, dtype=torch.bool, device=self.device)
        for buses in (self.load_bus, self.farm_bus, self.br_from[self.tcsc_branch],
                      self.br_to[self.tcsc_branch]):
            active[buses] = True
        for st, members in zip(self._stators, self.machine_members, strict=True):
            if st.salient:
                active[self.gen_bus[members]] = True
        self._active_buses = active & ~fixed
        self._partitions: dict[tuple[tuple[bool, ...], tuple[bool, ...]], _Partition] = {}
        self._reductions: dict[tuple[int, int], tuple[Any, Any, _Reduction]] = {}
        #: the partition of a compiled step not prepared for its fault buses: every free bus
        #: active, since its fault input may be non-zero at any of them
        self._free_partition = self._partition(~fixed, ~fixed)
        #: the branch status and reduction a compiled step solves (prepare_compiled_step)
        self._compiled_network: tuple[Tensor | None, _Reduction] | None = None

    def _prepare_tcsc_stamps(self) -> None:
        """Constants of the TCSC branches' π admittances: each of the four entries ``ff, ft,
        tf, tt`` (over the TCSCs) is ``g = c_g g_s + d_g b_s``, ``b = c_b g_s + d_b b_s + e_b``
        in the series admittance ``g_s + j b_s`` (ybus.branch_admittances)."""
        k = self.tcsc_branch
        self._tcsc_r, self._tcsc_x = self.br_r[k], self.br_x[k]
        self._tcsc_r2 = self._tcsc_r * self._tcsc_r
        #: every TCSC branch without resistance (its series conductance 0)
        self._tcsc_lossless = not bool((self._tcsc_r != 0).any())
        tap, half_b = self.br_tap[k], self.br_b[k] / 2
        cs, sn = torch.cos(self.br_shift[k]) / tap, torch.sin(self.br_shift[k]) / tap
        inv2, one, zero = 1.0 / (tap * tap), torch.ones_like(tap), torch.zeros_like(tap)
        self._tcsc_cg = torch.cat([inv2, -cs, -cs, one])
        self._tcsc_dg = torch.cat([zero, sn, -sn, zero])
        self._tcsc_cb = torch.cat([zero, -sn, sn, zero])
        self._tcsc_db = torch.cat([inv2, -cs, -cs, one])
        self._tcsc_eb = torch.cat([half_b * inv2, zero, zero, half_b])
        # the same in the real matrix: per TCSC its blocks ff, ft, tf, tt, each with the
        # entries 00, 01, 10, 11 ([[g, -b], [b, g]]), as g_s K_g + b_s K_b + E (n_tcsc, 16)
        f, t = self.br_from[k], self.br_to[k]
        positions, mask = self._block_positions(torch.stack((f, f, t, t), -1).flatten(),
                                                torch.stack((f, t, f, t), -1).flatten())
        mask = mask.reshape(-1, 16)

        def entries(cg: Tensor, cb: Tensor) -> Tensor:  # g = cg, b = cb per block -> (n, 16)
            cg, cb = cg.reshape(4, -1).mT, cb.reshape(4, -1).mT  # (n_tcsc, 4 blocks)
            return torch.stack((cg, -cb, cb, cg), -1).flatten(-2) * mask

        self._tcsc_positions = positions
        self._tcsc_Kg = entries(self._tcsc_cg, self._tcsc_cb)
        self._tcsc_Kb = entries(self._tcsc_dg, self._tcsc_db)
        self._tcsc_E = entries(torch.zeros_like(self._tcsc_eb), self._tcsc_eb)

    def _stator(self, grp, members: Tensor) -> _Stator:
        Ra, Xd, Xq = grp.impedance()
        det = Ra * Ra + Xd * Xq
        a, b, c = Ra / det, Xq / det, -Xd / det
        scale = self.gen_scale[members]
        a_s, b_s, c_s = a * scale, b * scale, c * scale
        h, k = (b + c) / 2 * scale, (b - c) / 2 * scale
        buses = self.gen_bus[members]
        rows = self._row_positions(buses)
        free = self._free_rows[rows].reshape(-1, 2)  # (n, 2): 0 at an infinite bus's rows
        blocks = self._block_positions(buses, buses)
        mask = blocks[1].reshape(-1, 4)
        zero = torch.zeros_like(h)
        base = torch.stack((a_s, k, -k, a_s), -1) * mask
        H_s = torch.stack((h, zero, zero, -h), -1) * mask
        H_c = torch.stack((zero, -h, -h, zero), -1) * mask
        return _Stator(
            a, b, c, bool((h != 0).any()), bool((Ra != 0).any()),
            blocks, rows,
            torch.stack((a_s, c_s), -1) * free, torch.stack((c_s, -a_s), -1) * free,
            torch.stack((b_s, a_s), -1) * free, torch.stack((a_s, -b_s), -1) * free,
            base, base + H_c, 2.0 * H_s, -2.0 * H_c)

    def _row_positions(self, buses: Tensor) -> Tensor:
        """Positions (2 m,) of the buses' real and imaginary parts in the real voltage vector."""
        return torch.stack((2 * buses, 2 * buses + 1), -1).flatten()

    def branch_reactance(self, X_tcsc: Tensor | None = None) -> Tensor:
        """The branch reactances (..., n_branch) with the TCSCs' ``X`` (..., n_tcsc) in series
        (default: their steady ``X_0``)."""
        if not self.tcscs:
            return self.br_x
        X = self.tcscs[0].X0 if X_tcsc is None else X_tcsc
        batch = X.shape[:-1]
        return self.br_x.expand(*batch, len(self.branch_names)).index_add(
            -1, self.tcsc_branch, -X)

    def admittance(self, *, status: Tensor | None = None, fault: Tensor | None = None,
                   op: GridOperatingPoint | None = None, load_scale: Tensor | None = None,
                   X_tcsc: Tensor | None = None) -> Tensor:
        """The bus admittance matrix, complex (..., n_bus, n_bus).

        The branches without a TCSC and the shunts are assembled once per branch status
        (:func:`powersys.ybus.build_ybus`, validated); the TCSC branches, the loads' impedance
        shares and the fault shunts are added to it at every call.

        Parameters
        ----------
        status : Tensor, shape (..., n_branch), optional
            Branch in-service flags (1 in, 0 out; default: the system's).
        fault : Tensor, complex, shape (..., n_bus), optional
            Extra shunt admittance at each bus (a fault: ``1/(r_f + j x_f)``) [pu].
        op : GridOperatingPoint, optional
            With it, the constant-impedance share of each load at ``op`` is included (its
            admittance ``(P z_p - j Q z_q) / V0^2``, consumed); without it, no load (the power
            flow's network).
        load_scale : Tensor, shape (..., n_load), optional
            Multiplies each load (a load step).
        X_tcsc : Tensor, shape (..., n_tcsc), optional
            The TCSCs' reactances (default their ``X_0``).
        """
        Y = self._static_admittance(status)
        n = self.n_bus
        diag = torch.arange(n, device=self.device) * (n + 1)
        if op is not None and len(self.system.loads):
            Y = self._add_flat(Y, diag[self.load_bus],
                               torch.complex(*self._load_impedance(op, load_scale)))
        if self.tcscs:
            Y = self._add_flat(Y, self._tcsc_flat,
                               torch.complex(*self._tcsc_stamps(X_tcsc, status)))
        if fault is not None:
            Y = self._add_flat(Y, diag, fault)
        return Y

    def _static_admittance(self, status: Tensor | None) -> Tensor:
        """The branches without a TCSC and the shunts (cached for the last ``status`` object,
        which a simulation keeps between its events; statuses are never changed in place)."""
        cached_status, cached = self._Y_static
        if cached is not None and status is cached_status:
            return cached
        st = self.br_status if status is None else status
        if self.tcscs:
            st = st.index_fill(-1, self.tcsc_branch, 0.0)
        Y = ybus.build_ybus(self.n_bus, self.br_from, self.br_to, self.br_r, self.br_x,
                            self.br_b, self.br_tap, self.br_shift, st, shunt_g=self.shunt_g,
                            shunt_b=self.shunt_b)
        self._Y_static = (status, Y)
        return Y

    def _load_impedance(self, op: GridOperatingPoint, load_scale: Tensor | None
                        ) -> tuple[Tensor, Tensor]:
        """The loads' constant-impedance shares as consumed admittances ``(g, b)`` (..., n_load):
        ``(P z_p - j Q z_q) / V0^2``."""
        inv = op.load_V0.reciprocal() ** 2
        if load_scale is not None:
            inv = inv * load_scale
        return op.load_P * self.load_pmix[:, 0] * inv, -op.load_Q * self.load_qmix[:, 0] * inv

    @staticmethod
    def _add_flat(Y: Tensor, flat: Tensor, values: Tensor) -> Tensor:
        """``Y`` (..., n, n) with ``values`` (..., m) added at the flat positions ``flat``."""
        n = Y.shape[-1]
        batch = _broadcast(Y.shape[:-2], values.shape[:-1])
        Yf = Y.expand(*batch, n, n).reshape(*batch, n * n)
        values = values.to(Y.dtype).expand(*batch, values.shape[-1])
        return Yf.index_add(-1, flat, values).reshape(*batch, n, n)

    def static_matrix(self, status: Tensor | None = None) -> Tensor:
        """The network's matrix without TCSC branches, loads and faults (the part that only the
        branch status changes), in the real form of :meth:`rates`' network solve.

        The real (2 n_bus, 2 n_bus) matrix of the bus admittances, flattened (..., 4 n_bus^2),
        the infinite buses' rows identities, plus the constant stator admittances of the
        machines without saliency. Cached for the last ``status`` object (a simulation keeps
        it between its events; statuses are never changed in place).

        Parameters
        ----------
        status : Tensor, shape (..., n_branch), optional
            Branch in-service flags (default: the system's).
        """
        cached_status, cached = self._L_static
        if cached is not None and status is cached_status:
            return cached
        Y = self._static_admittance(status)
        G, B = Y.real, Y.imag
        L = torch.stack((torch.stack((G, -B), -1), torch.stack((B, G), -1)), -3)  # (...,n,2,n,2)
        eye = torch.eye(self.n_bus, dtype=self.dtype, device=self.device)
        ident = eye[:, None, :, None] * torch.eye(2, dtype=self.dtype, device=self.device)[
            None, :, None, :]
        L = torch.where(self.fixed_bus[:, None, None, None], ident, L).flatten(-4)
        for st in self._stators:
            if not st.salient:
                L = L.index_add(-1, st.blocks[0], st.adm_base.flatten())
        self._L_static = (status, L)
        return L

    def prepare_compiled_step(self, status: Tensor | None = None,
                              fault_buses: Sequence[str] | None = None) -> None:
        """Build the reduced network that :meth:`rates` solves inside ``torch.compile`` for
        the branch ``status``, with fault shunts possible at ``fault_buses`` only.

        A compiled step cannot choose its active buses from the values of its ``fault`` input,
        so they are fixed here: the model's own (loads, farms, TCSC ends, salient machines)
        and ``fault_buses``; the other free buses are eliminated once, and the fault input's
        entries at them are ignored. Its constants are read by the compiled graph as inputs,
        so a call after every change of topology (a trip) keeps one graph for the whole run.
        Without a call for the ``status`` a compiled step is given, it solves every free bus
        as active (correct for a fault anywhere, but an unrolled elimination over all of them).

        Parameters
        ----------
        status : Tensor, shape (..., n_branch), optional
            Branch in-service flags (default: the system's); the object the step is given.
        fault_buses : sequence of str, optional
            The buses at which the step's fault input may be non-zero (a run's
            :class:`~powersys.transient.BusFault` buses); default: every bus.

        Raises
        ------
        KeyError
            A bus name the system does not have.
        """
        if fault_buses is None:
            part = self._free_partition
        else:
            faulted = torch.zeros(self.n_bus, dtype=torch.bool, device=self.device)
            for bus in fault_buses:
                faulted[self.system.bus_index(bus)] = True
            part = self._partition(self._active_buses | faulted, faulted)
        prepared = self._compiled_network
        if prepared is not None and prepared[0] is status and prepared[1].part is part:
            return
        self._compiled_network = (status, self._reduce(self.static_matrix(status), part, status))

    @staticmethod
    def _entries(g: Tensor, b: Tensor, mask: Tensor | None = None) -> Tensor:
        """The 2x2 blocks ``[[g, -b], [b, g]]`` (..., 4 m) of admittances ``g + j b`` (..., m),
        entry-major per block, times ``mask`` where given."""
        blocks = torch.stack((g, -b, b, g), -1).flatten(-2)
        return blocks if mask is None else blocks * mask

    def _linear_network(self, status, fault, op, load_scale, X_tcsc,
                        salient: Sequence[tuple[_Stator, Tensor]], sources) -> _LinearNetwork:
        """The network equations without the nonlinear injections, reduced to the active rows
        (:class:`_Reduction`): the loads' impedance shares, the TCSC branches, the fault shunts
        and the salient machines' admittances (``(stator, entries (..., 4 n))`` pairs) added to
        the active block in one ``index_add``; the machines' Norton currents (``(rows, values
        (..., 2 n))`` pairs) and the TCSC entries at the infinite buses' columns on the
        right-hand side."""
        red = self._reduction(status, fault)
        part = red.part
        blocks, values, rows, currents = [], [], [], []  # blocks: positions in the active block
        if op is not None and len(self.system.loads):
            blocks.append(part.matrix[id(self._load_blocks[0])])
            values.append(self._entries(*self._load_impedance(op, load_scale),
                                        self._load_blocks[1]))
        if self.tcscs:
            entries = self._tcsc_entries(X_tcsc, red)
            blocks.append(part.matrix[id(self._tcsc_positions)])
            values.append(entries)
            if part.tcsc_rhs is not None:
                rows.append(part.tcsc_rhs[0])
                currents.append(entries * part.tcsc_rhs[1])
        if fault is not None and part.fault_buses.numel():
            g, b = (fault.real, fault.imag) if fault.is_complex() else (fault[..., 0],
                                                                        fault[..., 1])
            blocks.append(part.fault_blocks)
            values.append(self._entries(g.index_select(-1, part.fault_buses),
                                        b.index_select(-1, part.fault_buses)))
        for st, entries in salient:
            blocks.append(part.matrix[id(st.blocks[0])])
            values.append(entries)
        for st_rows, current in sources:  # (their rows at infinite buses go to the spare)
            rows.append(part.rows[id(st_rows)])
            currents.append(current)
        batch = _broadcast(red.base.shape[:-1], red.b0.shape[:-1],
                           *(t.shape[:-1] for t in values + currents))
        A = red.base
        if values:
            A = A.expand(*batch, A.shape[-1]).index_add(
                -1, self._joined(blocks),
                _cat(_expanded(values, batch)))
        b = red.b0.expand(*batch, red.b0.shape[-1])
        if currents:
            b = b.index_add(-1, self._joined(rows), _cat(_expanded(currents, batch)))
        if red.M_T is None:
            return _LinearNetwork(A, b, None, red)
        na1 = red.M_T.shape[-1]
        b_p = b[..., na1:]  # row vectors: the constants' products are mm
        return _LinearNetwork(A, b[..., :na1] - b_p @ red.M_T, b_p, red)

    def _partition(self, active: Tensor, faulted: Tensor) -> _Partition:
        """The :class:`_Partition` of the rows for the buses ``active`` (n_bus,) bool (the fixed
        buses never active; the first free bus made active where none is, so that every
        solve has a block) with fault shunts at the buses ``faulted`` (n_bus,) bool (a subset
        of ``active``; those at fixed buses dropped), cached per pair of sets."""
        active = active & ~self.fixed_bus
        faulted = faulted & ~self.fixed_bus
        if not bool(active.any()):
            active = active.clone()
            active[int((~self.fixed_bus).nonzero()[0])] = True
        key = (tuple(active.tolist()), tuple(faulted.tolist()))
        if key in self._partitions:
            return self._partitions[key]
        n2 = 2 * self.n_bus
        rows = torch.arange(n2, device=self.device)
        is_act, is_fix = active.repeat_interleave(2), self.fixed_bus.repeat_interleave(2)
        act, fix, pas = rows[is_act], rows[is_fix], rows[~is_act & ~is_fix]
        na2 = act.numel()
        place = torch.full((n2,), -1, dtype=torch.long, device=self.device)
        place[act] = torch.arange(na2, device=self.device)
        slot = torch.full((n2,), na2, dtype=torch.long, device=self.device)
        slot[act] = place[act]
        slot[pas] = na2 + 1 + torch.arange(pas.numel(), device=self.device)

        def block(flat: Tensor) -> Tensor:  # flat positions -> the active block (or the spare)
            i, j = place[flat // n2], place[flat % n2]
            return torch.where((i >= 0) & (j >= 0), i * na2 + j, na2 * na2)

        matrix = {id(t): block(t) for t in
                  [self._load_blocks[0], self._tcsc_positions, self._farm_blocks[0]]
                  + [st.blocks[0] for st in self._stators]}
        fault_buses = faulted.nonzero()[:, 0]
        fault_blocks = block(self._block_positions(fault_buses, fault_buses)[0])
        rows_map = {id(t): slot[t] for t in
                    [self._load_rows, self._farm_rows] + [st.rows for st in self._stators]}
        bus_place = place[0::2] // 2
        buses = {id(t): (bus_place[t] if bool((bus_place[t] >= 0).all()) else None)
                 for t in (self.load_bus, self.farm_bus)}
        r, c = self._tcsc_positions // n2, self._tcsc_positions % n2
        cross = (place[r] >= 0) & is_fix[c]
        tcsc_rhs = None
        if bool(cross.any()):
            v_fix = torch.where(cross, -self._v_fixed[c], 0.0)
            tcsc_rhs = (torch.where(cross, slot[r], na2), v_fix)
        whole = torch.cat((act, pas, fix))
        order = None if torch.equal(whole, rows) else torch.argsort(whole)
        part = _Partition(act, pas, fix, order, matrix, rows_map, buses, tcsc_rhs, fault_buses,
                          fault_blocks)
        self._partitions[key] = part
        return part

    def _reduce(self, L: Tensor, part: _Partition, status: Tensor | None) -> _Reduction:
        """The :class:`_Reduction` of the static matrix ``L`` (..., 4 n_bus^2) of the branch
        ``status`` for ``part``."""
        tcsc = None
        if self.tcscs:
            st = self._tcsc_status(status)[..., None]
            tcsc = (self._tcsc_E * st, self._tcsc_Kg * st, self._tcsc_Kb * st)
        n2 = 2 * self.n_bus
        L = L.unflatten(-1, (n2, n2))
        L_a = L.index_select(-2, part.act)
        base = L_a.index_select(-1, part.act)
        v_f = self._v_fixed.index_select(0, part.fix)
        b_a = -(L_a.index_select(-1, part.fix) @ v_f)
        spare = torch.zeros_like(b_a[..., :1])
        if not part.pas.numel():
            return _Reduction(part, torch.cat((base.flatten(-2), spare), -1),
                              torch.cat((b_a, spare), -1), v_f, tcsc, None, None, None)
        L_p = L.index_select(-2, part.pas)
        L_ap = L_a.index_select(-1, part.pas)
        N = torch.linalg.inv(L_p.index_select(-1, part.pas))
        K = N @ L_p.index_select(-1, part.act)
        b_p = -(L_p.index_select(-1, part.fix) @ v_f)
        M_T = torch.cat(((L_ap @ N).mT, torch.zeros_like(N[..., :1])), -1)
        return _Reduction(part, torch.cat(((base - L_ap @ K).flatten(-2), spare), -1),
                          torch.cat((b_a, spare, b_p), -1), v_f, tcsc, M_T.contiguous(),
                          N.mT.contiguous(), K.mT.contiguous())

    def _reduction(self, status: Tensor | None, fault: Tensor | None) -> _Reduction:
        """The :class:`_Reduction` of the network in force (cached for the last few ``status``
        and ``fault`` objects, which a simulation keeps between its events); inside
        ``torch.compile`` the one :meth:`prepare_compiled_step` built for ``status``, else that
        of the free buses."""
        if torch.compiler.is_compiling():
            prepared = self._compiled_network
            if prepared is not None and prepared[0] is status:
                return prepared[1]
            return self._reduce(self.static_matrix(status), self._free_partition, status)
        key = (id(status), id(fault))
        hit = self._reductions.get(key)
        if hit is not None and hit[0] is status and hit[1] is fault:
            return hit[2]
        faulted = torch.zeros_like(self._active_buses)
        if fault is not None:
            size = fault.abs() if fault.is_complex() else fault.abs().sum(-1)
            faulted = (size.reshape(-1, self.n_bus) != 0).any(0)
        reduction = self._reduce(self.static_matrix(status),
                                 self._partition(self._active_buses | faulted, faulted), status)
        if len(self._reductions) >= 8:
            self._reductions.clear()
        self._reductions[key] = (status, fault, reduction)
        return reduction

    def _joined(self, indices: Sequence[Tensor]) -> Tensor:
        """``torch.cat(indices)`` of the model's constant index tensors, cached by identity."""
        if len(indices) == 1:
            return indices[0]
        key = tuple(id(t) for t in indices)
        cache = self._joined_cache
        if key not in cache:
            cache[key] = torch.cat(list(indices))
        return cache[key]

    def _tcsc_series(self, X_tcsc: Tensor | None) -> tuple[Tensor | None, Tensor]:
        """The series admittance ``g_s + j b_s = 1 / (r + j (x - X))`` of every TCSC branch,
        each (..., n_tcsc) (``X`` default the TCSCs' ``X_0``); ``g_s`` None where every TCSC
        branch has ``r = 0`` (then ``b_s = 1 / (X - x)``)."""
        X = self.tcscs[0].X0 if X_tcsc is None else X_tcsc
        neg_x = X - self._tcsc_x
        if self._tcsc_lossless:
            return None, neg_x.reciprocal()
        z2 = torch.addcmul(self._tcsc_r2, neg_x, neg_x)
        return self._tcsc_r / z2, neg_x / z2

    def _tcsc_status(self, status: Tensor | None) -> Tensor:
        """The TCSC branches' in-service flags (..., n_tcsc) in ``status`` (default the
        system's)."""
        return self.br_status[self.tcsc_branch] if status is None else status[
            ..., self.tcsc_branch]

    def _tcsc_stamps(self, X_tcsc: Tensor | None, status: Tensor | None):
        """The four π admittances ``(g, b)`` (..., 4 n_tcsc) of every TCSC branch (its reactance
        ``x - X``), ``ff, ft, tf, tt`` each over the TCSCs, in the order of ``_tcsc_flat``."""
        g_s, b_s = self._tcsc_series(X_tcsc)
        if g_s is None:
            g_s = torch.zeros_like(b_s)
        st = self._tcsc_status(status)
        gs, bs, st = _cat([g_s] * 4), _cat([b_s] * 4), _cat([st] * 4)  # four entries each
        g = (gs * self._tcsc_cg + bs * self._tcsc_dg) * st
        b = (gs * self._tcsc_cb + bs * self._tcsc_db + self._tcsc_eb) * st
        return g, b

    def _tcsc_entries(self, X_tcsc: Tensor | None, red: _Reduction) -> Tensor:
        """The same π admittances as entries of the real matrix, (..., 16 n_tcsc) in the order
        of ``_tcsc_positions``: ``g_s K_g + b_s K_b + E``, the constants times the branches'
        status in ``red``."""
        g_s, b_s = self._tcsc_series(X_tcsc)
        E, K_g, K_b = red.tcsc
        if g_s is not None:
            E = torch.addcmul(E, g_s[..., None], K_g)
        return torch.addcmul(E, b_s[..., None], K_b).flatten(-2)

    def _block_positions(self, rows: Tensor, cols: Tensor) -> tuple[Tensor, Tensor]:
        """Flat positions (4 m,) of the 2x2 blocks at ``(rows, cols)`` in the (2n, 2n) real
        matrix, entry-major per block ``(00, 01, 10, 11)``, and the mask (4 m,) that zeroes a
        block in an infinite bus's row."""
        n2 = 2 * self.n_bus
        flat = torch.stack([(2 * rows + a) * n2 + 2 * cols + c for a in (0, 1) for c in (0, 1)],
                           -1).flatten()
        free = (~self.fixed_bus[rows]).to(self.dtype)
        return flat, free.repeat_interleave(4)

    def _loads(self, op: GridOperatingPoint, load_scale: Tensor | None) -> _Loads:
        """Coefficients of the current and power shares as injected currents,
        ``I = -c V max(|V|, V_low)^(k-2)`` (each load times ``load_scale`` where given)."""
        out = _Loads(self.load_bus, v_low2=self._load_vlow2)
        for k, col in self._load_exponents:
            p, q = op.load_P * self.load_pmix[:, col], op.load_Q * self.load_qmix[:, col]
            scale = op.load_V0 ** (-k)
            if load_scale is not None:
                scale = scale * load_scale
            out.c[k] = (-p * scale, q * scale)
        return out

    @staticmethod
    def _load_injection(v: Tensor, loads: _Loads) -> tuple[Tensor, Tensor]:
        """The loads' injections linearised at their voltages ``v`` (..., n_load, 2): the
        derivative's entries (..., n_load, 4) (``00, 01, 10, 11``) and ``I(v) - J v``
        (..., n_load, 2).

        For one share ``I = C V m^((k-2)/2)`` (``m = |V|^2`` above ``V_low^2``) ``J v =
        (k - 1) I``, so ``I - J v = (2 - k) I`` above the switch and 0 below it (where the
        share is a constant impedance), and ``J = C + W v^T`` with ``W = -(I - J v)/m``."""
        vr, vi = v[..., 0], v[..., 1]
        m = torch.addcmul(vr * vr, vi, vi)
        low2 = loads.v_low2
        mm = torch.maximum(m, low2)
        A = B = R_r = R_i = None
        for k, (cr, ci) in loads.c.items():  # m^((k-2)/2) for the exponents 1 and 0
            s = mm.rsqrt() if k == 1 else mm.reciprocal() if k == 0 else mm ** ((k - 2) / 2.0)
            Cr, Ci = cr * s, ci * s
            A, B = (Cr, Ci) if A is None else (A + Cr, B + Ci)
            f = 2.0 - k
            if R_r is None:
                R_r, R_i = (Cr, Ci) if f == 1.0 else (f * Cr, f * Ci)
            else:
                R_r, R_i = torch.add(R_r, Cr, alpha=f), torch.add(R_i, Ci, alpha=f)
        above = (m > low2).to(v.dtype)
        rr = torch.addcmul(R_r * vr, R_i, vi, value=-1.0) * above  # I - J v
        ri = torch.addcmul(R_i * vr, R_r, vi) * above
        qr, qi = rr / m, ri / m  # W = -(qr, qi)
        J = torch.stack((torch.addcmul(A, qr, vr, value=-1.0), torch.addcmul(B, qr, vi).neg(),
                         torch.addcmul(B, qi, vr, value=-1.0), torch.addcmul(A, qi, vi, value=-1.0)),
                        -1)
        return J, torch.stack((rr, ri), -1)

    def _stator_terms(self, st: _Stator, grp, s: Mapping[str, Tensor], efd: Tensor
                      ) -> _StatorTerms:
        """A machine group's EMF in its dq frames and its Norton source in the common frame:
        the source ``T^T Z^-1 E`` and, for a salient group, the entries of ``T^T Z^-1 T``
        (:class:`_Stator`), both on the system base, with ``T = [[sin δ, -cos δ], [cos δ,
        sin δ]]`` (``v_dq = T v``)."""
        delta = s["delta"]
        Ed, Eq = grp.emf(s, efd) if grp.d_axis_emf else (None, grp.emf_q(s, efd))
        sn, cs = torch.sin(delta), torch.cos(delta)
        sn1, cs1, Eq1 = sn[..., None], cs[..., None], Eq[..., None]
        if grp.d_axis_emf:
            Ed1 = Ed[..., None]
            p = torch.addcmul(Ed1 * st.src_Pd, Eq1, st.src_Pq)
            q = torch.addcmul(Ed1 * st.src_Qd, Eq1, st.src_Qq)
            src = torch.addcmul(sn1 * p, cs1, q)
        else:
            src = Eq1 * torch.addcmul(sn1 * st.src_Pq, cs1, st.src_Qq)
        entries = None
        if st.salient:
            entries = torch.addcmul(torch.addcmul(st.adm_c, sn1 * cs1, st.adm_sc),
                                    sn1 * sn1, st.adm_ss).flatten(-2)
        return _StatorTerms(sn, cs, Ed, Eq, src.flatten(-2), entries)

    def _with_injections(self, net: _LinearNetwork, voltages: Sequence[Tensor], injections
                         ) -> tuple[Tensor, Tensor]:
        """The active block and right-hand side of ``net`` with the nonlinear injections
        linearised at their buses' ``voltages`` (one (..., m, 2) per injection):
        ``I(v_0 + dv) = I(v_0) + J dv`` puts ``-J`` into the matrix and ``I(v_0) - J v_0`` on
        the right-hand side. ``injections``: ``(buses (m,), blocks, rows, fn)`` with
        ``fn(v at those buses (..., m, 2)) -> (J (..., m, 4), I - J v (..., m, 2))``, the
        derivative of the injected current (entries ``00, 01, 10, 11``) and the linearisation's
        constant (:meth:`_load_injection`, :meth:`powersys.farms.FarmGroup.injection`); their
        buses are active or fixed (whose rows go to the spare entries)."""
        if not injections:
            return net.A, net.r
        part = net.red.part
        blocks, entries, rows, rhs = [], [], [], []
        for vb, (_, (pos, _), row, fn) in zip(voltages, injections, strict=True):
            J_i, r_i = fn(vb)
            neg_mask, row_mask = self._injection_masks[id(pos)]
            blocks.append(part.matrix[id(pos)])
            J_i, r_i = J_i.flatten(-2), r_i.flatten(-2)
            entries.append(J_i.neg() if neg_mask is None else J_i * neg_mask)
            rows.append(part.rows[id(row)])
            rhs.append(r_i if row_mask is None else r_i * row_mask)
        batch = _broadcast(net.A.shape[:-1], net.r.shape[:-1],
                           *(t.shape[:-1] for t in entries + rhs))
        A = net.A.expand(*batch, net.A.shape[-1]).index_add(
            -1, self._joined(blocks), _cat(_expanded(entries, batch)))
        r = net.r.expand(*batch, net.r.shape[-1]).index_add(
            -1, self._joined(rows), _cat(_expanded(rhs, batch)))
        return A, r

    def _injection_voltages(self, net: _LinearNetwork, v_a: Tensor, injections
                            ) -> list[Tensor]:
        """The voltages (..., m, 2) at each injection's buses from the active ones ``v_a``
        (..., 2 n_a) (all of them where an injection is at a fixed bus)."""
        out, v = [], None
        for bus, *_ in injections:
            place = net.red.part.buses[id(bus)]
            if place is not None:
                out.append(v_a.unflatten(-1, (-1, 2)).index_select(-2, place))
            else:
                v = self._recover(net, v_a) if v is None else v
                out.append(v[..., bus, :])
        return out

    @staticmethod
    def _solve(A: Tensor, r: Tensor) -> Tensor:
        """The active buses' voltages (..., 2 n_a) solving the active block ``A`` (..., 4 n_a^2
        + 1) for the right-hand side ``r`` (..., 2 n_a + 1) (each with its spare entry):
        LAPACK's LU eagerly; inside ``torch.compile`` the unrolled block elimination
        :func:`_block_solve`, which the compiler fuses with the rest of the step (LAPACK is a
        call per batch element there)."""
        na2 = r.shape[-1] - 1
        M, rhs = A[..., :-1].unflatten(-1, (na2, na2)), r[..., :-1]
        if torch.compiler.is_compiling():
            na = na2 // 2
            blocks = M.unflatten(-1, (na, 2)).unflatten(-3, (na, 2)).transpose(-3, -2)
            return _block_solve(blocks, rhs.unflatten(-1, (na, 2))).flatten(-2)
        return torch.linalg.solve(M, rhs[..., None])[..., 0]

    @staticmethod
    def _residual(A: Tensor, r: Tensor, v_a: Tensor) -> Tensor:
        """``A v_a - r`` (..., 2 n_a + 1), its spare entry 0 (the active rows' residual of the
        whole network when the other voltages are those :meth:`_recover` gives)."""
        na2 = v_a.shape[-1]
        Av = (A[..., :-1].unflatten(-1, (na2, na2)) @ v_a[..., None])[..., 0]
        return torch.cat((Av - r[..., :-1], torch.zeros_like(r[..., :1]).expand_as(Av[..., :1])),
                         -1)

    def _recover(self, net: _LinearNetwork, v_a: Tensor) -> Tensor:
        """All bus voltages (..., n_bus, 2) from the active ones ``v_a`` (..., 2 n_a): the
        passive ones ``v_p = N b_p' - K v_a`` and the fixed ones."""
        red = net.red
        parts = [v_a]
        if net.b_p is not None:
            parts.append(net.b_p @ red.N_T - v_a @ red.K_T)
        if red.v_f.numel():
            parts.append(red.v_f)
        batch = _broadcast(*(p.shape[:-1] for p in parts))
        v = _cat(_expanded(parts, batch))
        if red.part.order is not None:
            v = v.index_select(-1, red.part.order)
        return v.unflatten(-1, (self.n_bus, 2))

    def solve_network(self, v0: Tensor, net: _LinearNetwork, injections: Sequence = (), *,
                      iterations: int | None = None, tol: float | None = None,
                      max_iter: int = 30, on_failure: str = "raise"
                      ) -> Tensor | tuple[Tensor, Tensor]:
        """Bus voltages (..., n_bus, 2) solving the network equations ``net`` with the
        nonlinear ``injections`` (:meth:`_with_injections`).

        With ``iterations`` a fixed number of Newton steps from ``v0`` (differentiable through
        the steps; the simulator's mode); each step solves the equations with the injections
        linearised at the last iterate. Without, iterate without gradient until every batch
        element's largest residual is below ``tol``, then take one step with the Jacobian held
        fixed, which gives the exact derivative of the solution (the implicit function theorem).
        An element that has not converged after ``max_iter`` steps raises
        :class:`NetworkSolveError` (``on_failure="raise"``), or with ``on_failure="flag"`` keeps
        its start ``v0`` and the call returns ``(v, converged)``, ``converged`` bool (...).
        Only the active rows are iterated (:class:`_Reduction`); the other voltages follow.
        """
        if on_failure not in ("raise", "flag"):
            raise ValueError(f"on_failure must be 'raise' or 'flag', got {on_failure!r}")
        start = [v0[..., bus, :] for bus, *_ in injections]
        if iterations is not None:
            if not injections:  # linear: the first step is the solution
                return self._recover(net, self._solve(net.A, net.r))
            if iterations < 1:
                raise ValueError(f"iterations must be at least 1, got {iterations!r}")
            v_a = self._solve(*self._with_injections(net, start, injections))
            for _ in range(iterations - 1):
                voltages = self._injection_voltages(net, v_a, injections)
                v_a = self._solve(*self._with_injections(net, voltages, injections))
            return self._recover(net, v_a)
        tol = tol if tol is not None else (1e-12 if self.dtype == torch.float64 else 1e-5)
        v_start = v0.flatten(-2).index_select(-1, net.red.part.act)
        with torch.no_grad():
            v_a, voltages = v_start.detach(), [v.detach() for v in start]
            for _ in range(max_iter):
                A, r = self._with_injections(net, voltages, injections)
                F = self._residual(A, r, v_a)
                done = F.abs().amax(-1) < tol  # per element (NaN: not done)
                if bool(done.all()):
                    break
                # the residual form (iterative refinement) reaches the rounding floor
                v_a = torch.where(done[..., None], v_a, v_a - self._solve(A, F))
                voltages = self._injection_voltages(net, v_a, injections)
            if not bool(done.all()):
                worst = float(F.abs().nan_to_num(math.inf).amax())
                if on_failure == "raise":
                    raise NetworkSolveError(
                        f"the network solution did not converge in {max_iter} Newton "
                        f"iterations for {int((~done).sum())} of {done.numel()} batch "
                        f"element(s) (largest mismatch {worst:.3g} pu): a voltage collapse?")
                v_a = torch.where(done[..., None], v_a, v_start.detach().expand_as(v_a))
                voltages = self._injection_voltages(net, v_a, injections)
        A, r = self._with_injections(net, voltages, injections)
        v_a = v_a - self._solve(A.detach(), self._residual(A, r, v_a))
        v = self._recover(net, v_a)
        if on_failure == "flag":
            v = torch.where(done[..., None, None], v, v0.expand_as(v))
            return v, done
        return v

    # ---- state equations --------------------------------------------------------------
    def rates(self, x: Tensor, op: GridOperatingPoint, *, v_guess: Tensor,
              status: Tensor | None = None, fault: Tensor | None = None,
              load_scale: Tensor | None = None, torque_offset: Tensor | None = None,
              u_exc: Tensor | None = None, u_tcsc: Tensor | None = None,
              wind_dv: Tensor | None = None, iterations: int | None = None,
              network_failure: str = "raise") -> tuple[Tensor, dict[str, Tensor]]:
        """State derivatives at ``x``.

        Parameters
        ----------
        x : Tensor, shape (..., n_states)
        op : GridOperatingPoint
            Fixes the torques, references, loads' reference voltages.
        v_guess : Tensor, shape (..., n_bus, 2)
            Start of the network solve (the last solution).
        status, fault, load_scale
            The network in force (:meth:`admittance`; ``fault`` complex (..., n_bus) or as its
            real and imaginary parts (..., n_bus, 2)); default the pre-disturbance one.
        torque_offset : Tensor, shape (..., n_gen), optional
            Added to each machine's mechanical torque [pu, machine base].
        u_exc : Tensor, shape (..., n_exc), optional
            Added to each exciter's voltage error (besides the loops' outputs).
        u_tcsc : Tensor, shape (..., n_tcsc), optional
            Added to each TCSC's control input (besides the loops' outputs).
        wind_dv : Tensor, shape (..., n_farm), optional
            Wind-speed deviations of the farms from the operating point's [m/s].
        iterations : int, optional
            Fixed Newton iterations (simulation); None: solve to convergence (linearisation).
        network_failure : {"raise", "flag"}
            With ``iterations=None``, an element whose network does not converge raises
            :class:`NetworkSolveError`, or is reported in ``aux["network_converged"]`` (its
            rates are then not meaningful).

        Returns
        -------
        dx : Tensor, shape (..., n_states)
        aux : dict
            ``"v"`` bus voltages (..., n_bus, 2), ``"Pe"`` electrical power (..., n_gen)
            [pu, machine base], ``"Vt"`` terminal voltages (..., n_gen), ``"efd"`` (..., n_gen),
            ``"signals"`` the loops' signals (..., n_loops) and ``"u"`` their outputs.
        """
        groups, loop_states = self.unpack(x, op.delta_ref)
        n_m, n_e = len(self.machines), len(self.exciters)
        n_g, n_t = len(self.governors), len(self.tcscs)
        m_states, e_states = groups[:n_m], groups[n_m:n_m + n_e]
        g_states = groups[n_m + n_e:n_m + n_e + n_g]
        t_states = groups[n_m + n_e + n_g:n_m + n_e + n_g + n_t]
        farm_block = groups[n_m + n_e + n_g + n_t] if self.farm_group is not None else None
        batch = _broadcast(loop_states[0].shape[:-1] if loop_states else
                           m_states[0]["delta"].shape[:-1], op.efd.shape[:-1])
        # the field voltages and series reactances: functions of their devices' states
        if len(self.exciters) == 1 and self._exciter_sel[0] is None:
            efd = self.exciters[0].output(e_states[0])
        else:
            efd = op.efd.expand(*batch, self.n_gen)
            for grp, members, s in zip(self.exciters, self.exciter_members, e_states,
                                       strict=True):
                efd = efd.index_copy(-1, members, grp.output(s).expand(*batch, grp.n))
        X_tcsc = self.tcscs[0].output(t_states[0]) if self.tcscs else None
        stator = [self._stator_terms(st, grp, s, _take(efd, sel))
                  for st, grp, s, sel in zip(self._stators, self.machines, m_states,
                                             self._machine_sel, strict=True)]
        net = self._linear_network(
            status, fault, op, load_scale, X_tcsc,
            [(st, t.admittance) for st, t in zip(self._stators, stator, strict=True)
             if st.salient],
            [(st.rows, t.source) for st, t in zip(self._stators, stator, strict=True)])
        injections = []
        if self._load_exponents:  # loads with constant-current or constant-power shares
            loads = self._loads(op, load_scale)
            injections.append((loads.bus, self._load_blocks, self._load_rows,
                               lambda vb: self._load_injection(vb, loads)))
        if self.farm_group is not None:
            f_states = self.farm_group.split(farm_block)
            f_terms = (op.farm_terms if wind_dv is None else
                       self.farm_group.terms(op.flow.wind_speed + wind_dv))
            f_pre = self.farm_group.pre(f_states, f_terms)
            injections.append((self.farm_bus, self._farm_blocks, self._farm_rows,
                               lambda vb: self.farm_group.injection(vb, f_pre)))
        converged = None
        if iterations is None and network_failure == "flag":
            v, converged = self.solve_network(v_guess, net, injections, on_failure="flag")
        else:
            v = self.solve_network(v_guess, net, injections, iterations=iterations)
        # the machines: stator currents, powers, rotors
        Vg = v[..., self._gen_rows, :]
        Vt = torch.linalg.vector_norm(Vg, dim=-1)
        one_group = len(self.machines) == 1 and self._machine_sel[0] is None
        omega = (m_states[0]["omega"].expand_as(Vt) if one_group else
                 _gather([s["omega"] for s in m_states], self.machine_members, Vt))
        torque = op.torque.expand_as(Vt)
        for grp, members, s in zip(self.governors, self.governor_members, g_states, strict=True):
            tm = grp.output(s, omega[..., members])
            torque = torque.index_copy(-1, members, tm.expand(Vt[..., members].shape))
        if torque_offset is not None:
            torque = torque + torque_offset
        ref = (None if self.reference is None
               else omega[..., self.generator_names.index(self.reference)])
        rates: list[dict[str, Tensor]] = []
        powers, accelerations = [], []
        for grp, st, sel, s, (sn, cs, Ed, Eq, _, _) in zip(
                self.machines, self._stators, self._machine_sel, m_states, stator, strict=True):
            vr, vi = _take(Vg, sel, -2).unbind(-1)
            vq = torch.addcmul(cs * vr, sn, vi)
            if Ed is None:  # E - v_dq with E_d = 0: e_d = -v_d = cos δ v_i - sin δ v_r
                vd, ed = None, torch.addcmul(cs * vi, sn, vr, value=-1.0)
            else:
                vd = torch.addcmul(sn * vr, cs, vi, value=-1.0)
                ed = Ed - vd
            eq = Eq - vq
            if st.resistive:  # Z^-1 (E - v_dq)
                Id = torch.addcmul(st.a * ed, st.b, eq)
                Iq = torch.addcmul(st.c * ed, st.a, eq)
            else:  # a = 0
                Id, Iq = st.b * eq, st.c * ed
            Pe = (torch.addcmul(vq * Iq, ed, Id, value=-1.0) if vd is None
                  else torch.addcmul(vd * Id, vq, Iq))
            te = Pe + grp.Ra * (Id * Id + Iq * Iq) if st.resistive else Pe
            r = grp.rotor_rates(s, _take(torque, sel), te, self.omega_b, ref)
            r.update(grp.electrical_rates(s, Id, Iq, _take(efd, sel)))
            rates.append(r)
            powers.append(Pe)
            accelerations.append(r["omega"])
        if one_group:
            Pe_all, omega_dot = powers[0].expand_as(Vt), accelerations[0].expand_as(Vt)
        else:
            Pe_all = _gather(powers, self.machine_members, Vt)
            omega_dot = _gather(accelerations, self.machine_members, Vt)
        # the loops: signal -> delay -> controller -> port
        u_e = None if u_exc is None else u_exc.expand(*batch, len(self.exciter_names))
        u_t = None if u_tcsc is None else u_tcsc.expand(*batch, len(self.tcsc_names))
        meas = _Measurements(self, v, omega, omega_dot, status, X_tcsc)
        loop_rates, signals, outputs = [], [], []
        for k, (loop, fn, z) in enumerate(zip(self.loops, self._prepared, loop_states,
                                              strict=True)):
            value, rate = loop.signal.evaluate(meas)
            value = value - op.signal0[..., k]
            signals.append(value)
            dz_delay = []
            if loop.n_delay:
                d1, d2, value, rate = pade_rates(z[..., 0], z[..., 1], value, rate,
                                                 loop.signal.delay)
                dz_delay = [d1[..., None], d2[..., None]]
                z = z[..., 2:]
            if rate is None:
                rate = torch.zeros_like(value)
            dz, u = fn(z, Signals(value, rate))
            outputs.append(u)
            pieces = [*dz_delay, dz]
            shape = _broadcast(*(p.shape[:-1] for p in pieces))
            loop_rates.append(_cat(_expanded(pieces, shape)))
            # the output on its port (its batch may be the controller's: a GA's population)
            kind, i = self._loop_ports[k]
            width = len(self.exciter_names) if kind == "exciter" else len(self.tcsc_names)
            if width == 1:
                add = u[..., None]
            else:
                ub = _broadcast(batch, u.shape)
                add = torch.zeros(*ub, width, dtype=self.dtype, device=self.device).index_add(
                    -1, self._long([i]), u.expand(ub)[..., None])
            if kind == "exciter":
                u_e = add if u_e is None else u_e + add
            else:
                u_t = add if u_t is None else u_t + add
        col = 0
        for grp, sel, s, in zip(self.exciters, self._exciter_sel, e_states, strict=True):
            u = None if u_e is None else u_e[..., col:col + grp.n]
            vref = op.vref[..., col:col + grp.n]
            rates.append(grp.rates(s, _take(Vt, sel), vref, u))
            col += grp.n
        col = 0
        for grp, members, s in zip(self.governors, self.governor_members, g_states,
                                   strict=True):
            rates.append(grp.rates(s, omega[..., members], op.pref[..., col:col + grp.n]))
            col += grp.n
        for grp, s in zip(self.tcscs, t_states, strict=True):
            rates.append(grp.rates(s, u_t))
        aux = {"v": v, "Pe": Pe_all, "Vt": Vt, "efd": efd}
        if converged is not None:
            aux["network_converged"] = converged
        if self.farm_group is not None:
            f_rates, P_f, Q_f = self.farm_group.rates(f_states, f_pre,
                                                     v[..., self.farm_bus, :], op.farm_V_set,
                                                     f_terms)
            rates.append(f_rates)
            aux["P_farm"], aux["Q_farm"] = P_f, Q_f
        if self.loops:
            aux["signals"] = torch.stack(torch.broadcast_tensors(*signals), -1)
            aux["u"] = torch.stack(torch.broadcast_tensors(*outputs), -1)
        return self.pack(rates, loop_rates), aux

    def signals(self, x: Tensor, op: GridOperatingPoint, **kwargs) -> Tensor:
        """The loops' signal deviations (..., n_loops) at ``x`` (keywords as :meth:`rates`)."""
        _, aux = self.rates(x, op, v_guess=kwargs.pop("v_guess", op.V0), **kwargs)
        return aux.get("signals", x.new_zeros(*x.shape[:-1], 0))

    # ---- power flow -------------------------------------------------------------------
    def power_flow(self, *, P_gen: Tensor | None = None, V_gen: Tensor | None = None,
                   load_scale: Tensor | None = None, wind_speed: Tensor | None = None,
                   tol: float | None = None, max_iter: int = 30) -> PowerFlow:
        """The system's power flow (Newton-Raphson, :func:`powersys.loadflow.newton_raphson`).

        Buses: slack where a slack generator or an infinite bus is, PV where a PV generator is,
        PQ elsewhere; the loads at their nominal ``P + j Q`` (constant power), the farms at
        their steady output at their wind speed (its reactive part the farm's set point), the
        PV generators within their reactive limits (PV-PQ switching).

        Parameters
        ----------
        P_gen, V_gen : Tensor, shape (..., n_gen), optional
            Active-power and voltage set points of the generators (system order) [pu]; default
            the system's. A leading batch shape solves many operating points at once.
        load_scale : Tensor, shape (..., n_load), optional
            Multiplies each load's ``P`` and ``Q``.
        wind_speed : Tensor, shape (..., n_farm), optional
            The farms' wind speeds [m/s] (default: each site's ``wind_speed``).
        tol, max_iter
            As in :func:`~powersys.loadflow.newton_raphson` (default tol: 1e-12 in float64).

        Returns
        -------
        PowerFlow
            Differentiable with respect to ``P_gen``, ``V_gen`` and ``load_scale``.

        Raises
        ------
        powersys.loadflow.LoadFlowError
            If it does not converge, naming the bus with the largest mismatch.
        ValueError, TypeError
            An input that is not a finite tensor (..., size) of the model's dtype on its
            device, a ``V_gen`` not positive, a ``wind_speed`` outside [0, 40] m/s, batch shapes
            that do not broadcast or an empty batch, each named.
        """
        sys, dev, dt = self.system, self.device, self.dtype
        n, gens = self.n_bus, sys.generators
        if P_gen is None:
            P_gen = self._real([g.P for g in gens])
        if V_gen is None:
            V_gen = self._real([g.V for g in gens])
        if load_scale is None:
            load_scale = torch.ones(len(sys.loads), dtype=dt, device=dev)
        if wind_speed is None:
            wind_speed = self._real([f.wind_speed for f in sys.farms])
        given = {"P_gen": P_gen, "V_gen": V_gen, "load_scale": load_scale,
                 "wind_speed": wind_speed}
        sizes = {"P_gen": self.n_gen, "V_gen": self.n_gen, "load_scale": len(sys.loads),
                 "wind_speed": len(sys.farms)}
        for name, value in given.items():
            self._check_input(value, name, sizes[name])
        if bool((V_gen.detach() <= 0).any()):
            raise ValueError(f"V_gen must be > 0 [pu], got {V_gen.detach().tolist()}")
        if bool(((wind_speed.detach() < 0) | (wind_speed.detach() > 40.0)).any()):
            raise ValueError(f"wind_speed must be in [0, 40] m/s, got "
                             f"{wind_speed.detach().tolist()}")
        try:
            batch = _broadcast(*(v.shape[:-1] for v in given.values()))
        except RuntimeError:
            listed = ", ".join(f"{k} {tuple(v.shape)}" for k, v in given.items())
            raise ValueError(f"the batch shapes of {listed} do not broadcast") from None
        if 0 in batch:
            listed = ", ".join(f"{k} {tuple(v.shape)}" for k, v in given.items()
                               if 0 in v.shape[:-1])
            raise ValueError(f"an empty batch has no power flow to solve: {listed}")
        types = [loadflow.PQ] * n
        theta = [0.0] * n
        V_fix = [1.0] * n
        for g in gens:
            i = sys.bus_index(g.bus)
            if g.control == "slack":
                types[i], theta[i] = loadflow.SLACK, math.radians(g.angle_deg)
            elif g.control == "PV" and types[i] != loadflow.SLACK:
                types[i] = loadflow.PV
        for s in sys.infinite_buses:
            i = sys.bus_index(s.bus)
            types[i], theta[i], V_fix[i] = loadflow.SLACK, math.radians(s.angle_deg), s.V
        zeros = torch.zeros(*batch, n, dtype=dt, device=dev)
        voltage_held = self._long([k for k, g in enumerate(gens) if g.control != "PQ"])
        V_spec = self._real(V_fix).expand(*batch, n).index_copy(
            -1, self.gen_bus[voltage_held], V_gen.expand(*batch, self.n_gen)[..., voltage_held])
        P_spec = zeros.index_add(-1, self.gen_bus, P_gen.expand(*batch, self.n_gen))
        Q_fixed = self._real([g.Q if g.control == "PQ" else 0.0 for g in gens])
        P_each = (self.load_P * load_scale).expand(*batch, len(sys.loads))
        Q_each = (self.load_Q * load_scale).expand(*batch, len(sys.loads))
        P_load = zeros.index_add(-1, self.load_bus, P_each)
        Q_load = zeros.index_add(-1, self.load_bus, Q_each)
        Q_spec = zeros.index_add(-1, self.gen_bus, Q_fixed.expand(*batch, self.n_gen)) - Q_load
        wind_speed = wind_speed.expand(*batch, len(sys.farms))
        inf = math.inf
        q_min, q_max = [0.0] * n, [0.0] * n
        for g in gens:
            i = sys.bus_index(g.bus)
            if g.control == "PV":
                q_min[i] += -inf if g.Q_min is None else g.Q_min
                q_max[i] += inf if g.Q_max is None else g.Q_max
        limited = any(math.isfinite(q) for q in q_min + q_max)
        Y = self.admittance()  # the TCSCs at their X_0
        # the farms' steady outputs; a SCIG farm's depends on its bus voltage, so the power flow
        # is repeated with the farms at the last solution's voltages until these agree
        V_farm = torch.ones(*batch, len(sys.farms), dtype=dt, device=dev)
        steady: list = []
        P_f = Q_f = None
        for _ in range(_FARM_ROUNDS):
            P_inj, Q_inj = P_spec, Q_spec
            if self.farm_group is not None:
                P_new, Q_new, steady = self.farm_group.steady_output(wind_speed, V_farm)
                settled = P_f is not None and bool(
                    ((P_new - P_f).abs().amax() < 1e-12) & ((Q_new - Q_f).abs().amax() < 1e-12))
                P_f, Q_f = P_new, Q_new
                P_inj = P_spec.index_add(-1, self.farm_bus, P_f)
                Q_inj = Q_spec.index_add(-1, self.farm_bus, Q_f)
                if settled:
                    break
            result = self._newton(Y, types, P_inj - P_load, Q_inj, V_spec, theta, q_min,
                                  q_max, limited, Q_load, tol, max_iter)
            if self.farm_group is None or not self.farm_group.voltage_dependent:
                break
            V_farm = result.V[..., self.farm_bus].detach()
        else:
            raise loadflow.LoadFlowError(
                f"power flow of system {sys.name!r}: the voltage-dependent farms' outputs did "
                f"not settle in {_FARM_ROUNDS} rounds", (), int(self.farm_bus[0]), math.inf, [])
        # each generator's output: a PV/PQ generator its own P (a PQ one its Q too); a bus's
        # remaining generation (its injection plus its load, less its farms) shared among its
        # slack (P) and voltage-holding (Q) generators in proportion to their ratings
        P_bus, Q_bus = result.P + P_load, result.Q + Q_load
        if self.farm_group is not None:
            P_bus = P_bus.index_add(-1, self.farm_bus, -P_f)
            Q_bus = Q_bus.index_add(-1, self.farm_bus, -Q_f)
        slack = self._real([float(g.control == "slack") for g in gens])
        pq = self._real([float(g.control == "PQ") for g in gens])
        P_set = P_gen.expand(*batch, self.n_gen) * (1.0 - slack)
        Q_set = Q_fixed * pq
        P_rest = P_bus - zeros.index_add(-1, self.gen_bus, P_set)
        Q_rest = Q_bus - zeros.index_add(-1, self.gen_bus, Q_set.expand(*batch, self.n_gen))
        P_gen_out = P_set + P_rest[..., self.gen_bus] * self._share(slack)
        Q_gen_out = Q_set + Q_rest[..., self.gen_bus] * self._share(1.0 - pq)
        return PowerFlow(result, P_gen_out, Q_gen_out, P_each, Q_each, wind_speed, tuple(steady))

    def _check_input(self, value: Tensor, name: str, size: int) -> None:
        """``ValueError`` / ``TypeError`` naming ``name`` unless ``value`` is a finite tensor
        (..., size) of the model's dtype on its device."""
        if not isinstance(value, Tensor) or value.shape[-1:] != (size,):
            raise ValueError(f"{name} must be a tensor (..., {size}), got "
                             f"{getattr(value, 'shape', type(value).__name__)}")
        if value.dtype != self.dtype:
            raise TypeError(f"{name} must be a {self.dtype} tensor (the model's dtype), got "
                            f"{value.dtype}")
        device = self.device if self.device is not None else torch.device("cpu")
        if value.device != device:
            raise ValueError(f"{name} is on {value.device}, the model on {device}")
        if not bool(torch.isfinite(value.detach()).all()):
            raise ValueError(f"{name} must be finite (no NaN or inf), got "
                             f"{value.detach().tolist()}")

    def _share(self, mask: Tensor) -> Tensor:
        """Each generator's share (n_gen,) of its bus's remainder among the generators of that
        bus with ``mask`` 1, in proportion to their ratings (0 for the others)."""
        weight = self.gen_scale * mask
        total = torch.zeros(self.n_bus, dtype=self.dtype, device=self.device).index_add(
            0, self.gen_bus, weight)[self.gen_bus]
        return torch.where(total > 0, weight / torch.where(total > 0, total, 1.0), 0.0)

    def _newton(self, Y, types, P_spec, Q_spec, V_spec, theta, q_min, q_max, limited, Q_load,
                tol, max_iter) -> loadflow.LoadFlowResult:
        """:func:`powersys.loadflow.newton_raphson` with the error naming the bus."""
        sys = self.system
        try:
            return loadflow.newton_raphson(
                Y, self._long(types), P_spec, Q_spec, V_spec, self._real(theta),
                Q_min=self._real(q_min) if limited else None,
                Q_max=self._real(q_max) if limited else None, Q_load=Q_load,
                tol=(1e-12 if self.dtype == torch.float64 else 1e-6) if tol is None else tol,
                max_iter=max_iter)
        except loadflow.LoadFlowError as err:
            bus = sys.bus_names[err.bus_index]
            raise loadflow.LoadFlowError(
                f"power flow of system {sys.name!r} did not converge: largest mismatch "
                f"{err.mismatch:.3g} pu at bus {bus!r}"
                + (f" (batch element {err.batch_index})" if err.batch_index else "")
                + "; the loading may lie beyond the network's transfer limit",
                err.batch_index, err.bus_index, err.mismatch, err.failures) from err

    # ---- equilibrium ------------------------------------------------------------------
    def operating_point(self, flow: PowerFlow | None = None) -> GridOperatingPoint:
        """The equilibrium at a power flow (by default the system's own, solved here).

        Raises
        ------
        ValueError
            If the equilibrium does not hold (a state derivative above 1e-8 after
            initialisation, which would mean an inconsistent model), or the field voltage an
            exciter needs lies beyond its limits (naming the generator); a ``flow`` of another
            system, dtype or device.
        """
        if flow is None:
            flow = self.power_flow()
        if not isinstance(flow, PowerFlow):
            raise TypeError(f"flow must be a PowerFlow (from GridModel.power_flow()), got "
                            f"{type(flow).__name__}")
        if flow.V.shape[-1] != self.n_bus or flow.P_gen.shape[-1] != self.n_gen:
            raise ValueError(f"flow has {flow.V.shape[-1]} buses and {flow.P_gen.shape[-1]} "
                             f"generators, the model's system {self.system.name!r} "
                             f"{self.n_bus} and {self.n_gen}: a power flow of another system")
        self._check_input(flow.V, "flow.V", self.n_bus)
        V, theta = flow.V, flow.theta
        Vc = torch.polar(V, theta)
        S_gen = torch.complex(flow.P_gen, flow.Q_gen)
        Vg = Vc[..., self.gen_bus]
        I_gen = (S_gen / Vg).conj() / self.gen_scale  # machine base
        batch = V.shape[:-1]
        torque = torch.zeros(*batch, self.n_gen, dtype=self.dtype, device=self.device)
        efd = torch.zeros_like(torque)
        m_states = []
        for grp, members in zip(self.machines, self.machine_members, strict=True):
            states, e_fd, tq = grp.init(Vg[..., members], I_gen[..., members])
            m_states.append(states)
            torque = torque.index_copy(-1, members, tq)
            efd = efd.index_copy(-1, members, e_fd)
        e_states, vrefs = [], []
        Vt = V[..., self.gen_bus]
        for grp, members in zip(self.exciters, self.exciter_members, strict=True):
            states, vref = grp.init(Vt[..., members], efd[..., members])
            _check_exciter_range(grp, efd[..., members])
            e_states.append(states)
            vrefs.append(vref)
        vref = (torch.cat(vrefs, -1) if vrefs
                else torch.zeros(*batch, 0, dtype=self.dtype, device=self.device))
        g_states, prefs = [], []
        for grp, members in zip(self.governors, self.governor_members, strict=True):
            states, pref = grp.init(torque[..., members])
            g_states.append(states)
            prefs.append(pref)
        pref = (torch.cat(prefs, -1) if prefs
                else torch.zeros(*batch, 0, dtype=self.dtype, device=self.device))
        t_states = [{k: v.expand(*batch, grp.n) for k, v in grp.init().items()}
                    for grp in self.tcscs]
        loop_states = [torch.zeros(*batch, len(loop.state_names), dtype=self.dtype,
                                   device=self.device) for loop in self.loops]
        delta_ref = torch.zeros(batch, dtype=self.dtype, device=self.device)
        for grp, states in zip(self.machines, m_states, strict=True):
            if self.reference in grp.names:
                delta_ref = states["delta"][..., grp.names.index(self.reference)]
        farm_part, farm_V_set, farm_terms = [], V[..., self.farm_bus], ()
        if self.farm_group is not None:
            f_states, farm_V_set, farm_terms = self.farm_group.init(
                list(flow.farm_rotors), V[..., self.farm_bus], flow.wind_speed)
            farm_part = [f_states]
        x0 = self.pack(m_states + e_states + g_states + t_states + farm_part, loop_states)
        load_V0 = V[..., self.load_bus]
        v0 = torch.stack((Vc.real, Vc.imag), -1)
        no_signals = torch.zeros(*batch, len(self.loops), dtype=self.dtype, device=self.device)
        op = GridOperatingPoint(self, flow, x0, v0, torque, efd, vref, pref, load_V0,
                                flow.P_load, flow.Q_load, delta_ref, no_signals, farm_V_set,
                                tuple(farm_terms))
        if self.loops:  # the signals' equilibrium values, from which the controllers see changes
            op = replace(op, signal0=self.signals(x0, op).detach())
        dx, _ = self.rates(x0, op, v_guess=v0)
        worst = float(dx.detach().abs().amax()) if dx.numel() else 0.0
        if worst > (1e-8 if self.dtype == torch.float64 else 1e-3):
            k = int(dx.detach().abs().reshape(-1, self.n_states).amax(0).argmax())
            raise ValueError(f"initialisation left a state derivative of {worst:.3g} "
                             f"(state {self.state_names[k]!r}): the model is inconsistent")
        return op


def _check_exciter_range(grp: ExciterGroup, efd: Tensor) -> None:
    for lo_name, hi_name in (("Efd_min", "Efd_max"), ("E_min", "E_max"), ("VR_min", "VR_max")):
        lo, hi = getattr(grp, lo_name, None), getattr(grp, hi_name, None)
        if lo is None:
            continue
        bad = (efd < lo) | (efd > hi)
        if bool(bad.any()):
            k = int(bad.reshape(-1, grp.n).any(0).nonzero()[0])
            raise ValueError(f"exciter {grp.names[k]!r}: the equilibrium field voltage "
                             f"{float(efd.reshape(-1, grp.n)[:, k].max()):.4g} pu lies outside "
                             f"its limits [{float(lo[k]):g}, {float(hi[k]):g}]")


def power_flow(system: System, **kwargs) -> PowerFlow:
    """The power flow of ``system`` (:meth:`GridModel.power_flow`; keywords as there, plus
    ``dtype`` and ``device``)."""
    options = {k: kwargs.pop(k) for k in ("dtype", "device") if k in kwargs}
    return GridModel(system, **options).power_flow(**kwargs)


class _Measurements:
    """What the signals read: machine speeds and their rates, bus voltages, branch currents."""

    def __init__(self, model: GridModel, v: Tensor, omega: Tensor, omega_dot: Tensor,
                 status: Tensor | None, X_tcsc: Tensor | None) -> None:
        self.model, self.v, self.omega, self.omega_dot = model, v, omega, omega_dot
        self.status, self.X_tcsc = status, X_tcsc

    def generator(self, name: str) -> int:
        return self.model.generator_names.index(name)

    def bus_voltage(self, bus: str) -> Tensor:
        return self.v[..., self.model.system.bus_index(bus), :]

    def branch_end(self, branch: str, end: str) -> tuple[Tensor, Tensor]:
        """The voltage and the current entering the branch at ``end``, each (..., 2)."""
        m = self.model
        k = m.branch_names.index(branch)
        x = m.branch_reactance(self.X_tcsc)[..., k:k + 1]
        y_ff, y_ft, y_tf, y_tt = (y[..., 0] for y in ybus.branch_admittances(
            m.br_r[k:k + 1], x, m.br_b[k:k + 1], m.br_tap[k:k + 1], m.br_shift[k:k + 1]))
        status = m.br_status[k] if self.status is None else self.status[..., k]
        i, j = int(m.br_from[k]), int(m.br_to[k])
        vf = torch.complex(self.v[..., i, 0], self.v[..., i, 1])
        vt = torch.complex(self.v[..., j, 0], self.v[..., j, 1])
        if end == "from":
            current, V = (y_ff * vf + y_ft * vt) * status, self.v[..., i, :]
        else:
            current, V = (y_tf * vf + y_tt * vt) * status, self.v[..., j, :]
        return V, torch.stack((current.real, current.imag), -1)
