"""The study's type-3 wind farm as a device of a multi-machine system.

The farm model is the SMIB study's (:mod:`powersys.wind`, docs/model.md section 4b): a
variable-speed rotor with MPPT and pitch control behind a converter that is a current source
aligned with its bus voltage, with reactive-power control, a current limit with reactive
priority, a grid-code reactive boost in dips and an active-current recovery ramp. Here it sits
at any bus: its injection enters the network solve of :class:`powersys.grid.GridModel` as the
current ``I = S σ (I_p - j I_q) V`` [pu, system base], ``σ = 1 / max(|V|, V_current_min)``,
with its analytic Jacobian; its states are ``"<farm>.<state>"`` in the order of
:func:`powersys.wind.state_names`.

The farm's equations take one farm's parameters (a :class:`~powersys.params.WindFarm`), so the
group evaluates its farms one after another (a system has few farms); every evaluation is
batched over the operating points. The fixed-speed SCIG farm and the legacy constant-power
farm are not devices of the general network yet.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor

from . import wind
from .params import WindFarm
from .system import FarmSite

__all__ = ["FarmGroup"]


class FarmGroup:
    """The type-3 farms of a system (see the module docstring).

    Parameters
    ----------
    sites : sequence of FarmSite
        Each with a :class:`~powersys.params.WindFarm` with ``grid_side=True``.
    dtype : torch.dtype
    device : torch.device or str, optional

    Raises
    ------
    NotImplementedError
        For a SCIG farm or a legacy (``grid_side=False``) farm, naming it.
    """

    def __init__(self, sites: Sequence[FarmSite], *, dtype: torch.dtype,
                 device: torch.device | str | None = None) -> None:
        for site in sites:
            if not (isinstance(site.farm, WindFarm) and site.farm.grid_side):
                kind = (type(site.farm).__name__ if not isinstance(site.farm, WindFarm)
                        else "a WindFarm with grid_side=False (the legacy farm)")
                raise NotImplementedError(
                    f"farm {site.name!r}: only the type-3 WindFarm with grid_side=True is a "
                    f"device of the general network so far, got {kind}")
        self.sites = tuple(sites)
        self.names = tuple(s.name for s in sites)
        self.farms = tuple(s.farm for s in sites)
        self.dtype, self.device = dtype, device
        self._kinds = [wind.state_names(f) for f in self.farms]

    @property
    def n(self) -> int:
        return len(self.sites)

    @property
    def state_names(self) -> tuple[str, ...]:
        """``"<farm>.<state>"``, farm by farm."""
        return tuple(f"{name}.{k}" for name, kinds in zip(self.names, self._kinds, strict=True)
                     for k in kinds)

    @property
    def n_states(self) -> int:
        return sum(len(k) for k in self._kinds)

    @property
    def S_rated(self) -> Tensor:
        """The farms' ratings on the system base, (n,)."""
        return torch.tensor([f.S_rated for f in self.farms], dtype=self.dtype,
                            device=self.device)

    def split(self, block: Tensor) -> list[list[Tensor]]:
        """The states of each farm (a list of (...) tensors each) from the group's block."""
        out, off = [], 0
        for kinds in self._kinds:
            out.append(list(block[..., off:off + len(kinds)].unbind(-1)))
            off += len(kinds)
        return out

    def join(self, states: Sequence[Sequence[Tensor]]) -> list[Tensor]:
        """The block's parts (each (..., 1)) in state order."""
        return [s[..., None] for farm in states for s in farm]

    # ---- power flow and equilibrium ---------------------------------------------------------
    def steady_output(self, wind_speed: Tensor) -> tuple[Tensor, Tensor, list[dict]]:
        """The farms' steady injections ``(P, Q)`` (..., n) [pu, system base] at their wind
        speeds (..., n), and each farm's rotor equilibrium (:func:`powersys.wind.equilibrium`)."""
        P, Q, rotors = [], [], []
        for k, farm in enumerate(self.farms):
            rotor = wind.equilibrium(farm, wind_speed[..., k])
            on = rotor["active"].to(self.dtype)
            q0 = 0.0 if farm.q_control == "unity" else farm.Q_set
            P.append(farm.S_rated * rotor["P_w"].to(self.dtype) * on)
            Q.append(farm.S_rated * q0 * on)
            rotors.append(rotor)
        return torch.stack(P, -1), torch.stack(Q, -1), rotors

    def init(self, rotors: list[dict], V: Tensor, wind_speed: Tensor
             ) -> tuple[list[list[Tensor]], Tensor, list]:
        """States (per farm), voltage set points (..., n) and the wind-speed terms for the
        bus voltages ``V`` (..., n) of the power flow."""
        states, v_set, terms = [], [], []
        for k, (farm, rotor, kinds) in enumerate(zip(self.farms, rotors, self._kinds,
                                                     strict=True)):
            try:
                eq = {**rotor, **wind.grid_equilibrium(farm, rotor, V[..., k])}
            except ValueError as exc:
                raise ValueError(f"farm {self.names[k]!r}: {exc}") from exc
            states.append([eq[n].to(self.dtype).expand(V.shape[:-1]) for n in kinds])
            v_set.append(eq["V_set"].to(self.dtype))
            v = wind_speed[..., k]
            on = bool(((v >= farm.v_cut_in) & (v <= farm.v_cut_out)).all())
            terms.append(wind.speed_terms(farm, v, assume_on=on))
        return states, torch.stack(v_set, -1), terms

    # ---- network and rates ---------------------------------------------------------------
    def currents(self, states: list[list[Tensor]], terms: list) -> list[tuple[Tensor, Tensor]]:
        """Each farm's converter currents ``(I_p, I_q)`` [pu of its rating], each (...)."""
        out = []
        for farm, s, kinds, t in zip(self.farms, states, self._kinds, terms, strict=True):
            ip, iq = wind.converter_currents(farm, s[kinds.index("I_p")], s[kinds.index("I_q")])
            if t.on is not None:
                ip, iq = ip * t.on, iq * t.on
            out.append((ip, iq))
        return out

    def injection(self, v: Tensor, currents: list[tuple[Tensor, Tensor]]
                  ) -> tuple[Tensor, Tensor]:
        """Injected currents (..., n, 2) [system base] at the farm-bus voltages ``v``
        (..., n, 2) and their derivatives (..., n, 2, 2)."""
        I, J = [], []
        for k, (farm, (ip, iq)) in enumerate(zip(self.farms, currents, strict=True)):
            vr, vi = v[..., k, 0], v[..., k, 1]
            m = vr * vr + vi * vi
            floor = farm.V_current_min
            sigma = m.clamp_min(floor * floor).rsqrt()
            cr, ci = ip * (farm.S_rated * sigma), -iq * (farm.S_rated * sigma)
            ir, ii = cr * vr - ci * vi, ci * vr + cr * vi
            C = torch.stack(torch.broadcast_tensors(torch.stack((cr, -ci), -1),
                                                    torch.stack((ci, cr), -1)), -2)
            # d(sigma)/dV = -sigma^3 V^T above the floor (sigma = 1/|V|)
            w = torch.where(m > floor * floor, sigma * sigma, torch.zeros_like(m))
            cv = torch.stack((ir, ii), -1)
            vv = torch.stack((vr, vi), -1)
            I.append(cv)
            J.append(C - w[..., None, None] * cv[..., :, None] * vv[..., None, :])
        batch = torch.broadcast_shapes(*(i.shape[:-1] for i in I))
        return (torch.stack([i.expand(*batch, 2) for i in I], -2),
                torch.stack([j.expand(*batch, 2, 2) for j in J], -3))

    def rates(self, states: list[list[Tensor]], currents: list[tuple[Tensor, Tensor]],
              v: Tensor, V_set: Tensor, terms: list) -> tuple[list[list[Tensor]], Tensor, Tensor]:
        """Each farm's state rates and the powers it delivers ``(P, Q)`` (..., n) [pu, system
        base] at the solved farm-bus voltages ``v`` (..., n, 2)."""
        out, P, Q = [], [], []
        for k, (farm, s, cur, t) in enumerate(zip(self.farms, states, currents, terms,
                                                  strict=True)):
            V = torch.linalg.vector_norm(v[..., k, :], dim=-1)
            sigma = V.clamp_min(farm.V_current_min).reciprocal()
            rates, p_del, q_del = wind.grid_rates(farm, s, cur, V, sigma, V_set[..., k], t)
            out.append(rates)
            P.append(p_del * farm.S_rated)
            Q.append(q_del * farm.S_rated)
        batch = torch.broadcast_shapes(*(p.shape for p in P))
        return out, torch.stack([p.expand(batch) for p in P], -1), torch.stack(
            [q.expand(batch) for q in Q], -1)
