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
  and a fixed number of warm-started iterations inside a simulation step.

States are named ``"<device>.<state>"`` (``"G1.delta"``, ``"G1.omega"``, ``"G1.Eq_p"``,
``"G1.exc.v_r"``...; :attr:`GridModel.state_names`, :meth:`GridModel.index`), laid out device
group by device group. Everything is batched over the operating points of a load flow, in
float32 or float64, and follows the model's device.

Examples
--------
>>> from powersys.cases import two_area
>>> model = GridModel(two_area())
>>> op = model.operating_point()
>>> len(model.state_names), model.state_names[:3]
(24, ('G1.delta', 'G2.delta', 'G3.delta'))
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import torch
from torch import Tensor

from . import loadflow, ybus
from .machines import EXCITER_GROUPS, MACHINE_GROUPS, ExciterGroup, MachineGroup
from .system import System

__all__ = ["GridModel", "GridOperatingPoint", "NetworkSolveError", "PowerFlow", "power_flow"]

logger = logging.getLogger(__name__)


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
        Each generator's output [pu, system base] (a bus's generation shared among its
        generators in proportion to their ratings).
    P_load, Q_load : Tensor, shape (..., n_load)
        The loads' nominal powers this flow was solved with [pu, system base].
    """

    result: loadflow.LoadFlowResult
    P_gen: Tensor
    Q_gen: Tensor
    P_load: Tensor
    Q_load: Tensor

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
        Mechanical torque of each machine [pu, machine base] (system order of generators).
    efd : Tensor, shape (..., n_gen)
        Field voltage (constant EMF of a classical machine) [pu]; for a machine with an exciter
        the equilibrium value of the exciter's output.
    vref : Tensor, shape (..., n_exc)
        Voltage references of the exciters.
    load_V0 : Tensor, shape (..., n_load)
        The power-flow voltage magnitude at each load (the reference of its ZIP laws).
    load_P, load_Q : Tensor, shape (..., n_load)
        The loads' powers at ``load_V0`` [pu, system base].
    """

    model: GridModel
    flow: PowerFlow
    x0: Tensor
    V0: Tensor
    torque: Tensor
    efd: Tensor
    vref: Tensor
    load_V0: Tensor
    load_P: Tensor
    load_Q: Tensor

    @property
    def batch_shape(self) -> torch.Size:
        return self.x0.shape[:-1]

    def state(self, name: str) -> Tensor:
        """The equilibrium value of state ``name``, shape (...)."""
        return self.x0[..., self.model.index(name)]


@dataclass
class _Network:
    """The network of one topology: the real 2n x 2n admittance map with the infinite buses'
    rows replaced by identities, and the right-hand side of those rows."""

    L: Tensor  # (..., n, 2, n, 2)
    v_fixed: Tensor  # (..., n, 2) voltages of the infinite buses (zero elsewhere)


@dataclass
class _Loads:
    """The nonlinear (constant-current and constant-power) shares of the loads."""

    bus: Tensor  # (n_load,) long
    c: dict[int, tuple[Tensor, Tensor]] = field(default_factory=dict)  # exponent -> (cr, ci)
    v_low: Tensor | None = None


class GridModel:
    """The dynamic model of a :class:`~powersys.system.System` (see the module docstring).

    Parameters
    ----------
    system : System
    dtype : torch.dtype
        float64 (default) or float32.
    device : torch.device or str, optional

    Attributes
    ----------
    state_names : tuple of str
        ``"<device>.<state>"`` for every state, in state-vector order.
    machines : list of MachineGroup
        The machine groups (one per machine model present).
    exciters : list of ExciterGroup
    generator_names : tuple of str
        The generators in system order (the order of ``torque``, ``efd`` and the outputs).
    """

    #: Newton iterations of the network solve inside a simulation step (warm started)
    step_iterations = 3

    def __init__(self, system: System, *, dtype: torch.dtype = torch.float64,
                 device: torch.device | str | None = None) -> None:
        if not isinstance(system, System):
            raise TypeError(f"system must be a powersys.system.System, got {type(system).__name__}")
        if dtype not in (torch.float32, torch.float64):
            raise TypeError(f"dtype must be torch.float32 or torch.float64, got {dtype}")
        self.system = system
        self.dtype, self.device = dtype, torch.device(device) if device is not None else None
        self.n_bus = len(system.buses)
        self.omega_b = 2.0 * torch.pi * system.f0
        gens = system.generators
        self.generator_names = tuple(g.name for g in gens)
        self.gen_bus = self._long([system.bus_index(g.bus) for g in gens])
        self.gen_scale = self._real([g.S_rated_mva / system.base_mva for g in gens])
        self.machines: list[MachineGroup] = []
        self.machine_members: list[Tensor] = []  # generator indices of each group
        for cls, group_cls in MACHINE_GROUPS.items():
            members = [i for i, g in enumerate(gens) if type(g.machine) is cls]
            if members:
                self.machines.append(group_cls([gens[i].name for i in members],
                                               [gens[i].machine for i in members],
                                               dtype=dtype, device=device))
                self.machine_members.append(self._long(members))
        self.exciters: list[ExciterGroup] = []
        self.exciter_members: list[Tensor] = []
        self.exciter_names: list[str] = []
        for cls, group_cls in EXCITER_GROUPS.items():
            members = [i for i, g in enumerate(gens) if type(g.exciter) is cls]
            if members:
                self.exciters.append(group_cls([f"{gens[i].name}.exc" for i in members],
                                               [gens[i].exciter for i in members],
                                               dtype=dtype, device=device))
                self.exciter_members.append(self._long(members))
                self.exciter_names += [gens[i].name for i in members]
        self._groups: list = self.machines + self.exciters
        offsets, names = [], []
        for grp in self._groups:
            offsets.append(len(names))
            names += grp.state_names
        self._offsets = offsets
        self.state_names: tuple[str, ...] = tuple(names)
        self._index = {n: i for i, n in enumerate(names)}
        self._prepare_network()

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

    def index(self, name: str) -> int:
        """Position of state ``name`` in the state vector (``KeyError`` listing a few names)."""
        try:
            return self._index[name]
        except KeyError:
            raise KeyError(f"no state {name!r}; states are e.g. {self.state_names[:6]}") from None

    def indices(self, names: Sequence[str]) -> Tensor:
        """Positions of several states, a LongTensor."""
        return self._long([self.index(n) for n in names])

    def unpack(self, x: Tensor) -> list[dict[str, Tensor]]:
        """The states of each group by kind, each (..., n_devices of the group)."""
        out = []
        for grp, off in zip(self._groups, self._offsets, strict=True):
            block = x[..., off:off + grp.n_states].unflatten(-1, (len(grp.state_kinds), grp.n))
            out.append({k: block[..., i, :] for i, k in enumerate(grp.state_kinds)})
        return out

    def pack(self, states: Sequence[Mapping[str, Tensor]]) -> Tensor:
        """Inverse of :meth:`unpack` (broadcasting the groups to a common batch shape)."""
        parts = []
        for grp, s in zip(self._groups, states, strict=True):
            parts += [s[k] for k in grp.state_kinds]
        batch = torch.broadcast_shapes(*(p.shape[:-1] for p in parts))
        return torch.cat([p.expand(*batch, p.shape[-1]) for p in parts], dim=-1)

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
        self.inf_bus = self._long([sys.bus_index(s.bus) for s in sys.infinite_buses])
        self.inf_V = self._real([[s.V * math.cos(math.radians(s.angle_deg)),
                                  s.V * math.sin(math.radians(s.angle_deg))]
                                 for s in sys.infinite_buses]).reshape(-1, 2)
        fixed = torch.zeros(self.n_bus, dtype=torch.bool, device=self.device)
        fixed[self.inf_bus] = True
        self.fixed_bus = fixed

    def admittance(self, *, status: Tensor | None = None, fault: Tensor | None = None,
                   op: GridOperatingPoint | None = None,
                   load_scale: Tensor | None = None) -> Tensor:
        """The bus admittance matrix, complex (..., n_bus, n_bus).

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
        """
        g, b = self.shunt_g, self.shunt_b
        if op is not None and len(self.system.loads):
            inv = op.load_V0.reciprocal() ** 2
            if load_scale is not None:
                inv = inv * load_scale
            gz = torch.zeros(*inv.shape[:-1], self.n_bus, dtype=self.dtype, device=self.device)
            bz = torch.zeros_like(gz)
            gz = gz.index_add(-1, self.load_bus, op.load_P * self.load_pmix[:, 0] * inv)
            bz = bz.index_add(-1, self.load_bus, -op.load_Q * self.load_qmix[:, 0] * inv)
            g, b = g + gz, b + bz  # consumption: a shunt admittance P/V0^2 - j Q/V0^2
        Y = ybus.build_ybus(self.n_bus, self.br_from, self.br_to, self.br_r, self.br_x,
                            self.br_b, self.br_tap, self.br_shift,
                            self.br_status if status is None else status, shunt_g=g, shunt_b=b)
        if fault is not None:
            Y = Y + torch.diag_embed(fault)
        return Y

    def _network(self, Y: Tensor) -> _Network:
        """The real block form of ``Y`` with identity rows at the infinite buses."""
        G, B = Y.real, Y.imag
        L = torch.stack((torch.stack((G, -B), -1), torch.stack((B, G), -1)), -3)  # (...,n,2,n,2)
        eye = torch.eye(self.n_bus, dtype=self.dtype, device=self.device)
        ident = eye[:, None, :, None] * torch.eye(2, dtype=self.dtype, device=self.device)[
            None, :, None, :]
        mask = self.fixed_bus[:, None, None, None]
        L = torch.where(mask, ident, L)
        v_fixed = torch.zeros(self.n_bus, 2, dtype=self.dtype, device=self.device)
        if len(self.inf_bus):
            v_fixed = v_fixed.index_copy(0, self.inf_bus, self.inf_V)
        return _Network(L, v_fixed)

    def _loads(self, op: GridOperatingPoint) -> _Loads:
        """Coefficients of the current and power shares, ``I = c V max(|V|, V_low)^(k-2)``."""
        out = _Loads(self.load_bus, v_low=self.load_vlow)
        for k, col in ((1, 1), (0, 2)):
            if bool((self.load_pmix[:, col] != 0).any() or (self.load_qmix[:, col] != 0).any()):
                p, q = op.load_P * self.load_pmix[:, col], op.load_Q * self.load_qmix[:, col]
                scale = op.load_V0 ** (-k)
                out.c[k] = (p * scale, -q * scale)
        return out

    @staticmethod
    def _load_current(v: Tensor, loads: _Loads, jacobian: bool):
        """Consumed currents (..., n_load, 2) at the load voltages ``v`` and their 2x2
        derivatives (..., n_load, 2, 2)."""
        vr, vi = v[..., 0], v[..., 1]
        m = vr * vr + vi * vi
        low2 = loads.v_low * loads.v_low
        mm = torch.maximum(m, low2)
        above = m > low2
        I_r = torch.zeros_like(vr)
        I_i = torch.zeros_like(vr)
        J = None
        if jacobian:
            J = torch.zeros(*v.shape[:-1], 2, 2, dtype=v.dtype, device=v.device)
        for k, (cr, ci) in loads.c.items():
            s = mm ** ((k - 2) / 2.0)
            Cr, Ci = cr * s, ci * s
            ir, ii = Cr * vr - Ci * vi, Ci * vr + Cr * vi
            I_r, I_i = I_r + ir, I_i + ii
            if jacobian:
                C = torch.stack((torch.stack((Cr, -Ci), -1), torch.stack((Ci, Cr), -1)), -2)
                w = torch.where(above, (k - 2) / m, torch.zeros_like(m))
                cv = torch.stack((ir, ii), -1)  # C V
                J = J + C + w[..., None, None] * cv[..., :, None] * v[..., None, :]
        return torch.stack((I_r, I_i), -1), J

    def _generator_terms(self, s_groups, efd: Tensor):
        """Norton sources (..., n_gen, 2) and admittances (..., n_gen, 2, 2) on the system
        base, plus per-group data for the rates."""
        batch = torch.broadcast_shapes(efd.shape[:-1],
                                       *(s[k].shape[:-1] for s in s_groups for k in s))
        I_src = torch.zeros(*batch, self.n_gen, 2, dtype=self.dtype, device=self.device)
        Y_g = torch.zeros(*batch, self.n_gen, 2, 2, dtype=self.dtype, device=self.device)
        data = []
        for grp, members, s in zip(self.machines, self.machine_members, s_groups, strict=False):
            delta = s["delta"]
            Ed, Eq = grp.emf(s, efd[..., members])
            Ra, Xd, Xq = grp.impedance()
            det = Ra * Ra + Xd * Xq
            # I_dq = Z^-1 (E_dq - V_dq), Z = [[Ra, -Xq], [Xd, Ra]], Z^-1 = [[Ra, Xq], [-Xd, Ra]]/det
            sn, cs = torch.sin(delta), torch.cos(delta)
            T = torch.stack((torch.stack((sn, -cs), -1), torch.stack((cs, sn), -1)), -2)
            Zi = torch.stack((torch.stack((Ra, Xq), -1), torch.stack((-Xd, Ra), -1)), -2)
            Zi = Zi / det[:, None, None]
            scale = self.gen_scale[members][:, None, None]
            TtZi = T.transpose(-1, -2) @ Zi * scale
            src = (TtZi @ torch.stack((Ed, Eq), -1)[..., None])[..., 0]
            I_src = I_src.index_copy(-2, members, src.expand(*batch, *src.shape[-2:]))
            Yg = TtZi @ T
            Y_g = Y_g.index_copy(-3, members, Yg.expand(*batch, *Yg.shape[-3:]))
            data.append((T, Zi, Ed, Eq))
        return I_src, Y_g, data

    def _residual_and_jacobian(self, v, net: _Network, I_src, Y_g, loads: _Loads | None):
        """F(v) (..., n, 2) and dF/dv (..., n, 2, n, 2) of the network equations."""
        n = self.n_bus
        free = (~self.fixed_bus)[:, None].to(v.dtype)
        Yb = torch.zeros(*Y_g.shape[:-3], n, 2, 2, dtype=v.dtype, device=v.device)
        Yb = Yb.index_add(-3, self.gen_bus, Y_g)
        Ib = torch.zeros(*I_src.shape[:-2], n, 2, dtype=v.dtype, device=v.device)
        Ib = Ib.index_add(-2, self.gen_bus, I_src)
        if loads is not None and loads.c:
            I_l, J_l = self._load_current(v[..., loads.bus, :], loads, True)
            Yb = Yb.index_add(-3, loads.bus, J_l)
            Ib = Ib.index_add(-2, loads.bus, -I_l + (J_l @ v[..., loads.bus, :, None])[..., 0])
        Yb = Yb * free[..., None]
        # F = L v + Yb v - Ib_linearised - v_fixed; with the load linearised around v
        eye = torch.eye(n, dtype=v.dtype, device=v.device)
        J = net.L + Yb[..., :, :, None, :] * eye[:, None, :, None]
        Jv = (J.flatten(-4, -3).flatten(-2, -1) @ v.flatten(-2, -1)[..., None])[..., 0]
        F = Jv.unflatten(-1, (n, 2)) - Ib * free - net.v_fixed
        return F, J

    def solve_network(self, v0: Tensor, net: _Network, I_src: Tensor, Y_g: Tensor,
                      loads: _Loads | None, *, iterations: int | None = None,
                      tol: float | None = None, max_iter: int = 30) -> Tensor:
        """Bus voltages (..., n_bus, 2) solving the network equations.

        With ``iterations`` a fixed number of Newton steps from ``v0`` (differentiable through
        the steps; the simulator's mode). With ``tol`` iterate without gradient until the
        largest residual is below ``tol`` (raising :class:`NetworkSolveError` after
        ``max_iter``), then one step with the Jacobian held fixed, which gives the exact
        derivative of the solution (the implicit function theorem).
        """
        def step(v, detach_jacobian=False):
            F, J = self._residual_and_jacobian(v, net, I_src, Y_g, loads)
            Jm = J.flatten(-4, -3).flatten(-2, -1)
            if detach_jacobian:
                Jm = Jm.detach()
            dv = torch.linalg.solve(Jm, F.flatten(-2, -1)[..., None])[..., 0]
            return v - dv.unflatten(-1, (self.n_bus, 2)), F

        if iterations is not None:
            v = v0
            for _ in range(iterations):
                v, _ = step(v)
            return v
        tol = tol if tol is not None else (1e-12 if self.dtype == torch.float64 else 1e-5)
        with torch.no_grad():
            v = v0.detach()
            for _ in range(max_iter):
                v_new, F = step(v)
                if float(F.abs().amax()) < tol:
                    break
                v = v_new
            else:
                raise NetworkSolveError(f"the network solution did not converge in {max_iter} "
                                        f"Newton iterations (largest mismatch "
                                        f"{float(F.abs().amax()):.3g} pu)")
        v, _ = step(v, detach_jacobian=True)
        return v

    # ---- state equations --------------------------------------------------------------
    def rates(self, x: Tensor, op: GridOperatingPoint, *, v_guess: Tensor, Y: Tensor | None = None,
              torque_offset: Tensor | None = None, u_exc: Tensor | None = None,
              iterations: int | None = None, load_scale: Tensor | None = None,
              ) -> tuple[Tensor, dict[str, Tensor]]:
        """State derivatives at ``x``.

        Parameters
        ----------
        x : Tensor, shape (..., n_states)
        op : GridOperatingPoint
            Fixes the torques, references, loads' reference voltages.
        v_guess : Tensor, shape (..., n_bus, 2)
            Start of the network solve (the last solution).
        Y : Tensor, complex (..., n_bus, n_bus), optional
            The admittance matrix of the current topology (default: the pre-disturbance one,
            loads included).
        torque_offset : Tensor, shape (..., n_gen), optional
            Added to each machine's mechanical torque [pu, machine base].
        u_exc : Tensor, shape (..., n_exc), optional
            Added to each exciter's voltage error (a stabilising signal).
        iterations : int, optional
            Fixed Newton iterations (simulation); None: solve to convergence (linearisation).
        load_scale : Tensor, shape (..., n_load), optional
            Multiplies the nonlinear load shares (a load step).

        Returns
        -------
        dx : Tensor, shape (..., n_states)
        aux : dict
            ``"v"`` bus voltages (..., n_bus, 2), ``"Pe"`` electrical power (..., n_gen)
            [pu, machine base], ``"Vt"`` terminal voltages (..., n_gen), ``"efd"`` (..., n_gen).
        """
        groups = self.unpack(x)
        m_states, e_states = groups[:len(self.machines)], groups[len(self.machines):]
        # the field voltages: each exciter's output is a function of its own states
        batch = torch.broadcast_shapes(x.shape[:-1], op.efd.shape[:-1])
        efd = op.efd.expand(*batch, self.n_gen)
        for grp, members, s in zip(self.exciters, self.exciter_members, e_states, strict=True):
            out = grp.output(s)
            efd = efd.index_copy(-1, members, out.expand(*batch, grp.n))
        I_src, Y_g, data = self._generator_terms(m_states, efd)
        Y = self.admittance(op=op) if Y is None else Y
        net = self._network(Y)
        loads = self._loads(op) if len(self.system.loads) else None
        if loads is not None and load_scale is not None:
            loads.c = {k: (cr * load_scale, ci * load_scale) for k, (cr, ci) in loads.c.items()}
        v = self.solve_network(v_guess, net, I_src, Y_g, loads, iterations=iterations)
        Vg = v[..., self.gen_bus, :]
        Vt = torch.linalg.vector_norm(Vg, dim=-1)
        rates: list[dict[str, Tensor]] = []
        Pe_all = torch.zeros_like(Vt)
        torque = op.torque if torque_offset is None else op.torque + torque_offset
        for grp, members, s, (T, Zi, Ed, Eq) in zip(self.machines, self.machine_members,
                                                    m_states, data, strict=True):
            vdq = (T @ Vg[..., members, :, None])[..., 0]
            vd, vq = vdq[..., 0], vdq[..., 1]
            Idq = (Zi @ torch.stack((Ed - vd, Eq - vq), -1)[..., None])[..., 0]
            Id, Iq = Idq[..., 0], Idq[..., 1]
            Pe = vd * Id + vq * Iq
            te = Pe + grp.Ra * (Id * Id + Iq * Iq)
            r = grp.rotor_rates(s, torque[..., members], te, self.omega_b)
            r.update(grp.electrical_rates(s, Id, Iq, efd[..., members]))
            rates.append(r)
            Pe_all = Pe_all.index_copy(-1, members, Pe.expand_as(Vt[..., members]))
        col = 0
        for grp, members, s, in zip(self.exciters, self.exciter_members, e_states, strict=True):
            u = None if u_exc is None else u_exc[..., col:col + grp.n]
            vref = op.vref[..., col:col + grp.n]
            rates.append(grp.rates(s, Vt[..., members], vref, u))
            col += grp.n
        aux = {"v": v, "Pe": Pe_all, "Vt": Vt, "efd": efd}
        return self.pack(rates), aux

    # ---- power flow -------------------------------------------------------------------
    def power_flow(self, *, P_gen: Tensor | None = None, V_gen: Tensor | None = None,
                   load_scale: Tensor | None = None, tol: float | None = None,
                   max_iter: int = 30) -> PowerFlow:
        """The system's power flow (Newton-Raphson, :func:`powersys.loadflow.newton_raphson`).

        Buses: slack where a slack generator or an infinite bus is, PV where a PV generator is,
        PQ elsewhere; the loads at their nominal ``P + j Q`` (constant power), the PV
        generators within their reactive limits (PV-PQ switching).

        Parameters
        ----------
        P_gen, V_gen : Tensor, shape (..., n_gen), optional
            Active-power and voltage set points of the generators (system order) [pu]; default
            the system's. A leading batch shape solves many operating points at once.
        load_scale : Tensor, shape (..., n_load), optional
            Multiplies each load's ``P`` and ``Q``.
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
        """
        sys, dev, dt = self.system, self.device, self.dtype
        n, gens = self.n_bus, sys.generators
        if P_gen is None:
            P_gen = self._real([g.P for g in gens])
        if V_gen is None:
            V_gen = self._real([g.V for g in gens])
        if load_scale is None:
            load_scale = torch.ones(len(sys.loads), dtype=dt, device=dev)
        for name, value, size in (("P_gen", P_gen, self.n_gen), ("V_gen", V_gen, self.n_gen),
                                  ("load_scale", load_scale, len(sys.loads))):
            if not isinstance(value, Tensor) or value.shape[-1:] != (size,):
                raise ValueError(f"{name} must be a tensor (..., {size}), got "
                                 f"{getattr(value, 'shape', type(value).__name__)}")
        batch = torch.broadcast_shapes(P_gen.shape[:-1], V_gen.shape[:-1], load_scale.shape[:-1])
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
        inf = math.inf
        q_min, q_max = [0.0] * n, [0.0] * n
        for g in gens:
            i = sys.bus_index(g.bus)
            if g.control == "PV":
                q_min[i] += -inf if g.Q_min is None else g.Q_min
                q_max[i] += inf if g.Q_max is None else g.Q_max
        limited = any(math.isfinite(q) for q in q_min + q_max)
        Y = self.admittance()
        try:
            result = loadflow.newton_raphson(
                Y, self._long(types), P_spec - P_load, Q_spec, V_spec, self._real(theta),
                Q_min=self._real(q_min) if limited else None,
                Q_max=self._real(q_max) if limited else None, Q_load=Q_load,
                tol=(1e-12 if dt == torch.float64 else 1e-6) if tol is None else tol,
                max_iter=max_iter)
        except loadflow.LoadFlowError as err:
            bus = sys.bus_names[err.bus_index]
            raise loadflow.LoadFlowError(
                f"power flow of system {sys.name!r} did not converge: largest mismatch "
                f"{err.mismatch:.3g} pu at bus {bus!r}"
                + (f" (batch element {err.batch_index})" if err.batch_index else "")
                + "; the loading may lie beyond the network's transfer limit",
                err.batch_index, err.bus_index, err.mismatch, err.failures) from err
        # each generator's share of its bus's generation (injection plus load)
        share = torch.zeros(n, dtype=dt, device=dev).index_add(0, self.gen_bus, self.gen_scale)
        weight = self.gen_scale / share[self.gen_bus]
        P_gen_out = (result.P + P_load)[..., self.gen_bus] * weight
        Q_gen_out = (result.Q + Q_load)[..., self.gen_bus] * weight
        return PowerFlow(result, P_gen_out, Q_gen_out, P_each, Q_each)

    # ---- equilibrium ------------------------------------------------------------------
    def operating_point(self, flow: PowerFlow | None = None) -> GridOperatingPoint:
        """The equilibrium at a power flow (by default the system's own, solved here).

        Raises
        ------
        ValueError
            If the equilibrium does not hold (a state derivative above 1e-8 after
            initialisation, which would mean an inconsistent model), or the field voltage an
            exciter needs lies beyond its limits (naming the generator).
        """
        if flow is None:
            flow = self.power_flow()
        if not isinstance(flow, PowerFlow):
            raise TypeError(f"flow must be a PowerFlow (from GridModel.power_flow()), got "
                            f"{type(flow).__name__}")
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
        x0 = self.pack(m_states + e_states)
        load_V0 = V[..., self.load_bus]
        v0 = torch.stack((Vc.real, Vc.imag), -1)
        op = GridOperatingPoint(self, flow, x0, v0, torque, efd, vref, load_V0, flow.P_load,
                                flow.Q_load)
        dx, _ = self.rates(x0, op, v_guess=v0)
        worst = float(dx.abs().amax()) if dx.numel() else 0.0
        if worst > (1e-8 if self.dtype == torch.float64 else 1e-3):
            k = int(dx.abs().reshape(-1, self.n_states).amax(0).argmax())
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
