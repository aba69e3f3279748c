"""Vectorised device models of a multi-machine system: synchronous machines and exciters.

Each model is a *group*: all devices of one type in a system, evaluated in one batched call
(the parameters are tensors over the group's devices, the states ``(..., n_devices)`` tensors),
ANDES's way of organising device models. A group is registered by the parameter class it
implements (:data:`MACHINE_GROUPS`, :data:`EXCITER_GROUPS`), so a new model is one class and
one registration; :class:`powersys.grid.GridModel` finds the group of each device there.

Machines (docs/network.md section 3) all present the same stator interface to the network: an
EMF ``(E_d, E_q)`` behind the 2x2 impedance ``[[R_a, -X_q''], [X_d'', R_a]]`` in the machine's
dq frame (``v_d = E_d + X_q'' I_q - R_a I_d``, ``v_q = E_q - X_d'' I_d - R_a I_q``), with the
q axis at the rotor angle ``δ`` in the network's common frame. Everything is per unit on the
machine's own base; the grid converts currents to the system base.

Exciters take the terminal-voltage magnitude, a stabilising input ``u`` (a PSS's output) and
the machine's field current ``X_ad I_fd`` and give the field voltage ``E_fd``.
"""

from __future__ import annotations

import math
from typing import ClassVar

import torch
from torch import Tensor

from .devices import DeviceGroup, limited_rate
from .system import EXST1, GENROU, SEXS, ClassicalMachine, OneAxisMachine, StaticExciter

__all__ = ["MachineGroup", "ClassicalGroup", "OneAxisGroup", "GENROUGroup", "ExciterGroup",
           "StaticExciterGroup", "SEXSGroup", "EXST1Group", "MACHINE_GROUPS", "EXCITER_GROUPS",
           "limited_rate", "quadratic_saturation"]


# --------------------------------------------------------------------------------- machines
class MachineGroup(DeviceGroup):
    """Common part of the machine models: the rotor and the stator interface.

    Subclasses give ``state_kinds`` (always starting with ``delta``, ``omega``), the stator's
    ``Xd_s``/``Xq_s`` (the reactances behind the EMF), :meth:`emf`, :meth:`init_electrical` and
    :meth:`electrical_rates`.
    """

    has_field: ClassVar[bool] = True
    #: whether :meth:`emf` can give a nonzero ``E_d`` (False: always zero, which the grid's
    #: stator equations then skip)
    d_axis_emf: ClassVar[bool] = True

    def __init__(self, names, params, *, dtype, device=None) -> None:
        super().__init__(names, params, dtype=dtype, device=device)
        #: ``1 / (2 H)`` per device, and whether any device has damping ``D != 0``
        self.inv_M = 1.0 / (2.0 * self.H)
        self.damped = bool((self.D != 0).any())

    @property
    def M(self) -> Tensor:
        """``2 H`` [s] per device."""
        return 2.0 * self.H

    def impedance(self) -> tuple[Tensor, Tensor, Tensor]:
        """``(R_a, X_d_s, X_q_s)`` of the stator, each (n,)."""
        return self.Ra, self.Xd_s, self.Xq_s

    def init(self, V: Tensor, current: Tensor) -> tuple[dict[str, Tensor], Tensor, Tensor]:
        """Equilibrium for the terminal voltage and output current (complex, machine base).

        Parameters
        ----------
        V, current : Tensor, complex, shape (..., n)
            Terminal voltage [pu] and the current the machine delivers [pu, machine base], in
            the network's common frame.

        Returns
        -------
        states : dict of Tensor, each (..., n)
            By state kind.
        E_fd : Tensor, shape (..., n)
            The field voltage that holds it (zeros for a classical machine).
        torque : Tensor, shape (..., n)
            The mechanical torque that holds it [pu].
        """
        Ra = self.Ra
        delta = self.rotor_angle(V, current)
        rot = torch.exp(-1j * delta)
        v, i = V * rot, current * rot  # q axis real, d axis along -imag: x_d = -Im, x_q = Re
        vd, vq, Id, Iq = -v.imag, v.real, -i.imag, i.real
        states, E_fd = self.init_electrical(vd, vq, Id, Iq)
        torque = vd * Id + vq * Iq + Ra * (Id * Id + Iq * Iq)
        states = {"delta": delta, "omega": torch.ones_like(delta), **states}
        return states, E_fd, torque

    def emf_q(self, s: dict[str, Tensor], E_fd: Tensor) -> Tensor:
        """``E_q`` of :meth:`emf` alone (for the models without a d-axis EMF)."""
        return self.emf(s, E_fd)[1]

    def Xq_ref(self) -> Tensor:  # noqa: N802
        """The reactance that locates the q axis at equilibrium (``X_q``; ``X'_d`` classical)."""
        return self.Xq

    def rotor_angle(self, V: Tensor, current: Tensor) -> Tensor:
        """The equilibrium rotor angle ``δ = arg(V + (R_a + j X_q) I)`` (``X_q`` of
        :meth:`Xq_ref`) for the terminal voltage and current (complex, (..., n)) -> (..., n)."""
        return torch.angle(V + (self.Ra + 1j * self.Xq_ref()) * current)

    def rotor_rates(self, s: dict[str, Tensor], torque_m: Tensor, torque_e: Tensor,
                    omega_b: float, omega_ref: Tensor | None = None) -> dict[str, Tensor]:
        """``dδ/dt = ω_b (ω - ω_ref)``, ``2H dω/dt = T_m - T_e - D (ω - 1)``.

        ``omega_ref`` (...) is the speed of the frame the angles are measured in (a reference
        machine's); None: the synchronous frame, ``ω_ref = 1``.
        """
        domega = s["omega"] - 1.0
        slip = domega if omega_ref is None else s["omega"] - omega_ref[..., None]
        net = torque_m - torque_e
        if self.damped:
            net = torch.addcmul(net, self.D, domega, value=-1.0)
        return {"delta": slip * omega_b, "omega": net * self.inv_M}


class ClassicalGroup(MachineGroup):
    """Constant EMF ``E'`` behind ``R_a + j X'_d``; the EMF is an operating-point constant."""

    param_class = ClassicalMachine
    #: the parameters that are the time constants of poles [s] (fastest_time_constant)
    time_constants = ()
    state_kinds = ("delta", "omega")
    has_field = False
    d_axis_emf = False

    @property
    def Xd_s(self) -> Tensor:  # noqa: N802
        return self.Xd_p

    @property
    def Xq_s(self) -> Tensor:  # noqa: N802
        return self.Xd_p

    def Xq_ref(self) -> Tensor:  # noqa: N802
        return self.Xd_p

    def init_electrical(self, vd, vq, Id, Iq):
        E_q = vq + self.Ra * Iq + self.Xd_p * Id
        return {}, E_q  # for a classical machine the "field" output is its constant EMF

    def emf(self, s: dict[str, Tensor], E_fd: Tensor) -> tuple[Tensor, Tensor]:
        """``(E_d, E_q) = (0, E')`` (``E_fd`` carries the constant ``E'``)."""
        return torch.zeros_like(E_fd), E_fd

    def emf_q(self, s: dict[str, Tensor], E_fd: Tensor) -> Tensor:
        return E_fd

    def electrical_rates(self, s, Id, Iq, E_fd):
        return {}


class OneAxisGroup(MachineGroup):
    """The one-axis model: ``T'_d0 dE'_q/dt = E_fd - E'_q - (X_d - X'_d) I_d``."""

    param_class = OneAxisMachine
    #: the parameters that are the time constants of poles [s] (fastest_time_constant)
    time_constants = ("Td0_p",)
    state_kinds = ("delta", "omega", "Eq_p")
    d_axis_emf = False

    @property
    def Xd_s(self) -> Tensor:  # noqa: N802
        return self.Xd_p

    @property
    def Xq_s(self) -> Tensor:  # noqa: N802
        return self.Xq

    def init_electrical(self, vd, vq, Id, Iq):
        Eq_p = vq + self.Ra * Iq + self.Xd_p * Id
        return {"Eq_p": Eq_p}, Eq_p + (self.Xd - self.Xd_p) * Id

    def __init__(self, names, params, *, dtype, device=None) -> None:
        super().__init__(names, params, dtype=dtype, device=device)
        self._dX = self.Xd - self.Xd_p  # X_d - X'_d
        self._inv_Td0 = 1.0 / self.Td0_p

    def emf(self, s, E_fd):
        return torch.zeros_like(s["Eq_p"]), s["Eq_p"]

    def emf_q(self, s, E_fd):
        return s["Eq_p"]

    def electrical_rates(self, s, Id, Iq, E_fd):
        """``dE'_q/dt`` with the field current ``X_ad I_fd = E'_q + (X_d - X'_d) I_d``."""
        xad_ifd = torch.addcmul(s["Eq_p"], self._dX, Id)
        return {"Eq_p": (E_fd - xad_ifd) * self._inv_Td0}


#: ANDES's GENROU saturation curve points ``ExcQuadSat(E1, S10, E2, S12)``: S(1.0), S(1.2)
_SAT_E1, _SAT_E2 = 1.0, 1.2


def quadratic_saturation(S10: float, S12: float) -> tuple[float, float]:
    """``(SAT_A, SAT_B)`` of the quadratic saturation curve through ``S(1.0) = S10`` and
    ``S(1.2) = S12``, as ANDES's ``ExcQuadSat(1.0, S10, 1.2, S12)`` computes them
    (andes/models/exciter/saturation.py, ``ExcQuadSat.define``).

    The curve is ``S(ψ) = SAT_B (ψ - SAT_A)^2 / ψ`` for ``ψ >= SAT_A`` (0 below), so
    ``SAT_B (1 - SAT_A)^2 = S10`` and ``SAT_B (1.2 - SAT_A)^2 = 1.2 S12``. With ``E1 = 1``,
    ``E2 = 1.2``::

        a = sqrt(S10 E1 / (S12 E2)),  SAT_A = E2 - (E1 - E2)/(a - 1),
        SAT_B = S12 E2 (a - 1)^2 / (E1 - E2)^2   (0 where a = 0).

    ANDES's correction for ``S12 = 0`` (``E2`` and ``S12`` raised by 2) is kept, so ``(0, 0)``
    gives ANDES's ``(1.0, 0.0)``: no saturation.

    Parameters
    ----------
    S10, S12 : float
        The saturation factors at 1.0 and 1.2 pu air-gap flux.

    Returns
    -------
    SAT_A, SAT_B : float

    Examples
    --------
    >>> A, B = quadratic_saturation(0.1, 0.4)
    >>> round(B * (1.0 - A) ** 2, 12), round(B * (1.2 - A) ** 2 / 1.2, 12)
    (0.1, 0.4)
    """
    z = 1.0 if S12 != 0.0 else 0.0  # ANDES's zSE2 flag
    E1, E2 = _SAT_E1, _SAT_E2 + 2.0 * (1.0 - z)
    SE1, SE2 = S10, S12 + 2.0 * (1.0 - z)
    a = math.sqrt(SE1 * E1 / (SE2 * E2)) if SE2 != 0.0 else 0.0
    A = E2 - (E1 - E2) / (a - 1.0)
    B = SE2 * E2 * (a - 1.0) ** 2 / (E1 - E2) ** 2 if a != 0.0 else 0.0
    return A, B


class GENROUGroup(MachineGroup):
    """GENROU (PSS/E, ANDES), ``X''_d = X''_q``, with ANDES's quadratic saturation
    (docs/network.md §3; andes/models/synchronous/genrou.py, ``GENROUModel``).

    States ``E'_q, E'_d, ψ_kd, ψ_kq`` (ANDES's ``e1q, e1d, e2d, e2q``), with
    ``ψ''_d = γ_d1 E'_q + (1 - γ_d1) ψ_kd`` and ``ψ''_q = γ_q1 E'_d + (1 - γ_q1) ψ_kq`` behind
    ``X''``:

    * ``T'_d0 dE'_q/dt = E_fd - X_ad I_fd``, ``X_ad I_fd = E'_q + (X_d - X'_d)(γ_d1 I_d -
      γ_d2 ψ_kd + γ_d2 E'_q) + S_e ψ''_d``;
    * ``T'_q0 dE'_d/dt = -X_aq I_1q``, ``X_aq I_1q = E'_d + (X_q - X'_q)(γ_q2 E'_d - γ_q2 ψ_kq
      - γ_q1 I_q) + S_e ψ''_q γ_qd``;
    * ``T''_d0 dψ_kd/dt = E'_q - ψ_kd - (X'_d - X_l) I_d``;
    * ``T''_q0 dψ_kq/dt = E'_d - ψ_kq + (X'_q - X_l) I_q``;

    with ``γ_d1 = (X''_d - X_l)/(X'_d - X_l)``, ``γ_d2 = (X'_d - X''_d)/(X'_d - X_l)^2``,
    likewise for q, and ``γ_qd = (X_q - X_l)/(X_d - X_l)``. The stator EMF is
    ``(E_d, E_q) = (ψ''_q, ψ''_d)``.

    Saturation (``GENROU.saturation = (S10, S12)``; genrou.py lines 63-75, 101-104, 154-187):
    ``S_e = SAT_B (ψ'' - SAT_A)^2 / ψ''`` for ``ψ'' >= SAT_A``, else 0, on the air-gap flux
    magnitude ``ψ'' = |ψ''_d + j ψ''_q|``, with ``(SAT_A, SAT_B)`` from
    :func:`quadratic_saturation`. ``None`` and ``(0, 0)`` switch it off; such devices follow
    the unsaturated equations bit for bit, also in a group with saturated ones.

    Initialisation with saturation (genrou.py lines 81-151): ``ψ''_0 = V + (R_a + j X''_d) I``,
    ``S_e0 = S_e(|ψ''_0|)``; the rotor angle is
    ``δ = arg(ψ''_0 (1 + S_e0 γ_qd) + j (X_q - X''_q) I)``, ANDES's
    ``δ_0 = atan(b cos θ / (b sin θ - a)) + arg ψ''_0`` (``a = |ψ''_0| (1 + S_e0 γ_qd)``,
    ``b = |I| (X''_q - X_q)``, ``θ = arg ψ''_0 - arg I``) on its principal branch; then
    ``E_fd = (1 + S_e0) ψ''_d0 + (X_d - X''_d) I_d``, ``E'_q = E_fd - (X_d - X'_d) I_d -
    S_e0 ψ''_d0``, ``E'_d = (X_q - X'_q) I_q - S_e0 γ_qd ψ''_q0``, ``ψ_kd = E_fd - (X_d - X_l)
    I_d - S_e0 ψ''_d0``, ``ψ_kq = (X_q - X_l) I_q - S_e0 γ_qd ψ''_q0``. Without saturation
    these are the unsaturated initial values (``δ = arg(V + (R_a + j X_q) I)``).
    """

    param_class = GENROU
    #: the parameters that are the time constants of poles [s] (fastest_time_constant)
    time_constants = ("Td0_p", "Tq0_p", "Td0_pp", "Tq0_pp")
    state_kinds = ("delta", "omega", "Eq_p", "Ed_p", "psi_kd", "psi_kq")

    def __init__(self, names, params, *, dtype, device=None) -> None:
        super().__init__(names, params, dtype=dtype, device=device)
        self.gd1 = (self.Xd_pp - self.Xl) / (self.Xd_p - self.Xl)
        self.gq1 = (self.Xq_pp - self.Xl) / (self.Xq_p - self.Xl)
        self.gd2 = (self.Xd_p - self.Xd_pp) / (self.Xd_p - self.Xl) ** 2
        self.gq2 = (self.Xq_p - self.Xq_pp) / (self.Xq_p - self.Xl) ** 2
        self.gqd = (self.Xq - self.Xl) / (self.Xd - self.Xl)
        sat = [quadratic_saturation(*(p.saturation or (0.0, 0.0))) for p in params]
        #: ``SAT_A``, ``SAT_B`` of each device (ANDES's ``(1, 0)`` without saturation), (n,)
        self.SAT_A = torch.tensor([a for a, _ in sat], dtype=dtype, device=device)
        self.SAT_B = torch.tensor([b for _, b in sat], dtype=dtype, device=device)
        #: which devices saturate, (n,) bool
        self.saturated_mask = self.SAT_B > 0
        #: whether any device of the group saturates (else the unsaturated code path alone)
        self.saturated = bool(self.saturated_mask.any())

    @property
    def Xd_s(self) -> Tensor:  # noqa: N802
        return self.Xd_pp

    @property
    def Xq_s(self) -> Tensor:  # noqa: N802
        return self.Xq_pp

    def saturation_factor(self, psi: Tensor) -> Tensor:
        """``S_e(ψ'') = SAT_B (ψ'' - SAT_A)^2 / ψ''`` where ``ψ'' >= SAT_A`` (and the device
        saturates), else 0.

        Parameters
        ----------
        psi : Tensor, shape (..., n)
            Air-gap flux magnitude ``|ψ''|`` [pu].

        Returns
        -------
        Tensor, shape (..., n)
        """
        on = (psi >= self.SAT_A) & self.saturated_mask
        den = torch.where(on, psi, torch.ones_like(psi))
        return torch.where(on, self.SAT_B * (psi - self.SAT_A) ** 2 / den, torch.zeros_like(psi))

    def rotor_angle(self, V: Tensor, current: Tensor) -> Tensor:
        """``arg(V + (R_a + j X_q) I)``; for a saturated device ANDES's
        ``arg(ψ''_0 (1 + S_e0 γ_qd) + j (X_q - X''_q) I)`` (class docstring)."""
        delta = super().rotor_angle(V, current)
        if not self.saturated:
            return delta
        psi = V + (self.Ra + 1j * self.Xd_pp) * current  # ANDES's psi20
        se0 = self.saturation_factor(psi.abs())
        e = psi * (1.0 + se0 * self.gqd) + 1j * (self.Xq - self.Xq_pp) * current
        return torch.where(self.saturated_mask, torch.angle(e), delta)

    def init_electrical(self, vd, vq, Id, Iq):
        psi_d = vq + self.Ra * Iq + self.Xd_pp * Id  # ψ''_d
        E_fd = psi_d + (self.Xd - self.Xd_pp) * Id
        states = {"Eq_p": psi_d + (self.Xd_p - self.Xd_pp) * Id,
                  "Ed_p": (self.Xq - self.Xq_p) * Iq,
                  "psi_kd": psi_d + (self.Xl - self.Xd_pp) * Id,
                  "psi_kq": (self.Xq - self.Xl) * Iq}
        if not self.saturated:
            return states, E_fd
        # ANDES's psi2d0, psi2q0 (from v_q = ψ''_d - X''_d I_d - R_a I_q, v_d = ψ''_q + X''_q I_q
        # - R_a I_d), Se0, vf0, e1q0, e1d0, e2d0, e2q0 (genrou.py lines 101, 135-151)
        psi_q = vd + self.Ra * Id - self.Xq_pp * Iq
        se0 = self.saturation_factor(torch.sqrt(psi_d * psi_d + psi_q * psi_q))
        vf0 = (se0 + 1.0) * psi_d + (self.Xd - self.Xd_pp) * Id
        sat = {"Eq_p": Id * (self.Xd_p - self.Xd) - se0 * psi_d + vf0,
               "Ed_p": Iq * (self.Xq - self.Xq_p) - se0 * self.gqd * psi_q,
               "psi_kd": Id * (self.Xl - self.Xd) - se0 * psi_d + vf0,
               "psi_kq": Iq * (self.Xq - self.Xl) - se0 * self.gqd * psi_q}
        m = self.saturated_mask
        states = {k: torch.where(m, sat[k], v) for k, v in states.items()}
        return states, torch.where(m, vf0, E_fd)

    def emf(self, s, E_fd):
        psi_d = self.gd1 * s["Eq_p"] + (1.0 - self.gd1) * s["psi_kd"]
        psi_q = self.gq1 * s["Ed_p"] + (1.0 - self.gq1) * s["psi_kq"]
        return psi_q, psi_d

    def field_currents(self, s: dict[str, Tensor], Id: Tensor, Iq: Tensor
                       ) -> tuple[Tensor, Tensor]:
        """``(X_ad I_fd, X_aq I_1q)`` (..., n) at the states and stator currents (class
        docstring; ANDES's ``XadIfd`` and ``XaqI1q``, saturation included)."""
        e1q, e1d, e2d, e2q = s["Eq_p"], s["Ed_p"], s["psi_kd"], s["psi_kq"]
        xad_ifd = e1q + (self.Xd - self.Xd_p) * (self.gd1 * Id - self.gd2 * e2d + self.gd2 * e1q)
        xaq_i1q = e1d + (self.Xq - self.Xq_p) * (self.gq2 * e1d - self.gq2 * e2q - self.gq1 * Iq)
        if self.saturated:
            psi_q, psi_d = self.emf(s, None)
            se = self.saturation_factor(torch.sqrt(psi_d * psi_d + psi_q * psi_q))
            xad_ifd = xad_ifd + se * psi_d
            xaq_i1q = xaq_i1q + se * psi_q * self.gqd
        return xad_ifd, xaq_i1q

    def electrical_rates(self, s, Id, Iq, E_fd):
        e1q, e1d, e2d, e2q = s["Eq_p"], s["Ed_p"], s["psi_kd"], s["psi_kq"]
        xad_ifd, xaq_i1q = self.field_currents(s, Id, Iq)
        rates = {"Eq_p": (E_fd - xad_ifd) / self.Td0_p,
                 "Ed_p": -xaq_i1q / self.Tq0_p,
                 "psi_kd": (e1q - e2d - (self.Xd_p - self.Xl) * Id) / self.Td0_pp,
                 "psi_kq": (e1d - e2q + (self.Xq_p - self.Xl) * Iq) / self.Tq0_pp}
        return rates


#: machine parameter class -> its group
MACHINE_GROUPS: dict[type, type[MachineGroup]] = {
    ClassicalMachine: ClassicalGroup, OneAxisMachine: OneAxisGroup, GENROU: GENROUGroup}


# --------------------------------------------------------------------------------- exciters
class ExciterGroup(DeviceGroup):
    """Common part of the exciter models: :meth:`init`, :meth:`output` and :meth:`rates`."""

    def init(self, Vt: Tensor, E_fd: Tensor) -> tuple[dict[str, Tensor], Tensor]:
        """States and the voltage reference for the equilibrium ``(V_t, E_fd)``, each (..., n)."""
        raise NotImplementedError

    def output(self, s: dict[str, Tensor]) -> Tensor:
        """The field voltage ``E_fd`` (..., n) at the states (a function of the states only)."""
        raise NotImplementedError

    def rates(self, s: dict[str, Tensor], Vt: Tensor, Vref: Tensor,
              u: Tensor | None) -> dict[str, Tensor]:
        """State rates, each (..., n), for the terminal voltage ``V_t`` and the stabilising
        input ``u`` (None: none)."""
        raise NotImplementedError


class StaticExciterGroup(ExciterGroup):
    """``T_A dE_fd/dt = K_A (V_ref - V_t + u) - E_fd``, non-windup limits on ``E_fd``."""

    param_class = StaticExciter
    bounds = {"Efd": ("Efd_min", "Efd_max")}
    #: the parameters that are the time constants of poles [s] (fastest_time_constant)
    time_constants = ("TA",)
    state_kinds = ("Efd",)

    def init(self, Vt, E_fd):
        return {"Efd": E_fd}, Vt + E_fd / self.KA

    def output(self, s):
        return torch.minimum(torch.maximum(s["Efd"], self.Efd_min), self.Efd_max)

    def rates(self, s, Vt, Vref, u):
        err = Vref - Vt if u is None else Vref - Vt + u
        rate = (self.KA * err - s["Efd"]) / self.TA
        return {"Efd": limited_rate(s["Efd"], rate, self.Efd_min, self.Efd_max)}


def _lead_lag(u: Tensor, x: Tensor, T1: Tensor, T2: Tensor) -> tuple[Tensor, Tensor]:
    """``(1 + s T1)/(1 + s T2)``: ``T2 dx/dt = u - x``, ``y = T1/T2 (u - x) + x``."""
    return (u - x) / T2, T1 / T2 * (u - x) + x


class SEXSGroup(ExciterGroup):
    """SEXS: lead-lag ``(1 + s T_A)/(1 + s T_B)`` (``T_A = TA_TB T_B``) of ``V_ref - V_t + u``,
    then ``K/(1 + s T_E)`` with non-windup limits ``[E_min, E_max]`` (ANDES's SEXS)."""

    param_class = SEXS
    bounds = {"Efd": ("E_min", "E_max")}
    #: the parameters that are the time constants of poles [s] (fastest_time_constant)
    time_constants = ("TB", "TE")
    state_kinds = ("x_ll", "Efd")

    def init(self, Vt, E_fd):
        y_ll = E_fd / self.K
        return {"x_ll": y_ll, "Efd": E_fd}, Vt + y_ll

    def output(self, s):
        return torch.minimum(torch.maximum(s["Efd"], self.E_min), self.E_max)

    def rates(self, s, Vt, Vref, u):
        err = Vref - Vt if u is None else Vref - Vt + u
        dx, y_ll = _lead_lag(err, s["x_ll"], self.TA_TB * self.TB, self.TB)
        rate = (self.K * y_ll - s["Efd"]) / self.TE
        return {"x_ll": dx, "Efd": limited_rate(s["Efd"], rate, self.E_min, self.E_max)}


class EXST1Group(ExciterGroup):
    """EXST1 / IEEE ST1A as ANDES implements it (states ``v_m`` transducer, ``x_ll`` lead-lag,
    ``v_r`` regulator, ``x_f`` rate feedback): ``T_R dv_m/dt = V_t - v_m``; ``v_i = V_ref - v_m
    - y_f + u`` clipped to ``[VI_min, VI_max]``; lead-lag ``(1 + s T_C)/(1 + s T_B)``;
    ``T_A dv_r/dt = K_A y_ll - v_r``; ``E_fd = v_r`` clipped to ``[VR_min - K_C X_ad I_fd,
    VR_max - K_C X_ad I_fd]`` (a windup limit, as in ANDES); ``y_f = K_F/T_F (v_r - x_f)``,
    ``T_F dx_f/dt = v_r - x_f``. The field-current term needs ``K_C = 0`` for now."""

    param_class = EXST1
    #: the parameters that are the time constants of poles [s] (fastest_time_constant)
    time_constants = ("TR", "TA", "TB", "TF")
    state_kinds = ("v_m", "x_ll", "v_r", "x_f")

    def __init__(self, names, params, *, dtype, device=None) -> None:
        if any(p.KC != 0.0 for p in params):
            raise NotImplementedError(
                "EXST1 with K_C != 0 (the field-current reduction of the ceiling) is not "
                "implemented yet: devices "
                f"{[n for n, p in zip(names, params, strict=True) if p.KC]}")
        super().__init__(names, params, dtype=dtype, device=device)

    def init(self, Vt, E_fd):
        y_ll = E_fd / self.KA
        states = {"v_m": Vt, "x_ll": y_ll, "v_r": E_fd, "x_f": E_fd}
        return states, Vt + y_ll

    def output(self, s):
        return torch.minimum(torch.maximum(s["v_r"], self.VR_min), self.VR_max)

    def rates(self, s, Vt, Vref, u):
        y_f = self.KF / self.TF * (s["v_r"] - s["x_f"])
        vi = Vref - s["v_m"] - y_f if u is None else Vref - s["v_m"] - y_f + u
        vi = torch.minimum(torch.maximum(vi, self.VI_min), self.VI_max)
        dx_ll, y_ll = _lead_lag(vi, s["x_ll"], self.TC, self.TB)
        return {"v_m": (Vt - s["v_m"]) / self.TR, "x_ll": dx_ll,
                "v_r": (self.KA * y_ll - s["v_r"]) / self.TA,
                "x_f": (s["v_r"] - s["x_f"]) / self.TF}


#: exciter parameter class -> its group
EXCITER_GROUPS: dict[type, type[ExciterGroup]] = {
    StaticExciter: StaticExciterGroup, SEXS: SEXSGroup, EXST1: EXST1Group}
