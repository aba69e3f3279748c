"""Aggregated fixed-speed squirrel-cage induction-generator (SCIG) farm at bus m.

The alternative farm model of docs/model.md section 4c, selected by
``StudyCase(wind=SCIGFarm())``. First-order slip model on the steady-state equivalent circuit
(rotor-flux transients neglected), motor convention, slip ``s < 0`` when generating; per unit on
the farm rating (the plant scales the bus-m admittance by ``SCIGFarm.S_rated``). Three states,
``x_w = (slip, beta, z_pitch)`` (:data:`STATE_NAMES`)::

    Y_r   = 1 / (R_r/s + j X_r) = s (R_r - j s X_r) / (R_r² + s² X_r²)     rotor branch
    Z(s)  = R_s + j X_s + 1 / (1/(j X_m) + Y_r)                         stator input impedance
    I_s   = V_m / Z(s)          (drawn, motor convention)
    T_e   = |I_r|² R_r / s = |V_ag|² Re(Y_r),   V_ag = I_s / (1/(j X_m) + Y_r)   (< 0 generating)
    P_e   = -Re(V_m conj(I_s)) = -|V_m|² Re Z / |Z|²        electrical power generated
    2 H_w dω_r/dt = T_m + T_e,  ω_r = 1 - s,  so  ds/dt = -(T_m + T_e) / (2 H_w)
    T_m   = P_aero / ω_r,  P_aero = k_p Cp(λ, β) v³,  λ = λ_opt (v_design / v) ω_r
    e = P_e - P_rated,  β_cmd = clamp(K_p e + z, 0, β_max),
    dz/dt = K_i e + (β_cmd - K_p e - z) / T_aw,  dβ/dt = clamp((β_cmd - β) / T_pitch, ±rate)

The farm injects ``y V_m`` into bus m with ``y = S (-1/Z(s) - j B_cap)`` (the generator and its
shunt capacitor); outside ``[v_cut_in, v_cut_out]`` it is disconnected (``y = 0``, states
frozen). The circuit is written with the rotor admittance so that ``s = 0`` is regular, and the
rotor speed in ``T_m = P_aero / ω_r`` is bounded to [0.5, 1.5] pu (a guard for diverging runs,
inactive for any sane slip; a slip beyond ``SCIGFarm.slip_limit`` is flagged by the simulator).

Loss of stability of the farm: at high wind (or in a deep voltage dip, since the pull-out torque
falls with ``V_m²``) the aerodynamic torque can exceed the pull-out torque (:func:`pullout`);
the slip then passes the pull-out slip ``-s_max``, the machine overspeeds and draws more and more
reactive power, and the bus voltage collapses. The simulator reports which state left its limit
first (``SimulationResult.first_violation``), and :class:`SCIGTrip` is the optional protection
that disconnects the farm instead (``simulate(..., farm_trip=SCIGTrip())``).

References
----------
P. Kundur, *Power System Stability and Control*, McGraw-Hill 1994, §3.1 (induction-machine
equivalent circuit) and §7.2; O. Anaya-Lara et al., *Wind Energy Generation: Modelling and
Control*, Wiley 2009, ch. 3 (fixed-speed induction generators); J. G. Slootweg et al., IEEE
Trans. Power Systems 18(1), 2003 (the Cp curve and the pitch control); P. C. Krause,
*Analysis of Electric Machinery*, 1986 (the Thevenin form of the torque-slip curve).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import torch
from torch import Tensor

from powersys.params import SCIGFarm, real_in_range
from powersys.wind import CP_MODELS, SpeedTerms, _as_tensors, cp_optimum

__all__ = [
    "STATE_NAMES",
    "N_STATES",
    "power_constant",
    "speed_terms",
    "aero_power",
    "circuit",
    "torque",
    "thevenin",
    "pullout",
    "admittance",
    "rates",
    "equilibrium",
    "SCIGTrip",
]

logger = logging.getLogger(__name__)

#: Names of the SCIG farm's states, in the order of the last axis of ``x_w``.
STATE_NAMES: tuple[str, str, str] = ("slip", "beta", "z_pitch")
#: Number of SCIG farm states.
N_STATES: int = len(STATE_NAMES)


def _check_farm(farm: Any) -> SCIGFarm:
    if not isinstance(farm, SCIGFarm):
        raise TypeError(f"farm must be a powersys.params.SCIGFarm, got {type(farm).__name__}")
    return farm


def power_constant(farm: SCIGFarm) -> float:
    """``k_p`` of ``P_aero = k_p Cp(λ, β) v³`` such that ``P_aero = 1`` at ``v_rated``,
    ``ω_r = 1``, ``β = 0`` [pu / (m/s)³].

    Raises
    ------
    ValueError
        Where ``Cp`` is 0 at that point (``v_design`` far above ``v_rated``): no constant
        makes the farm reach its rating.
    """
    _check_farm(farm)
    _, lam_opt = cp_optimum(farm.cp_model)
    lam = torch.tensor(lam_opt * farm.v_design / farm.v_rated, dtype=torch.float64)
    cp = float(CP_MODELS[farm.cp_model][0](lam, torch.zeros_like(lam)).clamp(min=0.0))
    if cp <= 0.0:
        raise ValueError(
            f"SCIGFarm.v_design = {farm.v_design!r} m/s cannot work with v_rated = "
            f"{farm.v_rated!r} m/s: at rated wind the tip-speed ratio lam_opt v_design / v_rated "
            f"= {float(lam):.3g} gives Cp = 0 ({farm.cp_model} curve), so no power constant "
            "makes the farm reach its rating; choose v_design within [v_cut_in, v_rated]")
    return 1.0 / (cp * farm.v_rated**3)


def speed_terms(farm: SCIGFarm, v: Tensor, *, assume_on: bool = False) -> SpeedTerms:
    """:class:`powersys.wind.SpeedTerms` of the SCIG farm for wind speeds ``v`` (...) [m/s].

    ``lam_per_omega = λ_opt v_design / v`` and ``power_scale = k_p v³`` (0 where off, where
    ``v`` is replaced by ``v_design`` so that ``v = 0`` gives no NaN); ``assume_on`` as in
    :func:`powersys.wind.speed_terms`.
    """
    _, lam_opt = cp_optimum(farm.cp_model)
    active = (v >= farm.v_cut_in) & (v <= farm.v_cut_out)
    v_safe = torch.where(active, v, torch.full_like(v, farm.v_design))
    on = active.to(v.dtype)
    power_scale = v_safe**3 * (on * power_constant(farm))
    return SpeedTerms(None if assume_on else on, (lam_opt * farm.v_design) / v_safe, power_scale)


def _aero(farm: SCIGFarm, omega_r: Tensor, beta: Tensor, terms: SpeedTerms) -> Tensor:
    cp = CP_MODELS[farm.cp_model][0](terms.lam_per_omega * omega_r, beta.clamp(min=0.0))
    return terms.power_scale * cp.clamp(min=0.0)


def aero_power(farm: SCIGFarm, omega_r: Tensor | float, beta: Tensor | float,
               v: Tensor | float) -> Tensor:
    """Aerodynamic power [pu of the farm rating] at rotor speed ``omega_r``, pitch ``beta`` [deg]
    and wind ``v`` [m/s] (broadcast together); 0 outside ``[v_cut_in, v_cut_out]``."""
    _check_farm(farm)
    omega_r, beta, v = _as_tensors(omega_r, beta, v)
    p = _aero(farm, omega_r, beta, speed_terms(farm, v))
    return p.expand(torch.broadcast_shapes(omega_r.shape, beta.shape, v.shape))


def circuit(farm: SCIGFarm, slip: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """Equivalent-circuit factors at slip ``s`` (...).

    Returns
    -------
    (Z_re, Z_im, k_t) : tuple of Tensor, each (...)
        The stator input impedance ``Z(s) = Z_re + j Z_im`` [pu] and the torque factor
        ``k_t = Re(Y_r) / |1/(j X_m) + Y_r|²`` with which ``T_e = |I_s|² k_t``.
    """
    d = torch.addcmul(torch.full_like(slip, farm.R_r**2), slip, slip, value=farm.X_r**2)
    inv_d = d.reciprocal()
    yr_re = slip * (farm.R_r * inv_d)
    ys_im = slip * slip * (-farm.X_r) * inv_d - 1.0 / farm.X_m  # Im(Y_m + Y_r)
    inv_ys2 = torch.addcmul(yr_re * yr_re, ys_im, ys_im).reciprocal()
    z_re = torch.add(yr_re * inv_ys2, farm.R_s)
    z_im = torch.add(ys_im * -inv_ys2, farm.X_s)
    return z_re, z_im, yr_re * inv_ys2


def torque(farm: SCIGFarm, slip: Tensor | float, V: Tensor | float) -> Tensor:
    """Electrical torque ``T_e(s, V) = |I_r|² R_r / s`` [pu, motor convention] at the terminal
    voltage magnitude ``V`` [pu] (negative when generating, ``s < 0``).

    Parameters
    ----------
    farm : SCIGFarm
    slip, V : Tensor or float, broadcast together (...)

    Returns
    -------
    Tensor, shape broadcast(slip, V)
    """
    _check_farm(farm)
    slip, V = _as_tensors(slip, V)
    z_re, z_im, k_t = circuit(farm, slip)
    return V * V * k_t / torch.addcmul(z_re * z_re, z_im, z_im)


def thevenin(farm: SCIGFarm) -> tuple[complex, complex]:
    """The stator side seen by the rotor branch: ``(V_th / V, Z_th)`` (Krause 1986; Kundur §3.1).

    ``V_th / V = j X_m / (R_s + j (X_s + X_m))`` and
    ``Z_th = j X_m (R_s + j X_s) / (R_s + j (X_s + X_m))``.
    """
    _check_farm(farm)
    den = complex(farm.R_s, farm.X_s + farm.X_m)
    return 1j * farm.X_m / den, 1j * farm.X_m * complex(farm.R_s, farm.X_s) / den


def pullout(farm: SCIGFarm, V: float = 1.0) -> tuple[float, float]:
    """Pull-out slip and generating pull-out torque at terminal voltage ``V`` [pu].

    ``s_max = R_r / sqrt(R_th² + (X_th + X_r)²)`` and, at ``s = -s_max``,
    ``T_max = -|V_th|² / (2 (sqrt(R_th² + (X_th + X_r)²) - R_th))`` (motor convention).

    Returns
    -------
    (s_max, T_max) : tuple of float
        ``s_max > 0`` (the generating pull-out slip is ``-s_max``) and ``T_max < 0`` [pu].
    """
    k_v, z_th = thevenin(farm)
    root = math.hypot(z_th.real, z_th.imag + farm.X_r)
    return farm.R_r / root, -(abs(k_v) * V) ** 2 / (2.0 * (root - z_th.real))


def admittance(farm: SCIGFarm, slip: Tensor, on: Tensor | None = None) -> tuple[Tensor, Tensor]:
    """Injecting admittance ``(g, b)`` of the farm at bus m on the system base [pu].

    ``g + j b = S_rated (-1/Z(s) - j B_cap)`` (``b`` in the convention of
    :func:`powersys.network.solve`), times ``on`` where given (0: disconnected).
    """
    z_re, z_im, _ = circuit(farm, slip)
    inv_z2 = torch.addcmul(z_re * z_re, z_im, z_im).reciprocal() * farm.S_rated
    g = z_re * -inv_z2
    b = torch.add(z_im * inv_z2, -farm.B_cap * farm.S_rated)
    if on is not None:
        g, b = g * on, b * on
    return g, b


def rates(farm: SCIGFarm, s: Sequence[Tensor], V2: Tensor, terms: SpeedTerms
          ) -> tuple[list[Tensor], Tensor, Tensor]:
    """The SCIG farm's state equations (the simulator's hot path, no validation).

    Parameters
    ----------
    farm : SCIGFarm
    s : sequence of 3 Tensor, each (...)
        ``(slip, beta [deg], z_pitch [deg])``.
    V2 : Tensor, shape (...)
        Squared bus-m voltage magnitude [pu²] of the network solution.
    terms : SpeedTerms
        :func:`speed_terms` of the wind speed.

    Returns
    -------
    rates : list of 3 Tensor
        ``(ds/dt, dβ/dt, dz/dt)``; zero where the farm is off.
    P_e, Q_e : Tensor, shape (...)
        Active and reactive power delivered to bus m by the farm, generator and capacitor
        together [pu of the farm rating] (``Q_e < 0``: the farm absorbs reactive power).
    """
    slip, beta, z = s
    z_re, z_im, k_t = circuit(farm, slip)
    i2 = V2 / torch.addcmul(z_re * z_re, z_im, z_im)  # |I_s|²
    t_e = i2 * k_t
    p_e = -(i2 * z_re)
    q_e = torch.add(i2 * -z_im, V2, alpha=farm.B_cap)
    omega_r = torch.rsub(slip, 1.0)
    t_m = _aero(farm, omega_r, beta, terms) / omega_r.clamp(0.5, 1.5)
    d_slip = (t_m + t_e) * (-0.5 / farm.H_w)
    e = torch.add(p_e, -farm.P_rated)
    raw = torch.add(z, e, alpha=farm.Kp_pitch)
    beta_cmd = raw.clamp(0.0, farm.beta_max)
    d_z = torch.add((beta_cmd - raw) * (1.0 / farm.T_antiwindup), e, alpha=farm.Ki_pitch)
    d_beta = ((beta_cmd - beta) * (1.0 / farm.T_pitch)).clamp(-farm.pitch_rate, farm.pitch_rate)
    out = [d_slip, d_beta, d_z]
    if terms.on is None:
        return out, p_e, q_e
    on = terms.on
    return [r * on for r in out], p_e * on, q_e * on


@dataclass(frozen=True)
class SCIGTrip:
    """Undervoltage and overspeed protection of the SCIG farm (``simulate(..., farm_trip=)``).

    The farm trips (is disconnected: no admittance, no capacitor, ``P_farm = Q_farm = 0``, its
    states frozen) once the bus-m voltage has stayed below a stage's threshold for that stage's
    delay, or the rotor has run faster than ``1 + overspeed_slip`` pu for ``overspeed_delay``;
    the trip is latched. Off unless passed to :func:`powersys.simulate`.

    Attributes
    ----------
    undervoltage : tuple of (float, float)
        Stages ``(V_threshold [pu], delay [s])``; the default is the interconnection default
        of IEEE Std 1547-2003, Table 1 (the clearing times a distributed resource must meet:
        ``V < 0.88`` pu within 2 s, ``V < 0.5`` pu within 0.16 s), taken here as a
        representative setting of a farm without fault-ride-through capability (a
        transmission grid code with fault ride-through, e.g. E.ON Netz 2006, requires riding
        through a dip to 0 pu for 150 ms instead: pass other stages to study such a farm).
        Thresholds in (0, 1.5), delays finite and >= 0; may be empty.
    overspeed_slip : float or None
        Trip when the slip is below ``-overspeed_slip`` (rotor speed above ``1 +
        overspeed_slip`` pu); None: no overspeed stage. IEC 61400-1 requires a protection
        system that keeps the rotor within its design speed and leaves the limit to the
        design; the default 0.1 (10 % overspeed) is our choice: above the pull-out slip of the
        default farm (0.046, :func:`pullout`) and below its ``slip_limit`` (0.3), so only a
        machine past pull-out trips, before the simulator flags it as run away. In (0, 1).
    overspeed_delay : float
        Delay of the overspeed stage [s], finite and >= 0.

    Notes
    -----
    The simulator evaluates the stages once per step, on the step's first-stage bus voltage
    and its starting slip; a condition that has held for ``m`` consecutive steps with ``m dt >=
    delay`` (at least one step) trips the farm from the next step on (so the trip time has the
    resolution ``dt``).

    Raises
    ------
    ValueError
        A threshold or delay out of range, naming the field; no stage at all.
    """

    undervoltage: tuple[tuple[float, float], ...] = ((0.88, 2.0), (0.5, 0.16))
    overspeed_slip: float | None = 0.1
    overspeed_delay: float = 0.0

    def __post_init__(self) -> None:
        try:
            stages = [tuple(stage) for stage in self.undervoltage]
        except TypeError:
            raise ValueError("SCIGTrip.undervoltage must be a sequence of (V_threshold, delay) "
                             f"pairs, got {self.undervoltage!r:.80}") from None
        checked = []
        for i, stage in enumerate(stages):
            if len(stage) != 2:
                raise ValueError(f"SCIGTrip.undervoltage[{i}] must be a pair (V_threshold, "
                                 f"delay), got {stage!r:.80}")
            checked.append((
                real_in_range(stage[0], f"SCIGTrip.undervoltage[{i}] threshold", 0.0, 1.5,
                              low_open=True, high_open=True),
                real_in_range(stage[1], f"SCIGTrip.undervoltage[{i}] delay", 0.0, None)))
        object.__setattr__(self, "undervoltage", tuple(checked))
        if self.overspeed_slip is not None:
            object.__setattr__(self, "overspeed_slip", real_in_range(
                self.overspeed_slip, "SCIGTrip.overspeed_slip", 0.0, 1.0, low_open=True,
                high_open=True))
        object.__setattr__(self, "overspeed_delay", real_in_range(
            self.overspeed_delay, "SCIGTrip.overspeed_delay", 0.0, None))
        if not checked and self.overspeed_slip is None:
            raise ValueError("SCIGTrip needs a stage: give undervoltage stages or an "
                             "overspeed_slip")


# --------------------------------------------------------------------------------------------
# Steady state at a given bus voltage
# --------------------------------------------------------------------------------------------

_NEWTON_ITERS = 40
_NEWTON_TOL = 1e-13


def _balance(farm: SCIGFarm, z: Tensor, d: Tensor) -> Tensor:
    """Residual (2,) of the steady state at ``z = (s, β)`` for ``d = (v, V, pitched, β_park)``."""
    s, beta = z[0], z[1]
    v, V, pitched, beta_park = d[0], d[1], d[2], d[3]
    terms = speed_terms(farm, v)
    active = terms.on > 0.5
    z_re, z_im, k_t = circuit(farm, s)
    i2 = V * V / (z_re * z_re + z_im * z_im)
    omega_r = 1.0 - s
    t_bal = _aero(farm, omega_r, beta, terms) / omega_r + i2 * k_t
    p_err = -(i2 * z_re) - farm.P_rated
    r_beta = torch.where(pitched > 0.5, p_err, beta)
    return torch.stack([torch.where(active, t_bal, s),
                        torch.where(active, r_beta, beta - beta_park)])


def _newton(farm: SCIGFarm, z: Tensor, d: Tensor) -> tuple[Tensor, Tensor]:
    def res(zz: Tensor, dd: Tensor) -> Tensor:
        return _balance(farm, zz, dd)

    fun = torch.func.vmap(res)
    jac = torch.func.vmap(torch.func.jacfwd(res))
    for _ in range(_NEWTON_ITERS):
        r = fun(z, d)
        if not bool(torch.isfinite(r).all()) or float(r.abs().max()) < _NEWTON_TOL:
            break
        step = torch.linalg.solve(jac(z, d), r.unsqueeze(-1)).squeeze(-1)
        z = z - step
        z = torch.stack([z[:, 0].clamp(-0.9, 0.9), z[:, 1]], dim=-1)  # keep ω_r = 1 - s > 0
    return z, fun(z, d)


def equilibrium(farm: SCIGFarm, v: Tensor, V: Tensor) -> dict[str, Tensor]:
    """Steady state of the SCIG farm at wind speeds ``v`` [m/s] and bus-m voltages ``V`` [pu].

    Below rated (the electrical power at ``β = 0`` within ``P_rated``) ``β = 0`` and the slip
    balances the torques, ``T_m(s) + T_e(s, V) = 0``; above rated the pitch holds ``P_e =
    P_rated`` and ``(s, β)`` solve both conditions; outside ``[v_cut_in, v_cut_out]`` the farm is
    disconnected (``s = 0``, ``β = 0`` below cut-in, ``β_max`` above cut-out). Batched Newton in
    float64 on the closed-form circuit (Kundur 1994 §3.1).

    Parameters
    ----------
    farm : SCIGFarm
    v, V : Tensor, broadcast together (...)

    Returns
    -------
    dict of Tensor, each (...)
        ``"slip"``, ``"beta"``, ``"z_pitch"`` (the state), ``"omega_r"``, ``"P_w"`` and ``"Q_w"``
        (power delivered at bus m with the capacitor, pu of rating), ``"P_aero"``, ``"active"``
        and ``"pitched"`` (bool).

    Raises
    ------
    ValueError
        No steady state: the torque balance has no solution on the stable branch (the slip
        would lie beyond the pull-out slip ``-s_max``, :func:`pullout`), or ``beta_max`` cannot
        limit the power.
    """
    _check_farm(farm)
    v, V = (t.to(torch.float64) for t in torch.broadcast_tensors(
        torch.as_tensor(v, dtype=torch.float64), torch.as_tensor(V, dtype=torch.float64)))
    shape = v.shape
    vf, Vf = v.reshape(-1), V.reshape(-1)
    active = (vf >= farm.v_cut_in) & (vf <= farm.v_cut_out)
    beta_park = torch.where(vf > farm.v_cut_out, farm.beta_max, 0.0).to(torch.float64)
    zero = torch.zeros_like(vf)
    p0 = aero_power(farm, torch.ones_like(vf), zero, vf).clamp(max=1.5 * farm.P_rated)
    s0 = torch.where(active, -p0 * farm.R_r / (Vf * Vf), zero)
    d = torch.stack([vf, Vf, zero, beta_park], dim=-1)
    z, r = _newton(farm, torch.stack([s0, zero], dim=-1), d)
    p_e = _power(farm, z[:, 0], Vf)
    pitched = active & (p_e > farm.P_rated)
    if bool(pitched.any()):
        # start the pitch from the angle that brings P_aero to P_rated at the rated slip
        s_rated = -farm.P_rated * farm.R_r / (Vf * Vf)
        b0 = _pitch_for(farm, 1.0 - s_rated, vf, farm.P_rated)
        z_start = torch.where(pitched.unsqueeze(-1), torch.stack([s_rated, b0], -1), z)
        d = torch.stack([vf, Vf, pitched.to(torch.float64), beta_park], dim=-1)
        z, r = _newton(farm, z_start, d)
    s_max, _ = pullout(farm)
    slip, beta = z[:, 0], z[:, 1]
    bad = ~(torch.isfinite(r).all(-1) & (r.abs().max(-1).values < 1e-9)) | (slip.abs() >= s_max)
    if bool(bad.any()):
        raise ValueError(
            "no steady state of the SCIG farm: at v = "
            f"{vf[bad].tolist()[:5]} m/s and V_m = {Vf[bad].tolist()[:5]} pu the torque "
            f"balance needs a slip beyond the pull-out slip -s_max = {-s_max:.4g} (the "
            "aerodynamic torque exceeds the pull-out torque)"
        )
    if bool((pitched & ((beta < 0) | (beta > farm.beta_max))).any()):
        raise ValueError(f"SCIGFarm.beta_max = {farm.beta_max} deg cannot limit the power to "
                         f"P_rated = {farm.P_rated} pu at v = {vf[pitched].tolist()[:5]} m/s")
    p_e = _power(farm, slip, Vf) * active
    z_re, z_im, _ = circuit(farm, slip)
    q_e = (-(Vf * Vf * z_im) / (z_re * z_re + z_im * z_im) + farm.B_cap * Vf * Vf) * active
    e = p_e - farm.P_rated
    z_pitch = torch.where(pitched, beta,
                          (farm.Ki_pitch * farm.T_antiwindup - farm.Kp_pitch) * e * active)
    out = {"slip": slip, "beta": beta, "z_pitch": z_pitch, "omega_r": 1.0 - slip, "P_w": p_e,
           "Q_w": q_e, "P_aero": aero_power(farm, 1.0 - slip, beta, vf)}
    out = {k: t.reshape(shape) for k, t in out.items()}
    out["active"] = active.reshape(shape)
    out["pitched"] = pitched.reshape(shape)
    logger.debug("SCIG equilibrium solved for %d point(s)", vf.numel())
    return out


def _power(farm: SCIGFarm, slip: Tensor, V: Tensor) -> Tensor:
    z_re, z_im, _ = circuit(farm, slip)
    return -(V * V * z_re) / (z_re * z_re + z_im * z_im)


def _pitch_for(farm: SCIGFarm, omega_r: Tensor, v: Tensor, target: float) -> Tensor:
    """Pitch angle at which ``P_aero(omega_r, β, v) = target``, by bisection (0 if none)."""
    lo, hi = torch.zeros_like(v), torch.full_like(v, farm.beta_max)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        high = aero_power(farm, omega_r, mid, v) > target
        lo, hi = torch.where(high, mid, lo), torch.where(high, hi, mid)
    return 0.5 * (lo + hi)
