"""Controller design from the linearised plant: phase compensation, gain searches and LQR.

This layer sits above the controllers and the analysis (it builds controllers from
:func:`powersys.linear.linearize`, :func:`powersys.linear.close_loop` and
:mod:`powersys.modal`); the controllers themselves import none of it.

* :func:`phase_compensation_cpss` — the textbook CPSS (Kundur 1994 §12.5; Larsen & Swann 1981):
  lead-lags that compensate the phase lag of ``GEP(s) = ΔP_e/Δu_pss`` at the electromechanical
  frequency, the gain from the damping-torque estimate refined on the closed-loop eigenvalues.
* :func:`gain_for_damping` — the smallest gain of a lead-lag whose closed loop reaches a target
  damping of the electromechanical mode.
* :func:`max_worst_case_damping_gain` — the gain that maximises the worst damping ratio over a
  batch of operating points (grid, then golden-section search).
* :func:`lqr_gains` — the LQR state feedback of one input on a subset of the states, per
  operating point (``scipy.linalg.solve_continuous_are``; imported when called).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence

import numpy as np
import torch
from torch import Tensor

from .controllers import CPSS, MIN_TIME_CONSTANT, LeadLag, _check_limits
from .equilibrium import OperatingPoint
from .linear import LinearModel, close_loop, jacobian, linearize
from .modal import min_damping, modal_analysis
from .params import real_in_range, real_number
from .plant import ClosedLoop, check_slot

__all__ = ["phase_compensation_cpss", "gain_for_damping", "max_worst_case_damping_gain",
           "lqr_gains", "OSCILLATORY_HZ"]

logger = logging.getLogger(__name__)

#: [Hz] modes faster than this count in the design objectives (the electromechanical band starts
#: here; below lie the washouts' real poles and the farm's slow rotor/pitch mode)
OSCILLATORY_HZ = 0.2
_GOLDEN = (math.sqrt(5) - 1) / 2


def phase_compensation_cpss(op: OperatingPoint, *, zeta_target: float = 0.15, Tw: float = 12.0,
                            T2: float = 0.1, T4: float = 0.1, limits=(-0.1, 0.1)) -> CPSS:
    """Tune a CPSS by the textbook phase-compensation method (Kundur 1994 §12.5).

    1. Compute ``GEP(s) = ΔP_e / Δu_pss`` with the rotor held still (Δδ = Δω = 0) from the
       autograd linearisation, at the electromechanical mode's frequency ``ω_n`` of the plant
       with the AVR alone.
    2. Split its phase lag equally between two lead-lag stages with the given ``T2 = T4``:
       ``atan(ω_n T1) - atan(ω_n T2) = lag / 2``.
    3. Start the gain from the damping-torque estimate ``D = K |GEP| |G_c|`` for the target
       ``ζ = D / (2 sqrt(K_s M ω_b))`` (``K_s``: synchronising coefficient), then set it by
       bisection on the closed-loop eigenvalues so the swing mode reaches ``zeta_target``
       (or, if it cannot, the gain of maximum damping up to 20x the estimate;
       :func:`gain_for_damping`).

    Parameters
    ----------
    op : OperatingPoint
        A single (unbatched) operating point.
    zeta_target : float
        Target damping ratio of the electromechanical mode, in (0, 1).
    Tw, T2, T4 : float
        Washout and lag time constants [s] (kept fixed), at least
        :data:`powersys.controllers.MIN_TIME_CONSTANT`.
    limits : (float, float)
        Output limits [pu].

    Returns
    -------
    CPSS
        With ``design_info`` holding ω_n, the phase lag, |GEP|, K_s and the damping-torque gain.

    Raises
    ------
    ValueError
        A batched ``op``, an out-of-range argument, or a phase lag two stages cannot compensate.
    """
    zeta_target = real_in_range(zeta_target, "zeta_target", 0.0, 1.0, low_open=True,
                                high_open=True)
    Tw, T2, T4 = (real_in_range(v, n, MIN_TIME_CONSTANT)
                  for n, v in (("Tw", Tw), ("T2", T2), ("T4", T4)))
    _check_limits(limits)
    if not isinstance(op, OperatingPoint):
        raise TypeError(f"op must be a powersys.OperatingPoint, got {type(op).__name__}")
    if op.P.dim() != 0:
        raise ValueError("phase_compensation_cpss needs a single operating point (op.P must be "
                         "0-d)")
    lin = linearize(None, op)
    modes = modal_analysis(lin.A, lin.state_names)
    omega_n = float(modes.em_eigenvalue.imag.abs())
    gep = _gep(op, lin, omega_n)
    lag = -math.atan2(float(gep.imag), float(gep.real)) % (2 * math.pi)
    if lag > math.pi:
        lag -= 2 * math.pi
    half = lag / 2
    if not -math.pi / 2 < half + math.atan(omega_n * T2) < math.pi / 2:
        raise ValueError(f"phase lag {math.degrees(lag):.1f} deg cannot be compensated by two "
                         f"lead-lag stages with T2 = {T2} s")
    T1 = math.tan(half + math.atan(omega_n * T2)) / omega_n
    T3 = math.tan(half + math.atan(omega_n * T4)) / omega_n
    if T1 <= 0 or T3 <= 0:
        raise ValueError("phase-compensation design gave a non-positive lead time constant")
    delta, omega = lin.state_names.index("delta"), lin.state_names.index("omega")
    g = op.case.generator
    K_s = float(lin.A[..., omega, delta].neg() * g.M)  # synchronising coefficient
    unit = CPSS(K=1.0, Tw=Tw, T1=T1, T2=T2, T3=T3, T4=T4)
    comp = abs(complex(unit.frequency_response(torch.tensor([omega_n]))[..., 0]))
    D_target = 2 * zeta_target * math.sqrt(max(K_s, 1e-9) * g.M * g.omega_b)
    K_torque = D_target / (abs(complex(gep)) * comp)
    K = gain_for_damping(lin, unit, zeta_target, 20.0 * K_torque)
    pss = CPSS(K=K, Tw=Tw, T1=T1, T2=T2, T3=T3, T4=T4, limits=limits)
    pss.design_info = {"omega_n": omega_n, "phase_lag_deg": math.degrees(lag),
                       "gep_abs": abs(complex(gep)), "K_s": K_s, "zeta_target": zeta_target,
                       "K_damping_torque": K_torque}
    return pss


def _gep(op: OperatingPoint, lin: LinearModel, omega_n: float) -> complex:
    """``GEP(j ω_n) = ΔP_e/Δu_pss`` with the rotor states (δ, ω) held still."""
    loop = ClosedLoop(op, network_iterations=20)
    pe_row = jacobian(lambda x: loop.solve_network(x).electrical_power().unsqueeze(-1),
                      loop.initial_state())[..., 0, :]
    rotor = {lin.state_names.index("delta"), lin.state_names.index("omega")}
    keep = [i for i in range(lin.A.shape[-1]) if i not in rotor]
    A_r = lin.A[..., keep, :][..., :, keep].to(torch.complex128)
    B_r = lin.B[..., keep, 0:1].to(torch.complex128)
    C_r = pe_row[..., keep].unsqueeze(-2).to(torch.complex128)
    eye = torch.eye(len(keep), dtype=torch.complex128)
    return complex((C_r @ torch.linalg.solve(1j * omega_n * eye - A_r, B_r))[0, 0])


def _with_gain(unit: LeadLag, K) -> LeadLag:
    """``unit``'s time constants (fixed) with the gain(s) ``K``."""
    return type(unit)(K=K, **{n: getattr(unit, n).detach() for n in ("Tw", "T1", "T2", "T3",
                                                                      "T4")},
                      trainable=(), signal=unit.signal)


def gain_for_damping(plant: LinearModel, unit: LeadLag, zeta_target: float, K_max: float, *,
                     slot: str = "pss", n_grid: int = 200, iterations: int = 40) -> float:
    """Smallest gain in ``(0, K_max]`` whose closed loop reaches ``zeta_target`` on the swing
    mode, for a lead-lag with ``unit``'s time constants.

    A grid of ``n_grid`` gains finds the first one that reaches the target; bisection
    (``iterations`` halvings) then narrows it. If no gain of the grid reaches the target, the
    grid's gain of the largest damping is returned.

    Parameters
    ----------
    plant : LinearModel
        One open-loop operating point (no batch).
    unit : LeadLag
        The controller's time constants (its gain is ignored).
    zeta_target : float
    K_max : float
        Upper end of the search, > 0.
    slot : {"pss", "tcsc"}
        The input the controller drives.

    Returns
    -------
    float
    """
    slot = check_slot(slot)
    K_max = real_in_range(K_max, "K_max", 0.0, None, low_open=True)

    def em_damping(K) -> Tensor:
        with torch.no_grad():
            loop = close_loop(plant, **{slot: _with_gain(unit, K)})
            return modal_analysis(loop.A, loop.state_names).em_damping

    grid = torch.linspace(0.0, K_max, n_grid + 1, dtype=torch.float64)[1:]
    zeta = em_damping(grid)
    reached = torch.nonzero(zeta >= zeta_target)
    if len(reached) == 0:
        return float(grid[torch.argmax(zeta)])
    first = int(reached[0, 0])
    hi = float(grid[first])
    lo = float(grid[first - 1]) if first > 0 else 0.0
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if float(em_damping(mid)) < zeta_target else (lo, mid)
    return hi


def max_worst_case_damping_gain(plant: LinearModel, make: Callable[[Tensor], object], *,
                                K_max: float, n_grid: int = 400, slot: str = "pss",
                                min_freq_hz: float = OSCILLATORY_HZ,
                                iterations: int = 40) -> tuple[float, float]:
    """The gain that maximises the worst damping ratio over a batch of operating points.

    Parameters
    ----------
    plant : LinearModel
        Open-loop linearisations, batch shape ``(n_points,)``.
    make : callable
        ``make(K)`` with ``K`` of shape ``(m, 1)`` returns the controller (parameters of batch
        shape ``(m, 1)``, broadcasting against the points).
    K_max : float
        The search interval is ``(0, K_max]``: a grid of ``n_grid`` gains, then golden-section
        search (``iterations`` steps) between the best grid point's neighbours.
    slot : {"pss", "tcsc"}
    min_freq_hz : float
        Modes faster than this count (:func:`powersys.modal.min_damping`).

    Returns
    -------
    K : float
    zeta_min : float
        The worst damping ratio over the points at ``K``.
    """
    slot = check_slot(slot)
    K_max = real_in_range(K_max, "K_max", 0.0, None, low_open=True)

    def worst(K: Tensor) -> Tensor:
        with torch.no_grad():
            eig = torch.linalg.eigvals(close_loop(plant, **{slot: make(K.reshape(-1, 1))}).A)
            return min_damping(eig, min_freq_hz).min(-1).values

    grid = torch.linspace(0.0, K_max, n_grid + 1, dtype=torch.float64)[1:]
    k = int(torch.argmax(worst(grid)))
    lo, hi = float(grid[max(k - 1, 0)]), float(grid[min(k + 1, len(grid) - 1)])
    for _ in range(iterations):
        a, b = hi - _GOLDEN * (hi - lo), lo + _GOLDEN * (hi - lo)
        za, zb = worst(torch.tensor([a, b], dtype=torch.float64)).tolist()
        lo, hi = (a, hi) if za < zb else (lo, b)
    K = 0.5 * (lo + hi)
    if k == len(grid) - 1:
        logger.warning("max_worst_case_damping_gain: the best gain lies at the grid's end %g", K)
    return K, float(worst(torch.tensor([K], dtype=torch.float64)))


def lqr_gains(plant: LinearModel, states: Sequence[str], input_name: str,
              weights: dict[str, float], r: float = 1.0) -> Tensor:
    """LQR gains of one input on the states ``states``, per operating point.

    Minimises ``∫ (Σ_s w_s Δx_s² + r u²) dt`` for ``dx = A x + B u`` restricted to ``states``
    (the others left out: the law is ``u = -K Δx_states``), by the continuous algebraic Riccati
    equation.

    Parameters
    ----------
    plant : LinearModel
        Open-loop linearisations, batch shape ``(n_points,)`` (or unbatched).
    states : sequence of str
        Names among ``plant.state_names``.
    input_name : str
        One of ``plant.input_names`` (``"u_pss"`` or ``"u_tcsc"``).
    weights : dict of str to float
        State weights ``w_s`` (>= 0) by name (states not named: 0).
    r : float
        Input weight, > 0.

    Returns
    -------
    Tensor, shape (n_points, len(states)) (or (len(states),) unbatched)
    """
    import scipy.linalg

    unknown = [s for s in (*states, *weights) if s not in plant.state_names]
    if unknown:
        raise ValueError(f"unknown state(s) {unknown}; states are {plant.state_names}")
    if input_name not in plant.input_names:
        raise ValueError(f"input_name must be one of {plant.input_names}, got {input_name!r}")
    r = real_in_range(r, "r", 0.0, None, low_open=True)
    idx = [plant.state_names.index(s) for s in states]
    col = plant.input_names.index(input_name)
    Q = np.diag([real_number(weights.get(s, 0.0), f"weights[{s!r}]") for s in states])
    A_all = plant.A.detach().reshape(-1, *plant.A.shape[-2:]).numpy()
    B_all = plant.B.detach().reshape(-1, *plant.B.shape[-2:]).numpy()
    gains = []
    for A, B in zip(A_all, B_all, strict=True):
        A_s, B_s = A[np.ix_(idx, idx)], B[idx][:, col:col + 1]
        P = scipy.linalg.solve_continuous_are(A_s, B_s, Q, np.array([[r]]))
        gains.append((B_s.T @ P)[0] / r)
    return torch.as_tensor(np.stack(gains)).reshape(*plant.A.shape[:-2], len(idx))
