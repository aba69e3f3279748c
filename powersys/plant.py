"""The nonlinear state equations of the SMIB + TCSC + wind-farm system, closed around controllers.

One function of (state, disturbance) gives the state derivatives of the whole closed loop, for a
batch of any leading shape (GA individuals x operating points x scenarios). The same code is
integrated by :mod:`powersys.simulate` and differentiated by :mod:`powersys.linear`, so the
state matrix and the time responses cannot disagree.

States (``shared/design/model.md`` section 2; Kundur 1994 §12.4, Padiyar 2008 ch. 11)::

    dδ/dt    = ω_b (ω - 1)
    dω/dt    = (P_m - P_e - D (ω - 1)) / (2H)
    dE'q/dt  = (E_fd - E_q) / T'd0,                 E_q = E'q + (X_d - X'_d) I_d
    dE_fd/dt = (K_A (V_ref - V_t + u_pss) - E_fd) / T_A      (windup limits [E_fd_min, E_fd_max])
    dX/dt    = (X_0 + K_s u_tcsc - X) / T_s                   (windup limits [X_min, X_max])

followed by the farm's states (:mod:`powersys.wind`) when the case has a farm, and by the
controllers' states. Limits are non-windup: the derivative is zeroed only while the state sits
on a limit and is pushed further, so gradients pass wherever the limit is inactive.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

import torch
from torch import Tensor, nn

from . import network, wind
from .params import StudyCase

__all__ = [
    "GENERATOR_STATES",
    "Signals",
    "Controller",
    "ClosedLoop",
]

GENERATOR_STATES = ("delta", "omega", "Eq_p", "Efd", "X_tcsc")


class Signals(NamedTuple):
    """Measurements available to the controllers, each of shape (...)."""

    domega: Tensor  #: speed deviation ω - 1 of the synchronous generator [pu]
    domega_dot: Tensor  #: its rate of change dω/dt [pu/s]


class Controller(Protocol):
    """What :class:`ClosedLoop` needs from a controller (see :mod:`powersys.controllers`)."""

    n_states: int
    state_names: tuple[str, ...]

    def __call__(self, z: Tensor, signals: Signals) -> tuple[Tensor, Tensor]:
        """Map controller states ``z`` (..., n_states) and signals to ``(dz/dt, output)``."""
        ...


def _limited_rate(x: Tensor, rate: Tensor, low: float, high: float) -> Tensor:
    """Non-windup limiter: zero the rate while ``x`` sits on a limit and is pushed outwards."""
    blocked = ((x >= high) & (rate > 0)) | ((x <= low) & (rate < 0))
    return torch.where(blocked, torch.zeros_like(rate), rate)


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
        a fault or a shunt capacitor is present (two more from a cold start).

    Notes
    -----
    The batch shape of the loop is the broadcast of the operating point's batch shape and that
    of the controllers' parameters. ``x`` is laid out as ``state_names``: the generator's five
    states, then the farm's four (if any), then ``pss`` and ``tcsc`` controller states.
    """

    def __init__(self, op, pss: Controller | None = None, tcsc: Controller | None = None, *,
                 network_iterations: int = 2) -> None:
        super().__init__()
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
        if self.has_wind:
            names += [f"wind.{n}" for n in wind.STATE_NAMES]
        self.n_plant = len(names)
        for prefix, ctrl in (("pss", pss), ("tcsc", tcsc)):
            if ctrl is not None:
                names += [f"{prefix}.{n}" for n in ctrl.state_names]
        self.state_names: tuple[str, ...] = tuple(names)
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

    def solve_network(self, x: Tensor, fault: Tensor | float = 0.0,
                      dv: Tensor | float = 0.0, Vm_guess=None, iterations: int | None = None,
                      force_newton: bool | None = None,
                      farm_power=None) -> network.NetworkSolution:
        """Network solution for the states ``x`` (..., n_states) (see :mod:`powersys.network`).

        ``farm_power`` optionally passes the farm's ``(P_out, Q_out)`` already computed by the
        caller (pu of the farm rating), saving a second evaluation of the farm model.
        """
        case = self.case
        g, net = case.generator, case.network
        delta, Eq_p, X = x[..., 0], x[..., 2], x[..., 4]
        X = X.clamp(case.tcsc.X_min, case.tcsc.X_max)
        geometry = dict(Xq=g.Xq, Xd_p=g.Xd_p, XT=net.XT, XL=net.XL, Vb=self.Vb)
        if force_newton is None:  # a fault needs the iterative solution even without a farm
            force_newton = isinstance(fault, Tensor) or fault != 0.0
        if not (self.needs_newton or force_newton):
            return network.closed_form(delta, Eq_p, X, **geometry)
        if self.has_wind:
            P_w, Q_w = farm_power if farm_power is not None else self._wind(x, dv)[1:]
            P_inj, Q_inj = case.wind.S_rated * P_w, case.wind.S_rated * Q_w
        else:
            P_inj = Q_inj = torch.zeros_like(delta)
        b = fault / net.X_fault - net.B_shunt
        b = torch.as_tensor(b, dtype=x.dtype, device=x.device)
        if iterations is None:  # a cold start needs a few more iterations than a warm one
            iterations = self.network_iterations + (0 if Vm_guess is not None else 2)
        return network.solve(delta, Eq_p, X, P_inj, Q_inj, b, Vm_guess=Vm_guess,
                             iterations=iterations, **geometry)

    def _wind(self, x: Tensor, dv: Tensor | float):
        v = self.wind_speed + dv
        return wind.derivatives(self.case.wind, x[..., 5:9], v)

    def project(self, x: Tensor) -> Tensor:
        """Clamp E_fd and X_TCSC into their limits, (..., n_states) -> (..., n_states).

        The non-windup rates stop a limited state at its limit in continuous time, but an RK4
        step can still carry it past (E_fd reached 19 pu against a 6 pu ceiling during a fault);
        the simulator projects every step back onto the limits.
        """
        e, t = self.case.exciter, self.case.tcsc
        return torch.cat([x[..., :3], x[..., 3:4].clamp(e.Efd_min, e.Efd_max),
                          x[..., 4:5].clamp(t.X_min, t.X_max), x[..., 5:]], dim=-1)

    # ------------------------------------------------------------------ dynamics
    def forward(self, x: Tensor, pm_offset: Tensor | float = 0.0, fault: Tensor | float = 0.0,
                dv: Tensor | float = 0.0, Vm_guess=None,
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
        Vm_guess : (Tensor, Tensor), optional
            Warm start of the bus-m voltage for the Newton iterations.
        force_newton : bool, optional
            Use the iterative network solution even where the closed form applies; by default
            whenever ``fault`` is a tensor or non-zero.

        Returns
        -------
        dx : Tensor, shape (..., n_states)
        aux : dict of Tensor, each (...)
            ``Pe``, ``Vt``, ``Vm``, ``Vmd``, ``Vmq``, ``residual``, ``u_pss``, ``u_tcsc``,
            ``domega_dot``.
        """
        case = self.case
        g, e, t = case.generator, case.exciter, case.tcsc
        delta, omega, Eq_p, Efd, X = (x[..., i] for i in range(5))
        farm = self._wind(x, dv) if self.has_wind else None
        sol = self.solve_network(x, fault, dv, Vm_guess, force_newton=force_newton,
                                 farm_power=None if farm is None else farm[1:])
        Pe = sol.electrical_power()
        Vt = sol.Vt
        domega = omega - 1.0
        omega_dot = (self.Pm + pm_offset - Pe - g.D * domega) / g.M
        signals = Signals(domega, omega_dot)
        zero = torch.zeros_like(delta)
        u_pss, dz_pss = self._control(self.pss, x[..., self._pss_slice], signals, zero)
        u_tcsc, dz_tcsc = self._control(self.tcsc, x[..., self._tcsc_slice], signals, zero)
        Eq = Eq_p + (g.Xd - g.Xd_p) * sol.Id
        Efd_rate = (e.KA * (self.Vref - Vt + u_pss) - Efd) / e.TA
        X_rate = (t.X0 + t.Ks * u_tcsc - X) / t.Ts
        parts = [
            g.omega_b * domega,
            omega_dot,
            (Efd.clamp(e.Efd_min, e.Efd_max) - Eq) / g.Td0_p,
            _limited_rate(Efd, Efd_rate, e.Efd_min, e.Efd_max),
            _limited_rate(X, X_rate, t.X_min, t.X_max),
        ]
        dx = torch.stack(torch.broadcast_tensors(*parts), dim=-1)
        pieces = [dx]
        if farm is not None:
            pieces.append(farm[0])
        pieces += [dz for dz in (dz_pss, dz_tcsc) if dz is not None]
        if len(pieces) > 1:
            batch = torch.broadcast_shapes(*(p.shape[:-1] for p in pieces))
            dx = torch.cat([p.expand(*batch, p.shape[-1]) for p in pieces], dim=-1)
        aux = {"Pe": Pe, "Vt": Vt, "Vm": sol.Vm, "Vmd": sol.Vmd, "Vmq": sol.Vmq,
               "residual": sol.residual, "u_pss": u_pss, "u_tcsc": u_tcsc,
               "domega_dot": omega_dot}
        return dx, aux

    @staticmethod
    def _control(ctrl, z: Tensor, signals: Signals, zero: Tensor):
        if ctrl is None:
            return zero, None
        dz, y = ctrl(z, signals)
        return y, dz
