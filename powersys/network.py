"""Algebraic network equations of the SMIB system, in the machine's dq frame.

Topology (``shared/design/model.md`` section 1)::

    terminal t --jXT-- bus m --j(XL - X_TCSC)-- infinite bus Vb∠0
                          |
               wind farm injection + shunt capacitor + fault shunt

Phasors are written in the machine's dq frame as ``(d, q)`` pairs that behave like complex numbers
``d + j q`` (Sauer & Pai 1998, §7.1): the infinite bus is ``(Vb sin δ, Vb cos δ)`` and the
stator equations of the one-axis model with ``Ra = 0`` are ``V_td = X_q I_q``,
``V_tq = E'q - X'd I_d``.

Without injections at bus m the solution is closed form. With the farm (a constant-power source
that becomes a constant admittance below ``V_LOW``, bounding its current during faults),
a fault shunt or a shunt capacitor, the network beyond the terminal is a Thevenin source
``v_th = Vb + j X_line I_inj(V_m)`` behind ``j (XT + X_line)`` and ``V_m`` is found by Newton
iterations on the 2x2 residual ``V_m - T(V_m) = 0`` (hand-written Jacobian, batched,
differentiable and free of data-dependent Python branches, so ``torch.compile`` can fuse it).
"""

from __future__ import annotations

from typing import NamedTuple

import torch
from torch import Tensor

__all__ = ["V_LOW", "NetworkSolution", "closed_form", "solve"]

#: Below this bus-m voltage [pu] the farm's injection turns from constant power into a constant
#: admittance (its power falls with V^2), as load-flow programs convert loads at low voltage
#: (PSS/E's PQBRAK); it keeps the fault solution smooth and bounds the current during a fault.
V_LOW = 0.7
_EPS = 1e-12


class NetworkSolution(NamedTuple):
    """Currents and voltages of one network solution; every field has the batch shape ``(...)``."""

    Id: Tensor  #: d-axis stator current [pu]
    Iq: Tensor  #: q-axis stator current [pu]
    Vtd: Tensor  #: d-axis terminal voltage [pu]
    Vtq: Tensor  #: q-axis terminal voltage [pu]
    Vmd: Tensor  #: d-axis voltage of bus m [pu]
    Vmq: Tensor  #: q-axis voltage of bus m [pu]
    residual: Tensor  #: |V_m - T(V_m)| after the last iteration (0 for the closed form) [pu]

    @property
    def Vt(self) -> Tensor:
        """Terminal-voltage magnitude [pu]."""
        return torch.sqrt(self.Vtd**2 + self.Vtq**2)

    @property
    def Vm(self) -> Tensor:
        """Bus-m voltage magnitude [pu]."""
        return torch.sqrt(self.Vmd**2 + self.Vmq**2)

    def electrical_power(self) -> Tensor:
        """Generator electrical power ``P_e = V_td I_d + V_tq I_q`` [pu]."""
        return self.Vtd * self.Id + self.Vtq * self.Iq


def closed_form(
    delta: Tensor, Eq_p: Tensor, X_tcsc: Tensor, *, Xq: float, Xd_p: float, XT: float, XL: float,
    Vb: Tensor | float,
) -> NetworkSolution:
    """Closed-form network solution without any injection at bus m.

    Parameters
    ----------
    delta, Eq_p, X_tcsc : Tensor, shape (...)
        Rotor angle [rad], q-axis transient EMF [pu], TCSC reactance [pu] (capacitive > 0).
    Xq, Xd_p, XT, XL : float
        Machine and network reactances [pu].
    Vb : Tensor or float, broadcastable to (...)
        Infinite-bus voltage [pu].

    Returns
    -------
    NetworkSolution
        ``I_d = (E'q - Vb cos δ)/X'_dΣ``, ``I_q = Vb sin δ / X_qΣ`` with ``X_eff = XT + XL - X``.
    """
    X_eff = XT + XL - X_tcsc
    vbd, vbq = Vb * torch.sin(delta), Vb * torch.cos(delta)
    Id = (Eq_p - vbq) / (Xd_p + X_eff)
    Iq = vbd / (Xq + X_eff)
    Vtd, Vtq = Xq * Iq, Eq_p - Xd_p * Id
    Vmd, Vmq = Vtd + XT * Iq, Vtq - XT * Id
    return NetworkSolution(Id, Iq, Vtd, Vtq, Vmd, Vmq, torch.zeros_like(Id))


def _injection(vd: Tensor, vq: Tensor, P: Tensor, Q: Tensor, b: Tensor):
    """Current injected into bus m and its 2x2 Jacobian w.r.t. (V_md, V_mq).

    ``I = (P - jQ) V / max(|V|, V_LOW)^2 + j b V``: constant power above ``V_LOW``, constant
    admittance below it (continuous at ``V_LOW``), plus a shunt of susceptance ``-b`` (``b > 0``
    injects, i.e. a fault reactance gives ``b = 1/X_f`` and a capacitor ``b = -B``).
    """
    mag2 = vd * vd + vq * vq + _EPS
    low = mag2 < V_LOW * V_LOW
    denom = torch.where(low, torch.full_like(mag2, V_LOW * V_LOW), mag2)
    ud, uq = vd / denom, vq / denom
    # d(u)/d(V): constant power (I - 2 V V^T / |V|^2) / |V|^2 ; constant admittance I / V_LOW^2
    s = torch.where(low, torch.zeros_like(mag2), 2.0 / mag2)
    j_dd = (1.0 - s * vd * vd) / denom
    j_dq = -s * vd * vq / denom
    j_qq = (1.0 - s * vq * vq) / denom
    # (P - jQ)(ud + j uq) = (P ud + Q uq) + j (P uq - Q ud);  j b (vd + j vq) = -b vq + j b vd
    Id = P * ud + Q * uq - b * vq
    Iq = P * uq - Q * ud + b * vd
    g_dd = P * j_dd + Q * j_dq
    g_dq = P * j_dq + Q * j_qq - b
    g_qd = P * j_dq - Q * j_dd + b
    g_qq = P * j_qq - Q * j_dq
    return Id, Iq, g_dd, g_dq, g_qd, g_qq


def solve(
    delta: Tensor, Eq_p: Tensor, X_tcsc: Tensor, P_inj: Tensor, Q_inj: Tensor, b_inj: Tensor, *,
    Xq: float, Xd_p: float, XT: float, XL: float, Vb: Tensor | float,
    Vm_guess: tuple[Tensor, Tensor] | None = None, iterations: int = 4,
) -> NetworkSolution:
    """Network solution with injections at bus m, by batched Newton iterations on ``V_m``.

    Parameters
    ----------
    delta, Eq_p, X_tcsc : Tensor, shape (...)
        Rotor angle [rad], q-axis transient EMF [pu], TCSC reactance [pu].
    P_inj, Q_inj : Tensor, broadcastable to (...)
        Active / reactive power injected at bus m by the farm [pu on the system base].
    b_inj : Tensor, broadcastable to (...)
        Net injecting susceptance at bus m [pu]: ``1/X_fault`` while a fault is on, minus the shunt
        capacitor's ``B``.
    Xq, Xd_p, XT, XL, Vb
        As in :func:`closed_form`.
    Vm_guess : (Tensor, Tensor), optional
        Warm start ``(V_md, V_mq)`` (e.g. the last time step's solution); by default the
        closed-form solution without injection.
    iterations : int
        Newton iterations (quadratic convergence: 1-2 suffice from a warm start, 4 from cold).

    Returns
    -------
    NetworkSolution
        With ``residual`` the norm of the fixed-point residual at the start of the last Newton
        step (a conservative convergence measure: the error after that step is of its square).
        Without injections it equals :func:`closed_form` exactly.
    """
    X_line = XL - X_tcsc
    X_th = XT + X_line
    vbd, vbq = Vb * torch.sin(delta), Vb * torch.cos(delta)
    XdS, XqS = Xd_p + X_th, Xq + X_th
    a_d, a_q = (Xq + XT) / XqS, (Xd_p + XT) / XdS
    # V_m = c + diag(a_d, a_q) * X_line * j * I_inj(V_m)
    c_d = (Xq + XT) * vbd / XqS
    c_q = Eq_p - (Xd_p + XT) * (Eq_p - vbq) / XdS
    vd, vq = (c_d, c_q) if Vm_guess is None else Vm_guess
    for _ in range(iterations):
        Id_i, Iq_i, g_dd, g_dq, g_qd, g_qq = _injection(vd, vq, P_inj, Q_inj, b_inj)
        # residual r = V - T(V); j*I = (-Iq, Id)
        r_d = vd - c_d + a_d * X_line * Iq_i
        r_q = vq - c_q - a_q * X_line * Id_i
        # Jacobian of r: I - L G with L = [[0, -a_d X], [a_q X, 0]]
        J_dd = 1.0 + a_d * X_line * g_qd
        J_dq = a_d * X_line * g_qq
        J_qd = -a_q * X_line * g_dd
        J_qq = 1.0 - a_q * X_line * g_dq
        det = J_dd * J_qq - J_dq * J_qd
        step_d = (J_qq * r_d - J_dq * r_q) / det
        step_q = (-J_qd * r_d + J_dd * r_q) / det
        vd, vq = vd - step_d, vq - step_q
        # the injection at the updated voltage, to first order (exact up to O(step^2))
        Id_i = Id_i - g_dd * step_d - g_dq * step_q
        Iq_i = Iq_i - g_qd * step_d - g_qq * step_q
    if iterations == 0:
        Id_i, Iq_i, *_ = _injection(vd, vq, P_inj, Q_inj, b_inj)
        r_d = vd - c_d + a_d * X_line * Iq_i
        r_q = vq - c_q - a_q * X_line * Id_i
    # |r| before the last Newton update bounds the error after it (quadratic convergence)
    residual = torch.sqrt(r_d * r_d + r_q * r_q)
    vthd = vbd - X_line * Iq_i
    vthq = vbq + X_line * Id_i
    Id = (Eq_p - vthq) / XdS
    Iq = vthd / XqS
    Vtd, Vtq = Xq * Iq, Eq_p - Xd_p * Id
    return NetworkSolution(Id, Iq, Vtd, Vtq, Vtd + XT * Iq, Vtq - XT * Id, residual)
