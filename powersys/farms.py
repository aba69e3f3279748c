"""The study's wind farms as devices of a multi-machine system.

The farm models are the SMIB study's (docs/model.md sections 4, 4b and 4c), at any bus:

* the **type-3 farm** (:class:`~powersys.params.WindFarm`, ``grid_side=True``): a converter that
  is a current source aligned with its bus voltage, ``I = S σ (I_p - j I_q) V`` [pu, system
  base], ``σ = 1 / max(|V|, V_current_min)``, behind the rotor, MPPT and pitch control
  (:mod:`powersys.wind`);
* the **legacy farm** (``grid_side=False``): a constant-power source ``P_w S`` (and
  ``power_factor_q`` times it) that becomes a constant admittance below the site's ``V_low``:
  ``I = (P - j Q) V / max(|V|, V_low)²``;
* the **fixed-speed SCIG farm** (:class:`~powersys.params.SCIGFarm`): the induction machine's
  slip-dependent admittance with its capacitor, ``I = (g + j b) V`` (:mod:`powersys.scig`).

Each injection enters the network solve of :class:`powersys.grid.GridModel` with its analytic
Jacobian; the states are ``"<farm>.<state>"`` in the order of the farm module's state names.
The farms' equations take one farm's parameters, so the group evaluates its farms one after
another (a system has few farms), each evaluation batched over the operating points.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor

from . import scig, wind
from .params import SCIGFarm, WindFarm
from .system import FarmSite

__all__ = ["FarmGroup"]


def _linearised(cr: Tensor, ci: Tensor, vr: Tensor, vi: Tensor, w: Tensor, m: Tensor
                ) -> tuple[Tensor, Tensor]:
    """A farm's injection ``I = c V`` with ``c = c_r + j c_i`` a function of ``m = |V|^2`` of
    derivative ``dc/dV = -w c V^T`` linearised at ``V``: the entries (..., 4) of ``J = C - w
    (C V) V^T`` (``00, 01, 10, 11``) and ``I - J V = w m I`` (..., 2)."""
    ir, ii = torch.addcmul(cr * vr, ci, vi, value=-1.0), torch.addcmul(ci * vr, cr, vi)
    wr, wi = w * ir, w * ii
    J = torch.stack(torch.broadcast_tensors(
        torch.addcmul(cr, wr, vr, value=-1.0), torch.addcmul(ci, wr, vi).neg(),
        torch.addcmul(ci, wi, vr, value=-1.0), torch.addcmul(cr, wi, vi, value=-1.0)), -1)
    wm = w * m
    return J, torch.stack(torch.broadcast_tensors(wm * ir, wm * ii), -1)


class _Type3:
    """The type-3 farm's handler (the converter as a current source)."""

    module = wind

    def __init__(self, site: FarmSite) -> None:
        self.site, self.farm = site, site.farm
        self.kinds = wind.state_names(self.farm)

    def steady(self, v: Tensor, V: Tensor, dtype) -> tuple[Tensor, Tensor, dict]:
        farm = self.farm
        rotor = wind.equilibrium(farm, v)
        on = rotor["active"].to(dtype)
        q0 = 0.0 if farm.q_control == "unity" else farm.Q_set
        return farm.S_rated * rotor["P_w"].to(dtype) * on, farm.S_rated * q0 * on, rotor

    def init(self, eq: dict, V: Tensor, v: Tensor, dtype) -> tuple[list[Tensor], Tensor, object]:
        eq = {**eq, **wind.grid_equilibrium(self.farm, eq, V)}
        states = [eq[n].to(dtype).expand(V.shape) for n in self.kinds]
        return states, eq["V_set"].to(dtype), _terms(wind, self.farm, v)

    def pre(self, s: list[Tensor], terms) -> tuple[Tensor, Tensor]:
        ip, iq = wind.converter_currents(self.farm, s[self.kinds.index("I_p")],
                                         s[self.kinds.index("I_q")])
        if terms.on is not None:
            ip, iq = ip * terms.on, iq * terms.on
        return ip, iq

    def injection(self, v: Tensor, pre) -> tuple[Tensor, Tensor]:
        ip, iq = pre
        vr, vi = v[..., 0], v[..., 1]
        m = torch.addcmul(vr * vr, vi, vi)
        floor2 = self.farm.V_current_min ** 2
        sigma = m.clamp_min(floor2).rsqrt()
        cr, ci = ip * (sigma * self.farm.S_rated), iq * (sigma * -self.farm.S_rated)
        # d(sigma)/dV = -sigma^3 V^T above the floor (sigma = 1/|V|)
        return _linearised(cr, ci, vr, vi, torch.where(m > floor2, sigma * sigma, 0.0), m)

    def rates(self, s, pre, v, V_set, terms):
        V = torch.linalg.vector_norm(v, dim=-1)
        sigma = V.clamp_min(self.farm.V_current_min).reciprocal()
        rates, p, q = wind.grid_rates(self.farm, s, pre, V, sigma, V_set, terms)
        return rates, p * self.farm.S_rated, q * self.farm.S_rated


class _Legacy:
    """The legacy farm's handler (a constant-power source with the low-voltage switch)."""

    module = wind

    def __init__(self, site: FarmSite) -> None:
        self.site, self.farm = site, site.farm
        self.kinds = wind.state_names(self.farm)

    def steady(self, v, V, dtype):
        rotor = wind.equilibrium(self.farm, v)
        P = self.farm.S_rated * rotor["P_w"].to(dtype)
        return P, P * self.farm.power_factor_q, rotor

    def init(self, eq, V, v, dtype):
        states = [eq[n].to(dtype).expand(V.shape) for n in self.kinds]
        return states, torch.zeros_like(V), _terms(wind, self.farm, v)

    def pre(self, s, terms):
        *_, p_out = wind.rates(self.farm, *s, terms)
        P = p_out * self.farm.S_rated
        return P, P * self.farm.power_factor_q

    def injection(self, v, pre):
        P, Q = pre
        vr, vi = v[..., 0], v[..., 1]
        m = vr * vr + vi * vi
        low2 = self.site.V_low ** 2
        inv = m.clamp_min(low2).reciprocal()
        # d(1/m)/dV = -2 V^T / m^2
        return _linearised(P * inv, -Q * inv, vr, vi,
                           torch.where(m > low2, 2.0 * inv, torch.zeros_like(m)), m)

    def rates(self, s, pre, v, V_set, terms):
        *rates, _ = wind.rates(self.farm, *s, terms)
        return list(rates), pre[0], pre[1]


class _SCIG:
    """The fixed-speed SCIG farm's handler (a slip-dependent admittance)."""

    module = scig

    def __init__(self, site: FarmSite) -> None:
        self.site, self.farm = site, site.farm
        self.kinds = scig.STATE_NAMES

    def steady(self, v, V, dtype):
        eq = scig.equilibrium(self.farm, v, V)
        return (self.farm.S_rated * eq["P_w"].to(dtype), self.farm.S_rated * eq["Q_w"].to(dtype),
                eq)

    def init(self, eq, V, v, dtype):
        # ``eq`` is the steady state at the power flow's own bus voltage (the power flow
        # repeats until the farm's output there is the one it injected)
        states = [eq[n].to(dtype).expand(V.shape) for n in self.kinds]
        return states, torch.zeros_like(V), _terms(scig, self.farm, v)

    def pre(self, s, terms):
        return scig.admittance(self.farm, s[self.kinds.index("slip")], terms.on)

    def injection(self, v, pre):
        g, b = pre  # a linear admittance: I - J v = 0
        J = torch.stack(torch.broadcast_tensors(g, -b, b, g), -1)
        return J, torch.zeros(*J.shape[:-1], 2, dtype=J.dtype, device=J.device)

    def rates(self, s, pre, v, V_set, terms):
        V2 = (v * v).sum(-1)
        rates, p, q = scig.rates(self.farm, s, V2, terms)
        return rates, p * self.farm.S_rated, q * self.farm.S_rated


def _terms(module, farm, v: Tensor):
    on = bool(((v >= farm.v_cut_in) & (v <= farm.v_cut_out)).all())
    return module.speed_terms(farm, v, assume_on=on)


def _handler(site: FarmSite):
    if isinstance(site.farm, SCIGFarm):
        return _SCIG(site)
    if isinstance(site.farm, WindFarm):
        return _Type3(site) if site.farm.grid_side else _Legacy(site)
    raise TypeError(f"farm {site.name!r}: no model for {type(site.farm).__name__}")


class FarmGroup:
    """The farms of a system (see the module docstring).

    Parameters
    ----------
    sites : sequence of FarmSite
    dtype : torch.dtype
    device : torch.device or str, optional
    """

    def __init__(self, sites: Sequence[FarmSite], *, dtype: torch.dtype,
                 device: torch.device | str | None = None) -> None:
        self.sites = tuple(sites)
        self.names = tuple(s.name for s in sites)
        self.handlers = [_handler(s) for s in sites]
        self.dtype, self.device = dtype, device

    @property
    def n(self) -> int:
        return len(self.sites)

    @property
    def voltage_dependent(self) -> bool:
        """Whether a farm's steady output depends on its bus voltage (the SCIG's does)."""
        return any(isinstance(h, _SCIG) for h in self.handlers)

    @property
    def state_names(self) -> tuple[str, ...]:
        """``"<farm>.<state>"``, farm by farm."""
        return tuple(f"{name}.{k}" for name, h in zip(self.names, self.handlers, strict=True)
                     for k in h.kinds)

    @property
    def n_states(self) -> int:
        return sum(len(h.kinds) for h in self.handlers)

    def split(self, block: Tensor) -> list[list[Tensor]]:
        """The states of each farm (a list of (...) tensors each) from the group's block."""
        out, off = [], 0
        for h in self.handlers:
            out.append(list(block[..., off:off + len(h.kinds)].unbind(-1)))
            off += len(h.kinds)
        return out

    def join(self, states: Sequence[Sequence[Tensor]]) -> list[Tensor]:
        """The block's parts (each (..., 1)) in state order."""
        return [s[..., None] for farm in states for s in farm]

    # ---- power flow and equilibrium ---------------------------------------------------------
    def steady_output(self, wind_speed: Tensor, V: Tensor) -> tuple[Tensor, Tensor, list]:
        """The farms' steady injections ``(P, Q)`` (..., n) [pu, system base] at their wind
        speeds and bus voltages (..., n), and each farm's steady state."""
        P, Q, eqs = [], [], []
        for k, h in enumerate(self.handlers):
            p, q, eq = h.steady(wind_speed[..., k], V[..., k], self.dtype)
            P.append(p.expand(V.shape[:-1]))
            Q.append(torch.as_tensor(q, dtype=self.dtype, device=self.device).expand(
                V.shape[:-1]))
            eqs.append(eq)
        return torch.stack(P, -1), torch.stack(Q, -1), eqs

    def init(self, eqs: list, V: Tensor, wind_speed: Tensor
             ) -> tuple[list[list[Tensor]], Tensor, list]:
        """States (per farm), voltage set points (..., n) and the wind-speed terms at the bus
        voltages ``V`` (..., n) of the power flow."""
        states, v_set, terms = [], [], []
        for k, (h, eq) in enumerate(zip(self.handlers, eqs, strict=True)):
            try:
                s, vs, t = h.init(eq, V[..., k], wind_speed[..., k], self.dtype)
            except ValueError as exc:
                raise ValueError(f"farm {self.names[k]!r}: {exc}") from exc
            states.append(s)
            v_set.append(vs)
            terms.append(t)
        return states, torch.stack(v_set, -1), terms

    def terms(self, wind_speed: Tensor) -> list:
        """The farms' wind-speed factors at the wind speeds (..., n) (during a wind change)."""
        return [h.module.speed_terms(h.farm, wind_speed[..., k])
                for k, h in enumerate(self.handlers)]

    # ---- network and rates ---------------------------------------------------------------
    def pre(self, states: list[list[Tensor]], terms: list) -> list:
        """What each farm's injection needs from its states (before the network solve)."""
        return [h.pre(s, t) for h, s, t in zip(self.handlers, states, terms, strict=True)]

    def injection(self, v: Tensor, pre: list) -> tuple[Tensor, Tensor]:
        """The injected currents [system base] linearised at the farm-bus voltages ``v``
        (..., n, 2): the derivatives' entries (..., n, 4) (``00, 01, 10, 11``) and
        ``I(v) - J v`` (..., n, 2)."""
        J, R = zip(*(h.injection(v[..., k, :], p) for k, (h, p) in
                     enumerate(zip(self.handlers, pre, strict=True))), strict=True)
        if len(J) == 1:
            return J[0][..., None, :], R[0][..., None, :]
        batch = torch.broadcast_shapes(*(j.shape[:-1] for j in J + R))
        return (torch.stack([j.expand(*batch, 4) for j in J], -2),
                torch.stack([r.expand(*batch, 2) for r in R], -2))

    def rates(self, states: list[list[Tensor]], pre: list, v: Tensor, V_set: Tensor,
              terms: list) -> tuple[list[list[Tensor]], Tensor, Tensor]:
        """Each farm's state rates and the powers it delivers ``(P, Q)`` (..., n) [pu, system
        base] at the solved farm-bus voltages ``v`` (..., n, 2)."""
        out, P, Q = [], [], []
        for k, (h, s, p, t) in enumerate(zip(self.handlers, states, pre, terms, strict=True)):
            rates, p_del, q_del = h.rates(s, p, v[..., k, :], V_set[..., k], t)
            out.append(rates)
            P.append(p_del)
            Q.append(q_del)
        batch = torch.broadcast_shapes(*(torch.as_tensor(p).shape for p in P + Q))
        return (out, torch.stack([torch.as_tensor(p).expand(batch) for p in P], -1),
                torch.stack([torch.as_tensor(q).expand(batch) for q in Q], -1))
