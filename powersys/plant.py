"""The nonlinear state equations of the SMIB + TCSC + wind-farm system, closed around controllers.

One function of (state, disturbance) gives the state derivatives of the whole closed loop, for a
batch of any leading shape (GA individuals x operating points x scenarios). The same code is
integrated by :mod:`powersys.simulate` and differentiated by :mod:`powersys.linear`, so the
state matrix and the time responses cannot disagree.

States (``docs/model.md`` section 2; Kundur 1994 §12.4, Padiyar 2008 ch. 11)::

    dδ/dt    = ω_b (ω - 1)
    dω/dt    = (P_m - P_e - D (ω - 1)) / (2H)
    dE'q/dt  = (E_fd - E_q) / T'd0,                 E_q = E'q + (X_d - X'_d) I_d
    dE_fd/dt = (K_A (V_ref - V_t + u_pss) - E_fd) / T_A      (windup limits [E_fd_min, E_fd_max])
    dX/dt    = (X_0 + K_s u_tcsc - X) / T_s                   (windup limits [X_min, X_max])

followed by the farm's states (:mod:`powersys.wind`) when the case has a farm, and by the
controllers' states. Limits are non-windup: the derivative is zeroed only while the state sits
on a limit and is pushed further, so gradients pass wherever the limit is inactive.

Speed: the simulator evaluates the right-hand side thousands of times on small batches, where
each tensor operation costs about a microsecond of dispatch whatever its size. So everything
that does not depend on the state (controller coefficients, the farm's wind-speed factors, the
choice of network solution) is computed once in a :class:`RightHandSide`, and the per-call code
is written with few, fused operations (about 150 per evaluation with the farm and a lead-lag).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Sequence
from typing import NamedTuple, Protocol

import torch
from torch import Tensor, nn

from . import network, scig, wind
from .operating import OperatingPoint
from .params import SCIGFarm, StudyCase

__all__ = [
    "GENERATOR_STATES",
    "Signals",
    "Controller",
    "ControllerFunction",
    "CONTROLLER_SLOTS",
    "check_slot",
    "check_controller",
    "prepare_controller",
    "ClosedLoop",
    "RightHandSide",
]

#: The generator's states, first in every state vector. Their positions are derived from this
#: list (``ClosedLoop.state_index``); no code uses a literal index, so reordering it reorders
#: every state vector consistently (tests/test_state_layout.py).
GENERATOR_STATES = ("delta", "omega", "Eq_p", "Efd", "X_tcsc")


class Signals(NamedTuple):
    """Measurements available to the controllers, each of shape (...)."""

    domega: Tensor  #: speed deviation ω - 1 of the synchronous generator [pu]
    domega_dot: Tensor  #: its rate of change dω/dt [pu/s]


#: ``(z, signals) -> (dz/dt, output)``: a controller evaluated at fixed parameters.
ControllerFunction = Callable[[Tensor, Signals], tuple[Tensor, Tensor]]


class Controller(Protocol):
    """What :class:`ClosedLoop` needs from a controller (see :mod:`powersys.controllers`).

    A controller may also have a ``prepare()`` method returning a :data:`ControllerFunction`
    equal to calling it, with its parameter-only work done once (:func:`prepare_controller`).
    """

    n_states: int
    state_names: tuple[str, ...]

    def __call__(self, z: Tensor, signals: Signals) -> tuple[Tensor, Tensor]:
        """Map controller states ``z`` (..., n_states) and signals to ``(dz/dt, output)``."""
        ...


#: the two controller inputs of the plant, as keyword names of :class:`ClosedLoop`
CONTROLLER_SLOTS = ("pss", "tcsc")


def check_slot(slot: object) -> str:
    """``slot`` if it names a controller input (:data:`CONTROLLER_SLOTS`), else a
    ``ValueError`` naming ``slot``."""
    if not isinstance(slot, str) or slot not in CONTROLLER_SLOTS:
        raise ValueError(f"slot must be 'pss' or 'tcsc', got {slot!r}")
    return slot


def check_controller(ctrl: object, name: str) -> Controller | None:
    """``ctrl`` if it is ``None`` or follows the :class:`Controller` protocol (an integer
    ``n_states``, a tuple ``state_names`` and a call), else a ``TypeError`` naming ``name``."""
    if ctrl is None:
        return None
    n_states = getattr(ctrl, "n_states", None)
    if (not callable(ctrl) or isinstance(n_states, bool) or not isinstance(n_states, int)
            or not isinstance(getattr(ctrl, "state_names", None), tuple)):
        raise TypeError(f"{name} must be None or a controller (n_states, state_names and a call "
                        f"(z, signals) -> (dz/dt, output), e.g. powersys.LeadLag), got "
                        f"{type(ctrl).__name__} {ctrl!r:.60}")
    return ctrl


def prepare_controller(ctrl: Controller) -> ControllerFunction:
    """``ctrl.prepare()`` where the controller has it, else the controller itself."""
    prepare = getattr(ctrl, "prepare", None)
    return ctrl if prepare is None else prepare()


def _stack_broadcast(parts: Sequence[Tensor]) -> Tensor:
    """Stack on a new last axis, broadcasting first only where the shapes differ."""
    try:
        return torch.stack(parts, dim=-1)
    except RuntimeError:  # stack needs equal shapes
        return torch.stack(torch.broadcast_tensors(*parts), dim=-1)


def _limited_rate(x: Tensor, rate: Tensor, low: float, high: float) -> Tensor:
    """Non-windup limiter: zero the rate while ``x`` sits on a limit and is pushed outwards."""
    rate = torch.where(x >= high, rate.clamp_max(0.0), rate)
    return torch.where(x <= low, rate.clamp_min(0.0), rate)


class ClosedLoop(nn.Module):
    """The plant at an operating point with optional controllers on u_pss and u_tcsc.

    Parameters
    ----------
    op : powersys.equilibrium.OperatingPoint
        The (batched) equilibrium that fixes ``V_ref``, ``P_m``, the wind speed and ``V_b``.
    pss : Controller, optional
        Controller whose output is the exciter's stabilising input ``u_pss``.
    tcsc : Controller, optional
        Controller whose output is the TCSC input ``u_tcsc``.
    network_iterations : int
        Newton iterations of the bus-m solution per evaluation from a warm start, when the farm,
        a fault or a shunt capacitor is present (three more from a cold start). Two keep the
        error of the bus solution below 1e-10 even through the fast transients after a fault.

    Notes
    -----
    The batch shape of the loop is the broadcast of the operating point's batch shape and that
    of the controllers' parameters. ``x`` is laid out as ``state_names``: the generator's five
    states, then the farm's (if any, :func:`farm_state_names`), then ``pss`` and ``tcsc``
    controller states.
    """

    def __init__(self, op, pss: Controller | None = None, tcsc: Controller | None = None, *,
                 network_iterations: int = 2) -> None:
        super().__init__()

        if not isinstance(op, OperatingPoint):
            raise TypeError(f"op must be a powersys.OperatingPoint (from operating_point(...)), "
                            f"got {type(op).__name__}")
        pss, tcsc = check_controller(pss, "pss"), check_controller(tcsc, "tcsc")
        if (isinstance(network_iterations, bool)
                or not isinstance(network_iterations, numbers.Integral) or network_iterations < 1):
            raise ValueError(f"network_iterations must be an int >= 1, got "
                             f"{network_iterations!r}")
        self.case: StudyCase = op.case
        self.op = op
        self.pss = pss
        self.tcsc = tcsc
        self.network_iterations = int(network_iterations)
        for name in ("Vref", "Pm", "Vb", "wind_speed", "delta0"):
            self.register_buffer(name, getattr(op, name).clone(), persistent=False)
        self.register_buffer("x_plant0", op.x0.clone(), persistent=False)
        self.has_wind = self.case.wind is not None
        names = list(GENERATOR_STATES)
        self.farm_state_names = farm_state_names(self.case.wind)
        names += [f"wind.{n}" for n in self.farm_state_names]
        self.n_plant = len(names)
        # voltage set-point of the type-3 farm's voltage control (from the equilibrium)
        v_set = op.farm.get("V_set") if "Q_w" in self.farm_state_names else None
        self.register_buffer("V_set", None if v_set is None else v_set.clone(), persistent=False)
        for prefix, ctrl in (("pss", pss), ("tcsc", tcsc)):
            if ctrl is not None:
                names += [f"{prefix}.{n}" for n in ctrl.state_names]
        self.state_names: tuple[str, ...] = tuple(names)
        #: position of every state by name (derived from :attr:`state_names`)
        self.state_index: dict[str, int] = {n: i for i, n in enumerate(names)}
        self.n_states = len(names)
        n_pss = 0 if pss is None else pss.n_states
        self._pss_slice = slice(self.n_plant, self.n_plant + n_pss)
        self._tcsc_slice = slice(self.n_plant + n_pss, self.n_states)

    # ------------------------------------------------------------------ helpers
    def initial_state(self) -> Tensor:
        """Equilibrium state (..., n_states): the plant's equilibrium, controller states zero."""
        x = self.x_plant0
        n_ctrl = self.n_states - self.n_plant
        if n_ctrl:
            x = torch.cat([x, x.new_zeros(*x.shape[:-1], n_ctrl)], dim=-1)
        return x

    @property
    def needs_newton(self) -> bool:
        """Whether the bus-m equations need the iterative solution (farm or shunt capacitor)."""
        return self.has_wind or self.case.network.B_shunt != 0.0

    def divergence_limits(self) -> dict[int, tuple[float, float]]:
        """State index -> (reference, limit) of the simulator's per-element divergence flags
        beyond δ and ω: the SCIG farm's slip (run away past pull-out when ``|s| > slip_limit``)."""
        if isinstance(self.case.wind, SCIGFarm):
            return {self.state_names.index("wind.slip"): (0.0, self.case.wind.slip_limit)}
        return {}

    def state_bounds(self, like: Tensor) -> tuple[Tensor, Tensor]:
        """Lower and upper bounds (n_states,) of the states: E_fd's and X_TCSC's limits, else
        infinite; dtype and device of ``like``.

        The non-windup rates stop a limited state at its limit in continuous time, but an RK4
        step can still carry it past (E_fd reached 19 pu against a 6 pu ceiling during a fault),
        so the simulator clamps every step into these bounds.
        """
        e, t = self.case.exciter, self.case.tcsc
        lo = torch.full((self.n_states,), -math.inf, dtype=like.dtype, device=like.device)
        hi = torch.full_like(lo, math.inf)
        i_efd, i_x = self.state_index["Efd"], self.state_index["X_tcsc"]
        lo[i_efd], hi[i_efd], lo[i_x], hi[i_x] = e.Efd_min, e.Efd_max, t.X_min, t.X_max
        return lo, hi

    def right_hand_side(self, *, newton: bool | None = None,
                        wind_varies: bool = True) -> RightHandSide:
        """The state equations with everything that does not depend on the state precomputed.

        Parameters
        ----------
        newton : bool, optional
            Use the iterative network solution (default: where :attr:`needs_newton`); a caller
            that will apply a fault must ask for it.
        wind_varies : bool
            Whether calls pass a wind-speed change ``dv``; if not, the farm's wind-speed factors
            are computed once here.
        """
        return RightHandSide(self, newton=self.needs_newton if newton is None else newton,
                             wind_varies=wind_varies)

    def solve_network(self, x: Tensor, fault: Tensor | float = 0.0,
                      dv: Tensor | float = 0.0, sigma_guess: Tensor | None = None,
                      iterations: int | None = None,
                      force_newton: bool | None = None) -> network.NetworkSolution:
        """Network solution for the states ``x`` (..., n_states) (see :mod:`powersys.network`)."""
        fault, dv = _optional(fault), _optional(dv)
        rhs = self.right_hand_side(newton=self._newton(fault, force_newton),
                                   wind_varies=dv is not None)
        return rhs.solve_network(x.unbind(-1), fault, dv, sigma_guess, iterations)[0]

    def _newton(self, fault, force_newton: bool | None) -> bool:
        # a fault needs the iterative solution even without a farm
        return self.needs_newton or (fault is not None if force_newton is None else force_newton)

    # ------------------------------------------------------------------ dynamics
    def forward(self, x: Tensor, pm_offset: Tensor | float = 0.0, fault: Tensor | float = 0.0,
                dv: Tensor | float = 0.0, sigma_guess: Tensor | None = None,
                force_newton: bool | None = None) -> tuple[Tensor, dict[str, Tensor]]:
        """State derivatives of the closed loop.

        Parameters
        ----------
        x : Tensor, shape (..., n_states)
            States laid out as :attr:`state_names`.
        pm_offset : Tensor or float, broadcastable to (...)
            Mechanical-power change added to the equilibrium ``P_m`` [pu].
        fault : Tensor or float, broadcastable to (...)
            1 while a three-phase fault (reactance ``Network.X_fault``) is on at bus m, else 0.
        dv : Tensor or float, broadcastable to (...)
            Wind-speed change added to the operating point's wind speed [m/s].
        sigma_guess : Tensor, optional
            Warm start of the bus-m solution (``aux["sigma"]`` of an earlier evaluation).
        force_newton : bool, optional
            Use the iterative network solution even where the closed form applies; by default
            whenever ``fault`` is a tensor or non-zero.

        Returns
        -------
        dx : Tensor, shape (..., n_states)
        aux : dict of Tensor, each (...)
            ``Pe``, ``Vt``, ``Vm``, ``Vmd``, ``Vmq``, ``residual``, ``u_pss``, ``u_tcsc``,
            ``domega_dot``, ``P_farm`` and ``Q_farm`` (the farm's active and reactive power
            delivered at bus m, system base, zero without a farm), and ``sigma`` with the
            iterative network solution.
        """
        fault, dv = _optional(fault), _optional(dv)
        rhs = self.right_hand_side(newton=self._newton(fault, force_newton),
                                   wind_varies=dv is not None)
        return rhs(x, self.Pm + pm_offset, fault, dv, sigma_guess)


def farm_state_names(farm) -> tuple[str, ...]:
    """The farm's state names (without the ``wind.`` prefix) for ``StudyCase.wind``."""
    if farm is None:
        return ()
    if isinstance(farm, SCIGFarm):
        return scig.STATE_NAMES
    return wind.state_names(farm)


def _optional(value: Tensor | float) -> Tensor | float | None:
    """A disturbance input, or None for the Python number 0 (nothing applied)."""
    return None if not isinstance(value, Tensor) and value == 0 else value


class RightHandSide:
    """The closed loop's state equations, prepared for many evaluations (the simulator's hot path).

    Build it with :meth:`ClosedLoop.right_hand_side`; it holds the prepared controllers, the
    farm's wind-speed factors and the model's constants, so it must be rebuilt after the
    parameters change.
    """

    def __init__(self, loop: ClosedLoop, *, newton: bool, wind_varies: bool) -> None:
        self.loop = loop
        self.newton = newton
        case = loop.case
        g, e, t, net = case.generator, case.exciter, case.tcsc, case.network
        self.farm = case.wind
        # which farm model: None, "legacy" (constant power), "grid" (type 3) or "scig"
        self.kind = None if self.farm is None else (
            "scig" if isinstance(self.farm, SCIGFarm) else
            "grid" if self.farm.grid_side else "legacy")
        self._speed_terms = scig.speed_terms if self.kind == "scig" else wind.speed_terms
        self.farm_slice = slice(len(GENERATOR_STATES), loop.n_plant)
        self.farm_index = {name: i for i, name in enumerate(loop.farm_state_names)}
        self.i_delta, self.i_omega, self.i_eq, self.i_efd, self.i_x = (
            loop.state_index[n] for n in ("delta", "omega", "Eq_p", "Efd", "X_tcsc"))
        self.V_set = loop.V_set
        self.wind_varies = wind_varies and self.farm is not None
        self.pss = None if loop.pss is None else prepare_controller(loop.pss)
        self.tcsc = None if loop.tcsc is None else prepare_controller(loop.tcsc)
        self.terms = None
        if self.farm is not None and not self.wind_varies:
            v = loop.wind_speed
            on = bool(((v >= self.farm.v_cut_in) & (v <= self.farm.v_cut_out)).all())
            self.terms = self._speed_terms(self.farm, v, assume_on=on)
        self.geometry = dict(Xq=g.Xq, Xd_p=g.Xd_p, XT=net.XT, XL=net.XL, Vb=loop.Vb)
        self.v_low = net.V_low
        self.b_shunt = -net.B_shunt
        self.inv_X_fault = 1.0 / net.X_fault
        self.S_rated = None if self.farm is None else self.farm.S_rated
        self.q_factor = None if self.kind != "legacy" else self.farm.power_factor_q
        # the state equations' constants, in the form the per-call code uses them
        self.D, self.inv_M, self.omega_b = g.D, 1.0 / g.M, g.omega_b
        self.Xd_gap, self.inv_Td0 = g.Xd - g.Xd_p, 1.0 / g.Td0_p
        self.KA_TA, self.inv_TA = e.KA / e.TA, 1.0 / e.TA
        self.Efd_limits = (e.Efd_min, e.Efd_max)
        self.X0_Ts, self.Ks_Ts, self.inv_Ts = t.X0 / t.Ts, t.Ks / t.Ts, 1.0 / t.Ts
        self.X_limits = (t.X_min, t.X_max)
        self.pss_slice, self.tcsc_slice = loop._pss_slice, loop._tcsc_slice

    def solve_network(self, s: Sequence[Tensor], fault: Tensor | float | None,
                      dv: Tensor | float | None, sigma_guess: Tensor | None = None,
                      iterations: int | None = None):
        """Network solution, the farm's rates and its injection for the states ``s`` (x unbound).

        Returns
        -------
        (NetworkSolution, list of Tensor or None, (P, Q) or None)
            The farm's state derivatives and the active and reactive power it delivers at bus m
            [pu on the system base], None without a farm.
        """
        delta, Eq_p, X = s[self.i_delta], s[self.i_eq], s[self.i_x].clamp(*self.X_limits)
        b = None if fault is None else fault * self.inv_X_fault
        if self.b_shunt != 0.0:
            b = self.b_shunt if b is None else b + self.b_shunt
        if self.farm is None:
            return self._solve(delta, Eq_p, X, None, None, b, sigma_guess, iterations), None, None
        terms = self.terms
        if self.wind_varies:
            v = self.loop.wind_speed if dv is None else self.loop.wind_speed + dv
            terms = self._speed_terms(self.farm, v)
        fs = s[self.farm_slice]
        if self.kind == "legacy":
            *farm_rates, p_out = wind.rates(self.farm, *fs, terms)
            P_inj = p_out * self.S_rated
            Q_inj = P_inj * self.q_factor if self.q_factor != 0.0 else None
            sol = self._solve(delta, Eq_p, X, P_inj, Q_inj, b, sigma_guess, iterations)
            return sol, farm_rates, (P_inj, torch.zeros_like(P_inj) if Q_inj is None else Q_inj)
        if self.kind == "scig":
            g, b_farm = scig.admittance(self.farm, fs[self.farm_index["slip"]], terms.on)
            b = b_farm if b is None else b + b_farm
            sol = network.solve_admittance(delta, Eq_p, X, g, b, **self.geometry)
            V2 = torch.addcmul(sol.Vmd * sol.Vmd, sol.Vmq, sol.Vmq)
            farm_rates, p_e, q_e = scig.rates(self.farm, fs, V2, terms)
            return sol, farm_rates, (p_e * self.S_rated, q_e * self.S_rated)
        ip, iq = wind.converter_currents(self.farm, fs[self.farm_index["I_p"]],
                                         fs[self.farm_index["I_q"]])
        if terms.on is not None:
            ip, iq = ip * terms.on, iq * terms.on
        sol = self._solve(delta, Eq_p, X, ip * self.S_rated, iq * self.S_rated, b, sigma_guess,
                          iterations, current=True)
        V = torch.hypot(sol.Vmd, sol.Vmq)
        farm_rates, p_del, q_del = wind.grid_rates(self.farm, fs, (ip, iq), V, sol.sigma,
                                                   self.V_set, terms)
        return sol, farm_rates, (p_del * self.S_rated, q_del * self.S_rated)

    def _solve(self, delta, Eq_p, X, P_inj, Q_inj, b, sigma_guess, iterations, current=False):
        if not self.newton:
            return network.closed_form(delta, Eq_p, X, **self.geometry)
        if iterations is None:  # a cold start needs a few more iterations than a warm one
            iterations = self.loop.network_iterations + (0 if sigma_guess is not None else 3)
        v_floor = self.farm.V_current_min if current else self.v_low
        return network.solve(delta, Eq_p, X, 0.0 if P_inj is None else P_inj, Q_inj, b,
                             sigma_guess=sigma_guess, iterations=iterations, current=current,
                             v_floor=v_floor, **self.geometry)

    def __call__(self, x: Tensor, Pm: Tensor, fault: Tensor | float | None = None,
                 dv: Tensor | float | None = None,
                 sigma_guess: Tensor | None = None) -> tuple[Tensor, dict[str, Tensor]]:
        """State derivatives (see :meth:`ClosedLoop.forward`).

        Parameters
        ----------
        x : Tensor, shape (..., n_states)
        Pm : Tensor, broadcastable to (...)
            Mechanical power [pu] (the equilibrium's plus any step).
        fault : Tensor, optional
            1 while the fault is on, 0 otherwise; None: no fault.
        dv : Tensor, optional
            Wind-speed change [m/s] (used only if built with ``wind_varies=True``).
        sigma_guess : Tensor, optional
            Warm start of the network solution.

        Returns
        -------
        dx : Tensor, shape (..., n_states)
        aux : dict of Tensor
            As :meth:`ClosedLoop.forward`.
        """
        s = x.unbind(-1)
        z_pss = None if self.pss is None else x[..., self.pss_slice]
        z_tcsc = None if self.tcsc is None else x[..., self.tcsc_slice]
        parts, pieces, aux = self._evaluate(s, z_pss, z_tcsc, Pm, fault, dv, sigma_guess)
        dx = _stack_broadcast(parts)
        if pieces:
            pieces.insert(0, dx)
            try:
                dx = torch.cat(pieces, dim=-1)
            except RuntimeError:  # batch shapes differ: broadcast first
                batch = torch.broadcast_shapes(*(p.shape[:-1] for p in pieces))
                dx = torch.cat([p.expand(*batch, p.shape[-1]) for p in pieces], dim=-1)
        return dx, aux

    def rates(self, s: Sequence[Tensor], Pm: Tensor, fault: Tensor | float | None = None,
              dv: Tensor | float | None = None,
              sigma_guess: Tensor | None = None) -> tuple[list[Tensor], dict[str, Tensor]]:
        """The state equations on unbound states: :meth:`__call__` without the stacking.

        Parameters
        ----------
        s : sequence of n_states Tensors, each (...)
            The states one by one (``x.unbind(-1)``), laid out as ``ClosedLoop.state_names``.
        Pm, fault, dv, sigma_guess
            As :meth:`__call__`.

        Returns
        -------
        rates : list of n_states Tensors
            ``dx.unbind(-1)`` of :meth:`__call__` (each broadcastable to the batch shape).
        aux : dict of Tensor
            As :meth:`__call__`.
        """
        z_pss = None if self.pss is None else torch.stack(s[self.pss_slice], -1)
        z_tcsc = None if self.tcsc is None else torch.stack(s[self.tcsc_slice], -1)
        parts, pieces, aux = self._evaluate(s, z_pss, z_tcsc, Pm, fault, dv, sigma_guess)
        for dz in pieces:
            parts += dz.unbind(-1)
        return parts, aux

    def _evaluate(self, s, z_pss, z_tcsc, Pm, fault, dv, sigma_guess):
        """(plant rates one by one, the controllers' dz (..., n_c), aux)."""
        omega, Eq_p, Efd, X = s[self.i_omega], s[self.i_eq], s[self.i_efd], s[self.i_x]
        sol, farm_rates, farm_pq = self.solve_network(s, fault, dv, sigma_guess)
        Pe = sol.electrical_power()
        Vt = torch.hypot(sol.Vtd, sol.Vtq)
        domega = omega - 1.0
        accel = Pm - Pe if self.D == 0.0 else torch.add(Pm - Pe, domega, alpha=-self.D)
        omega_dot = accel * self.inv_M
        signals = Signals(domega, omega_dot)
        pieces = []
        u_pss = u_tcsc = None
        if self.pss is not None:
            dz_pss, u_pss = self.pss(z_pss, signals)
            pieces.append(dz_pss)
        if self.tcsc is not None:
            dz_tcsc, u_tcsc = self.tcsc(z_tcsc, signals)
            pieces.append(dz_tcsc)
        # T'd0 dE'q/dt = E_fd - E'q - (X_d - X'_d) I_d
        Eq_rate = torch.add(Efd.clamp(*self.Efd_limits) - Eq_p, sol.Id,
                            alpha=-self.Xd_gap) * self.inv_Td0
        # T_A dE_fd/dt = K_A (V_ref - V_t + u_pss) - E_fd
        v_err = self.loop.Vref - Vt if u_pss is None else self.loop.Vref - Vt + u_pss
        Efd_rate = torch.add(v_err * self.KA_TA, Efd, alpha=-self.inv_TA)
        # T_s dX/dt = X_0 + K_s u_tcsc - X
        X_rate = torch.add(X * -self.inv_Ts, self.X0_Ts)
        if u_tcsc is not None:
            X_rate = torch.add(X_rate, u_tcsc, alpha=self.Ks_Ts)
        rates = {"delta": domega * self.omega_b, "omega": omega_dot, "Eq_p": Eq_rate,
                 "Efd": _limited_rate(Efd, Efd_rate, *self.Efd_limits),
                 "X_tcsc": _limited_rate(X, X_rate, *self.X_limits)}
        parts = [rates[n] for n in GENERATOR_STATES]
        if farm_rates is not None:
            parts += farm_rates
        zero = None
        if u_pss is None or u_tcsc is None or farm_pq is None:
            zero = torch.zeros_like(domega)
        aux = {"Pe": Pe, "Vt": Vt, "Vm": torch.hypot(sol.Vmd, sol.Vmq), "Vmd": sol.Vmd,
               "Vmq": sol.Vmq, "residual": sol.residual,
               "u_pss": zero if u_pss is None else u_pss,
               "u_tcsc": zero if u_tcsc is None else u_tcsc, "domega_dot": omega_dot,
               "P_farm": zero if farm_pq is None else farm_pq[0],
               "Q_farm": zero if farm_pq is None else farm_pq[1]}
        if sol.sigma is not None:
            aux["sigma"] = sol.sigma
        return parts, pieces, aux
