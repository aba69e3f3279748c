"""Large-disturbance indices: the post-disturbance equilibrium and the critical clearing time.

* :func:`post_disturbance_equilibrium` — the steady state the closed loop settles to after the
  lasting part of a :class:`~powersys.simulate.Disturbance` (P_m raised, wind speed at its final
  value, fault cleared), solved by a batched damped Newton iteration on the very right-hand side
  that :func:`powersys.simulate.simulate` integrates (:class:`powersys.plant.RightHandSide`), so
  a simulation that settles ends exactly there. It is the true final value ``y_end`` of the
  time-domain metrics (:mod:`powersys.metrics`): a record that stops while a slow mode (the
  lead-lag's 12 s washout) still decays would otherwise be measured against its own last sample.
* :func:`critical_clearing_time` — the longest duration of a three-phase fault at bus m, cleared
  without a line trip, after which the machine stays in synchronism (Kundur 1994 §13.1), by a
  batched bisection over simulated fault durations; judged over 10 s after clearing and, from the
  same runs, over 15 s (:attr:`CCTResult.horizon_converged`: whether the longer horizon moves it),
  with the loss just above it classed first-swing or multi-swing.

Definitions and sources: ``docs/ga_metrics.md``; the model: ``docs/model.md``.
"""

from __future__ import annotations

import logging
import math
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import torch
from torch import Tensor

from . import wind
from .linear import jacobian
from .params import WindFarm, real_in_range
from .plant import ClosedLoop
from .simulate import Disturbance, _check_system_tensors, simulate

__all__ = [
    "PostDisturbanceEquilibrium",
    "post_disturbance_equilibrium",
    "CCTResult",
    "critical_clearing_time",
]

logger = logging.getLogger(__name__)

#: Network iterations per evaluation inside the Newton iteration (from a cold start: three more);
#: enough for the bus-m solution to converge to rounding at any state.
_NETWORK_ITERATIONS = 20
#: Step halvings of the backtracking line search per Newton iteration.
_LINE_SEARCH_HALVINGS = 8
#: Active-set passes (pin states beyond a limit, release pinned states pushed back inside).
_ACTIVE_SET_PASSES = 4
#: Longest fault duration :func:`critical_clearing_time` tries [s]: protection clears faults
#: within tenths of a second (backup zones within about 2 s); a machine that survives 10 s of a
#: bolted fault has no CCT worth measuring, and the fault-on simulation grows with ``upper``
#: (``upper=1e4`` would be two million RK4 steps).
MAX_CCT_UPPER = 10.0
#: The final bracket must span at least this many units of the dtype's resolution at
#: ``upper`` (``eps * upper``): below about 2 the bisection points round onto the bracket's ends
#: and the bracket stops shrinking (the search never ended).
_CCT_TOL_ULPS = 16


# --------------------------------------------------------------------------------------------
# post-disturbance equilibrium
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PostDisturbanceEquilibrium:
    """The steady state after a disturbance's lasting part; tensors have the batch shape (...).

    Attributes
    ----------
    x : Tensor, shape (..., n_states)
        Full closed-loop state (generator, farm, controller states) laid out as
        ``state_names``.
    state_names : tuple of str
        :attr:`powersys.plant.ClosedLoop.state_names`.
    converged : Tensor of bool, shape (...)
        ``residual <= tol``: ``x`` is an equilibrium of the state equations to ``tol``,
        including the limited states (a state on its limit must be pushed outwards there).
        Where False, ``x`` is the last iterate and must not be used as a final value.
    residual : Tensor, shape (...)
        ``max_i |dx_i/dt|`` at ``x`` [state units per second].
    iterations : int
        Newton iterations done (all active-set passes together).
    at_limit : Tensor of bool, shape (..., n_states)
        States held on a limit at ``x``: E_fd or X_TCSC on a ceiling (the unconstrained solution
        lies beyond it), or the farm's pitch at ``beta_max`` (pitching can no longer hold the
        rotor at rated speed).
    max_real_eigenvalue : Tensor, shape (...)
        Largest real part of the eigenvalues of the linearisation at ``x`` (states on a limit
        held fixed) [1/s]; see :attr:`stable`.
    Pm : Tensor, shape (...)
        Mechanical power after the step [pu].
    wind_speed : Tensor, shape (...)
        Final wind speed [m/s] (zeros without a farm).
    """

    x: Tensor
    state_names: tuple[str, ...]
    converged: Tensor
    residual: Tensor
    iterations: int
    at_limit: Tensor
    max_real_eigenvalue: Tensor
    Pm: Tensor
    wind_speed: Tensor

    def __getitem__(self, name: str) -> Tensor:
        """One state by name, shape (...)."""
        if name not in self.state_names:
            raise KeyError(f"unknown state {name!r}; states are {self.state_names}")
        return self.x[..., self.state_names.index(name)]

    @property
    def delta(self) -> Tensor:
        """Rotor angle [rad], shape (...)."""
        return self["delta"]

    @property
    def omega(self) -> Tensor:
        """Rotor speed [pu], shape (...) (1 at any equilibrium against the infinite bus)."""
        return self["omega"]

    @property
    def stable(self) -> Tensor:
        """Small-signal stable at ``x`` (every eigenvalue in the open left half-plane), (...).

        Where False the equilibrium exists but a simulation does not settle there (e.g. the
        high-gain exciter's negative damping at a heavy load without a stabiliser).
        """
        return self.max_real_eigenvalue < 0

    @property
    def within_limits(self) -> Tensor:
        """True where no state is held on a limit, shape (...)."""
        return ~self.at_limit.any(-1)


def _lasting_parts(disturbances: list[Disturbance]) -> tuple[list[float], list[float],
                                                            list[float]]:
    """Per disturbance: absolute and relative P_m step, final wind-speed deviation [m/s].

    A gust is over after ``gust_time + gust_duration``; ``wind_series`` is held at its last
    value (as :meth:`Disturbance.wind_deviation` holds it); the fault is cleared without a line
    trip, so the network returns to its pre-fault state.
    """
    pm_abs, pm_frac, dv = [], [], []
    for d in disturbances:
        pm_abs.append(float(d.pm_step))
        pm_frac.append(float(d.pm_step_frac))
        last = 0.0 if d.wind_series is None else d.wind_series[1][-1]
        dv.append(float(d.wind_step) + last)
    return pm_abs, pm_frac, dv


def _as_disturbances(disturbance) -> list[Disturbance]:
    items = [disturbance] if isinstance(disturbance, Disturbance) else (
        list(disturbance) if isinstance(disturbance, Sequence) else None)
    if not items or not all(isinstance(d, Disturbance) for d in items):
        raise TypeError("disturbance must be a Disturbance or a non-empty sequence of them")
    return items


def _solver_loop(loop: ClosedLoop) -> ClosedLoop:
    """The same closed loop in float64 (on the loop's device), with enough network iterations
    for a cold start at any state (the Jacobian's condition number reaches ~1e7, beyond what
    a float32 Newton iteration resolves)."""
    if not isinstance(loop, ClosedLoop):
        raise TypeError(f"loop must be a ClosedLoop, got {type(loop).__name__}")
    _check_system_tensors(loop)
    return ClosedLoop(loop.op.to(torch.float64, loop.x_plant0.device), pss=loop.pss,
                      tcsc=loop.tcsc, network_iterations=_NETWORK_ITERATIONS)


def _limit_mask(loop: ClosedLoop, like: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """Bounds (n,) and which states have finite ones (E_fd, X_TCSC)."""
    lo, hi = loop.state_bounds(like)
    return lo, hi, torch.isfinite(lo) | torch.isfinite(hi)


def _newton(F, x: Tensor, tol: float, max_iter: int) -> tuple[Tensor, int]:
    """Damped Gauss-Newton on ``F(x) = 0`` (batched), with a pseudo-inverse step.

    The step ``dx = -pinv(J) F`` is Newton's where the Jacobian is regular and the
    least-squares (minimum-norm) step where it is singular (a farm that is off, an active rate
    limit). It is halved until the natural monotonicity test holds,
    ``|pinv(J) F(x + a dx)| < |dx|`` (Deuflhard 2004, ch. 3: affine invariant, so the very
    different scales of the state equations do not matter).
    """
    rtol = 1e3 * torch.finfo(x.dtype).eps
    done_iter = 0
    for done_iter in range(1, max_iter + 1):
        r = F(x)
        done = r.abs().amax(-1) <= tol
        if bool(done.all()):
            return x, done_iter - 1
        P = torch.linalg.pinv(jacobian(F, x), rtol=rtol)
        dx = -(P @ r.unsqueeze(-1)).squeeze(-1)
        size = dx.abs().amax(-1)
        accepted = done  # converged elements stay where they are
        x_new = x
        alpha = 1.0
        for _ in range(_LINE_SEARCH_HALVINGS + 1):
            trial = x + alpha * dx
            step = (P @ F(trial).unsqueeze(-1)).squeeze(-1).abs().amax(-1)
            better = (step < size) & ~accepted  # NaN compares False
            x_new = torch.where(better.unsqueeze(-1), trial, x_new)
            accepted = accepted | better
            if bool(accepted.all()):
                break
            alpha *= 0.5
        # an element that passed no test takes the smallest step (and stays flagged if it
        # does not converge)
        x = torch.where(accepted.unsqueeze(-1), x_new,
                        torch.where(done.unsqueeze(-1), x, x + alpha * dx))
    return x, done_iter


def _start_farm_at_its_equilibrium(loop: ClosedLoop, x: Tensor, v: Tensor) -> None:
    """Set the farm's states of the start ``x`` (..., n) in place to its own steady state at the
    final wind speed ``v`` (...).

    The farm's equations do not depend on the grid (:func:`powersys.wind.rates`), so
    :func:`powersys.wind.equilibrium` is its exact steady state; starting there spares Newton
    the kinks of the MPPT curve and the pitch limits between the regimes. Where the farm is
    off at ``v`` its rates are zero and its states stay where they were (as in the simulator).
    Where the pitch cannot limit the power, the pre-disturbance states are kept as the start.
    Only the type-3 farm's rotor states are set (its grid-side states and the fixed-speed
    farm's slip depend on the bus voltage and start from their pre-disturbance values).
    """
    farm = loop.case.wind
    if not isinstance(farm, WindFarm):
        return
    try:
        eq = wind.equilibrium(farm, v.detach())
    except ValueError:
        logger.debug("farm equilibrium not available at the final wind speed; Newton starts "
                     "from the pre-disturbance farm states")
        return
    start = loop.state_names.index(f"wind.{wind.STATE_NAMES[0]}")
    for i, name in enumerate(wind.STATE_NAMES):
        x[..., start + i] = torch.where(eq["active"], eq[name].to(x.dtype), x[..., start + i])


def _pinned(f, pinned: Tensor, x: Tensor, hi: Tensor, lo: Tensor):
    """``f`` with the rows of the ``pinned`` states (..., n) replaced by ``bound - z``, the bound
    being the limit ``x`` sits on (the upper one where ``x >= hi``, else the lower). The sign
    gives the pinned rows an eigenvalue -1 in dF/dz, not a spurious +1."""
    bound = torch.where(pinned, torch.where(x >= hi, hi, lo), torch.zeros_like(x))

    def F(z: Tensor) -> Tensor:
        return torch.where(pinned, bound - z, f(z))

    return F


def _max_real_eigenvalue(J: Tensor) -> Tensor:
    """Largest real part of the eigenvalues of ``J`` (..., n, n), (...), leaving out states that
    are frozen (an identically zero row, e.g. a farm that is off: an exact zero eigenvalue of a
    state that cannot move, not a marginal mode)."""
    frozen = (J == 0).all(-1)  # (..., n)
    eye = torch.eye(J.shape[-1], dtype=J.dtype, device=J.device)
    J = torch.where(frozen.unsqueeze(-1), -eye, J)
    return torch.linalg.eigvals(J).real.amax(-1)


def post_disturbance_equilibrium(loop: ClosedLoop, disturbance: Disturbance
                                 | Sequence[Disturbance], *, tol: float = 1e-10,
                                 max_iter: int = 50) -> PostDisturbanceEquilibrium:
    """The closed loop's steady state after the lasting part of a disturbance.

    The equations are those :func:`powersys.simulate.simulate` integrates once every transient
    part is over: ``P_m = P_m0 + pm_step + pm_step_frac * P_m0`` (the operating point's
    ``P_m0``), wind speed ``v0 + wind_step + wind_series[-1]`` (a gust is over), the fault
    cleared without a line trip (the pre-fault network). Newton's method with the autograd
    Jacobian of the closed-loop right-hand side (:func:`powersys.linear.jacobian`) starts from
    the pre-disturbance equilibrium :meth:`ClosedLoop.initial_state`; where the Jacobian is
    singular it takes the least-squares step, and a backtracking line search keeps
    ``max |dx/dt|`` decreasing. The state limits of the simulator (E_fd's ceilings, X_TCSC's
    range: the states are projected onto them, with non-windup rates) are kept by an active
    set: a state whose unconstrained solution lies beyond its limit is pinned there and the
    remaining equations re-solved; ``converged`` then also requires that the state's own rate
    pushes it onto the limit (the complementarity condition of a non-windup limiter). Such
    states are reported in ``at_limit``; so is a pitch angle on ``beta_max``.

    Parameters
    ----------
    loop : ClosedLoop
        Plant and controllers; batch shape (...) (operating points and controller parameters).
    disturbance : Disturbance or sequence of S Disturbances
        With a sequence, a trailing batch axis of length S as in :func:`simulate` (the loop's
        batch shape must broadcast with (S,), e.g. operating points shaped (n_op, 1)).
    tol : float
        Convergence threshold on ``max_i |dx_i/dt|``; reachable in float64 (float32: about
        1e-4).
    max_iter : int
        Newton iterations per active-set pass.

    Returns
    -------
    PostDisturbanceEquilibrium
        Tensors in the loop's dtype and device.

    Raises
    ------
    TypeError
        ``loop`` not a ClosedLoop, ``disturbance`` not Disturbance(s).
    ValueError
        ``tol`` not positive and finite, ``max_iter`` < 1, a batch that does not broadcast.
    """
    tol = float(tol)
    if not (math.isfinite(tol) and tol > 0):
        raise ValueError(f"tol must be a finite positive number, got {tol!r}")
    if isinstance(max_iter, bool) or not isinstance(max_iter, int) or max_iter < 1:
        raise ValueError(f"max_iter must be an int >= 1, got {max_iter!r}")
    items = _as_disturbances(disturbance)
    solver = _solver_loop(loop)
    x0 = solver.initial_state()
    dtype, device = x0.dtype, x0.device
    out_dtype = loop.x_plant0.dtype
    pm_abs, pm_frac, dv = (torch.tensor(v, dtype=dtype, device=device) for v in
                           _lasting_parts(items))
    if len(items) == 1:
        pm_abs, pm_frac, dv = pm_abs[0], pm_frac[0], dv[0]
    Pm0 = solver.Pm.to(dtype)
    try:
        Pm = Pm0 + pm_abs + Pm0 * pm_frac
        v_final = solver.wind_speed.to(dtype) + dv
    except RuntimeError:
        raise ValueError(f"{len(items)} disturbances add a trailing batch axis of that length, "
                         f"which does not broadcast with the loop's batch shape "
                         f"{tuple(Pm0.shape)}; give the operating points a trailing axis of "
                         "length 1") from None
    rhs = solver.right_hand_side(newton=solver.needs_newton, wind_varies=solver.has_wind)
    dv_arg = dv if solver.has_wind else None

    def f(x: Tensor) -> Tensor:
        return rhs(x, Pm, None, dv_arg)[0]

    batch = torch.broadcast_shapes(f(x0).shape[:-1], Pm.shape)
    x = x0.expand(*batch, x0.shape[-1]).clone()
    if solver.has_wind:
        _start_farm_at_its_equilibrium(solver, x, v_final.expand(batch))
    lo, hi, limited = _limit_mask(solver, x)
    pinned = torch.zeros_like(x, dtype=torch.bool)
    total = 0
    for _ in range(_ACTIVE_SET_PASSES):
        x, n_it = _newton(_pinned(f, pinned, x, hi, lo), x, tol, max_iter)
        total += n_it
        beyond = limited & ((x > hi) | (x < lo))
        # a pinned state whose rate points back inside leaves the limit
        rate = f(x)
        inward = pinned & (((x >= hi) & (rate < 0)) | ((x <= lo) & (rate > 0)))
        new_pinned = (pinned | beyond) & ~inward
        if bool((new_pinned == pinned).all()):
            break
        pinned = new_pinned
        x = torch.where(pinned, torch.where(x >= hi, hi, lo), x)  # start on the limits
    residual = f(x).abs().amax(-1)
    converged = residual <= tol
    spectrum = _max_real_eigenvalue(jacobian(_pinned(f, pinned, x, hi, lo), x))
    at_limit = pinned.clone()
    if solver.has_wind:
        beta = solver.state_names.index("wind.beta")
        at_limit[..., beta] = x[..., beta] >= solver.case.wind.beta_max * (1.0 - 1e-9)
    n_bad = int((~converged).sum())
    if n_bad:
        logger.warning("post_disturbance_equilibrium: %d of %d elements did not converge "
                       "(max |dx/dt| = %.3g)", n_bad, converged.numel(),
                       float(residual.detach().max()))
    wind_speed = (v_final.expand(batch) if solver.has_wind
                  else torch.zeros(batch, dtype=dtype, device=device))

    def out(v: Tensor) -> Tensor:
        return v.detach().to(out_dtype)

    return PostDisturbanceEquilibrium(
        x=out(x), state_names=solver.state_names, converged=converged,
        residual=out(residual), iterations=total, at_limit=at_limit,
        max_real_eigenvalue=out(spectrum), Pm=out(Pm.expand(batch)), wind_speed=out(wind_speed))


# --------------------------------------------------------------------------------------------
# critical clearing time
# --------------------------------------------------------------------------------------------


#: Instability classes of :meth:`CCTResult.instability_kind`, by ``turns_before_loss``.
FIRST_SWING, MULTI_SWING = "first-swing", "multi-swing"
#: :meth:`CCTResult.instability_kind`'s names, by ``min(turns_before_loss, 1) + 1`` (3: at rest).
_KINDS = ("stable at upper", FIRST_SWING, MULTI_SWING, "unstable at rest")


@dataclass(frozen=True)
class CCTResult:
    """Critical clearing times at two horizons; tensors have the loop's batch shape (...).

    Attributes
    ----------
    cct : Tensor, shape (...)
        Midpoint of the final bracket at the horizon ``t_after`` [s]; ``+inf`` where the machine
        survives a fault of ``upper`` (``stable_at_upper``); NaN where it is
        ``unstable_at_rest``.
    stable_at_upper : Tensor of bool, shape (...)
    unstable_at_rest : Tensor of bool, shape (...)
        The loop has no critical clearing time: its equilibrium is small-signal unstable (an
        eigenvalue with a positive real part) or it loses synchronism within ``t_longer`` after
        a zero-length fault.
    bracket : Tensor, shape (..., 2)
        ``(longest duration found stable, shortest found unstable)`` at ``t_after`` [s];
        ``(upper, inf)`` where stable at ``upper``; NaN where ``unstable_at_rest``.
    rounds : int
        Bisection rounds (batched post-fault simulations), the first (the grid over
        ``[0, upper]``) included.
    t_after, t_longer : float
        The two post-clearing horizons [s]: ``t_after`` decides :attr:`cct`, ``t_longer =
        t_after + t_check`` :attr:`cct_longer_horizon`.
    cct_longer_horizon : Tensor, shape (...)
        The critical clearing time with loss of synchronism judged over ``t_longer`` (same
        conventions as :attr:`cct`; ``+inf`` where a fault of ``upper`` is survived for
        ``t_longer``). A duration unstable within ``t_after`` is unstable within ``t_longer``,
        so it is at most :attr:`cct` up to the bracket width.
    bracket_longer_horizon : Tensor, shape (..., 2)
        The bracket of :attr:`cct_longer_horizon`.
    horizon_converged : Tensor of bool, shape (...)
        ``|cct - cct_longer_horizon| <= tol`` (the bracket width), or both ``+inf``: prolonging
        the horizon by ``t_check`` does not move the CCT. False where ``unstable_at_rest``.
        Where False, a slower (multi-swing) loss of synchronism sets in after ``t_after``:
        raise ``t_after``.
    turns_before_loss : Tensor of int64, shape (...)
        At the bracket's unstable end (the shortest duration found unstable within
        ``t_after``): how often δ turned back between clearing and the loss of synchronism,
        i.e. the sign changes of ``ω - 1`` (samples where ``ω = 1`` exactly take the sign
        before them); 0 where synchronism was lost during the fault itself. 0 is a first-swing
        loss, >= 1 a multi-swing one (:meth:`instability_kind`); -1 where no duration up to
        ``upper`` loses synchronism or the loop is ``unstable_at_rest``.
    """

    cct: Tensor
    stable_at_upper: Tensor
    unstable_at_rest: Tensor
    bracket: Tensor
    rounds: int
    t_after: float
    t_longer: float
    cct_longer_horizon: Tensor
    bracket_longer_horizon: Tensor
    horizon_converged: Tensor
    turns_before_loss: Tensor

    @property
    def first_swing(self) -> Tensor:
        """Bool (...): lost before the first backswing at the bracket's unstable end."""
        return self.turns_before_loss == 0

    @property
    def multi_swing(self) -> Tensor:
        """Bool (...): lost after one or more swings at the bracket's unstable end."""
        return self.turns_before_loss >= 1

    def instability_kind(self) -> np.ndarray | str:
        """The class of each element by name: an array of str of the batch shape (a str for a
        0-d batch), :data:`FIRST_SWING` (``"first-swing"``), :data:`MULTI_SWING`
        (``"multi-swing"``), ``"stable at upper"`` or ``"unstable at rest"``."""
        code = (self.turns_before_loss.clamp(max=1) + 1).where(~self.unstable_at_rest, 3)
        return np.array(_KINDS, dtype=object)[code.cpu().numpy()]


def _fault_on_trajectory(loop: ClosedLoop, upper: float, dt: float,
                         delta_limit: float) -> tuple[Tensor, Tensor]:
    """States (..., n_t, n) of a sustained fault from t = 0 on the grid k dt, covering
    ``upper``, and the time (...) each element loses synchronism during it (inf: never)."""
    n_steps = math.ceil(upper / dt - 1e-9) + 1
    t_end = n_steps * dt
    res = simulate(loop, Disturbance(fault_time=0.0, fault_duration=t_end + dt), t_end=t_end,
                   dt=dt, delta_limit=delta_limit, warn_diverged=False)
    return res.x, res.t_diverged


def _clearing_states(loop: ClosedLoop, traj: Tensor, tau: Tensor, dt: float) -> Tensor:
    """States at fault clearing after ``tau`` (m, ...) [s]: the recorded fault-on state at the
    grid point below, advanced by one classical RK4 step of length ``tau - k dt`` (< dt) with
    the fault on, i.e. the simulator's own integration with a last, shorter step."""
    solver = _solver_loop(loop)
    rhs = solver.right_hand_side(newton=True, wind_varies=False)
    k = torch.floor(tau / dt + 1e-9).clamp(max=traj.shape[-2] - 1).long()
    h = (tau - k.to(tau.dtype) * dt).unsqueeze(-1).double()  # (m, ..., 1)
    by_time = traj.movedim(-2, 0)  # (n_t, ..., n)
    idx = k.unsqueeze(-1).expand(*k.shape, traj.shape[-1])
    x = by_time.gather(0, idx).double()  # (m, ..., n)
    lo, hi = solver.state_bounds(x)
    pm, fault = solver.Pm, torch.ones((), dtype=x.dtype, device=x.device)
    k1 = rhs(x, pm, fault)[0]
    k2 = rhs(x + 0.5 * h * k1, pm, fault)[0]
    k3 = rhs(x + 0.5 * h * k2, pm, fault)[0]
    k4 = rhs(x + h * k3, pm, fault)[0]
    return (x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)).clamp(lo, hi).to(traj.dtype)


@dataclass(frozen=True)
class _PostFault:
    """Verdicts of the post-fault runs after clearing at ``tau`` (m, ...)."""

    lost: Tensor  #: (m, ...) bool: synchronism lost within t_after
    lost_longer: Tensor  #: (m, ...) bool: within t_longer
    turns: Tensor  #: (m, ...) int64: sign changes of ω - 1 before the loss


def _turns(t: Tensor, domega: Tensor, t_lost: Tensor) -> Tensor:
    """Sign changes of ``domega`` (..., n_t) on the samples before ``t_lost`` (...), a zero
    sample taking the sign of the last non-zero one before it."""
    s = torch.sign(domega) * (t < t_lost.unsqueeze(-1))  # samples from the loss on: 0
    pos = torch.arange(s.shape[-1], device=s.device).expand(s.shape)
    last = torch.where(s != 0, pos, torch.zeros_like(pos)).cummax(-1).values
    s = s.gather(-1, last)
    return ((s[..., 1:] * s[..., :-1]) < 0).sum(-1)


def _post_fault(loop: ClosedLoop, traj: Tensor, t_lost: Tensor, tau: Tensor, dt: float,
                n_after: int, n_longer: int, delta_limit: float) -> _PostFault:
    """One batched run of ``n_longer`` steps after clearing the fault at ``tau`` (m, ...);
    the verdict at ``t_after`` (``n_after`` steps) comes from the same run."""
    with torch.no_grad():
        x0 = _clearing_states(loop, traj, tau, dt)
        res = simulate(loop, None, t_end=n_longer * dt, dt=dt, x0=x0, delta_limit=delta_limit,
                       warn_diverged=False)
    during = tau >= t_lost  # lost before clearing
    # t_diverged is the end k dt of the step that left the limits
    lost = (res.t_diverged <= (n_after + 0.5) * dt) | during
    turns = torch.where(during, 0, _turns(res.t, res.domega, res.t_diverged))
    return _PostFault(lost=lost, lost_longer=res.diverged | during, turns=turns)


def _unstable_at_rest(loop: ClosedLoop) -> Tensor:
    """Where the equilibrium itself is small-signal unstable (an eigenvalue of the
    linearisation with real part > 1e-6 1/s), shape (...)."""
    x0 = loop.initial_state()
    A = jacobian(lambda x: loop(x)[0], x0)
    return torch.linalg.eigvals(A).real.amax(-1) > 1e-6


@dataclass(frozen=True)
class _Bracket:
    """One horizon's search state, shape (...): ``(lo, hi)`` and the turns before the loss at
    ``hi``."""

    lo: Tensor
    hi: Tensor
    turns: Tensor

    @staticmethod
    def unbounded(batch: torch.Size, dtype: torch.dtype, device: torch.device) -> _Bracket:
        inf = torch.full(batch, math.inf, dtype=dtype, device=device)
        return _Bracket(lo=-inf, hi=inf, turns=torch.full(batch, -1, device=device))

    def refined(self, tau: Tensor, lost: Tensor, turns: Tensor) -> _Bracket:
        """The bracket after runs at ``tau`` (m, ...) with the verdicts ``lost`` and the
        ``turns`` (m, ...): ``hi`` the shortest duration found unstable, ``lo`` the longest
        stable one below it; durations outside ``(lo, hi)`` are not used."""
        inside = (tau > self.lo) & (tau < self.hi)
        hi, i_hi = torch.where(inside & lost, tau, math.inf).min(0)
        new_hi = hi < self.hi
        hi = torch.where(new_hi, hi, self.hi)
        lo = torch.where(inside & ~lost & (tau < hi), tau, -math.inf).amax(0)
        at_hi = turns.gather(0, i_hi.unsqueeze(0)).squeeze(0)
        return _Bracket(lo=torch.maximum(lo, self.lo), hi=hi,
                        turns=torch.where(new_hi, at_hi, self.turns))

    def closed_at(self, upper: float, where: Tensor) -> _Bracket:
        """``(upper, upper)`` where ``where``: no search beyond ``upper``."""
        up = torch.full_like(self.lo, upper)
        return replace(self, lo=torch.where(where, up, self.lo), hi=torch.where(where, up,
                                                                               self.hi))

    def open(self, tol: float, done: Tensor) -> Tensor:
        """Where the bracket is still wider than ``tol`` (elements not ``done``), (...)."""
        return ~done & (self.hi - self.lo > tol)


def _durations(primary: _Bracket, longer: _Bracket, need: Tensor, need_longer: Tensor,
               n: int) -> Tensor:
    """The ``n`` durations (n, ...) of a round: evenly inside the one bracket that needs
    refining (the longer horizon's where both do and coincide), or ``n // 2`` inside the
    primary and ``n - n // 2`` inside the longer horizon's where both do and differ."""
    def inside(b: _Bracket, k: int) -> Tensor:
        frac = torch.arange(1, k + 1, dtype=b.lo.dtype, device=b.lo.device) / (k + 1)
        frac = frac.reshape(-1, *([1] * b.lo.ndim))
        return b.lo + frac * (b.hi - b.lo)

    one = torch.where(need_longer, inside(longer, n), inside(primary, n))
    split = need & need_longer & ((primary.lo != longer.lo) | (primary.hi != longer.hi))
    both = torch.cat([inside(primary, n // 2), inside(longer, n - n // 2)], 0)
    return torch.where(split, both, one)


def _whole_steps(value: float, name: str, dt: float, least: int) -> int:
    steps = value / dt
    if abs(steps - round(steps)) > 1e-9 * max(1.0, steps) or round(steps) < least:
        raise ValueError(f"{name} must be a whole number (at least {least}) of steps dt, got "
                         f"{name}={value!r} s and dt={dt!r} s ({name} / dt = {steps:g})")
    return round(steps)


def critical_clearing_time(loop: ClosedLoop, *, upper: float = 1.0, tol: float = 1e-3,
                           n_per_round: int = 8, t_after: float = 10.0, t_check: float = 5.0,
                           dt: float = 0.005, delta_limit: float = math.pi,
                           max_seconds: float | None = 600.0) -> CCTResult:
    """Critical clearing time of a three-phase fault at bus m, by batched bisection, with a
    check of its horizon.

    The fault (reactance ``Network.X_fault``) is applied to the closed loop at rest at its
    equilibrium and cleared after ``tau`` without a line trip (the post-fault network is the
    pre-fault one, as :class:`~powersys.simulate.Disturbance`'s fault). The machine loses
    synchronism when, within ``t_after`` seconds after clearing, :func:`simulate` flags the
    element: ``|δ - δ0| > delta_limit`` (default π rad: the rotor has slipped a pole; for the
    classical model any trajectory beyond the unstable equilibrium ``π - δ0`` goes on to do so),
    ``|ω - 1| > 0.1`` pu, a non-finite state or a failed network solution; or when the
    sustained fault is flagged at or before ``tau``. The critical clearing time is the boundary
    between stable and unstable durations (Kundur 1994 §13.1).

    **Horizon.** A first-swing loss shows within about a second of clearing, but a multi-swing
    one (a growing oscillation, the exciter driven between its ceilings) may take many swings:
    3 s cut the study's CPSS CCT at 12 m/s short by 4 ms (``docs/ga_metrics.md``). Hence the
    default ``t_after = 10`` s, and every post-fault run goes on to ``t_longer = t_after +
    t_check`` (15 s): the same runs decide a second CCT, :attr:`CCTResult.cct_longer_horizon`,
    with loss of synchronism judged over ``t_longer``, and
    :attr:`CCTResult.horizon_converged` says where the two agree within ``tol``.

    **Instability class.** At the shortest duration found unstable (the bracket's upper end),
    :attr:`CCTResult.turns_before_loss` counts how often δ turned back (sign changes of
    ``ω - 1``) between clearing and the loss: none is a *first-swing* loss (δ - δ0 runs away
    without a backswing), one or more a *multi-swing* loss.

    **Search.** One simulation of a sustained fault (``upper`` seconds, step ``dt``) records the
    fault-on trajectory; the state at clearing after any ``tau`` is its grid state below ``tau``
    advanced by one shorter RK4 step, so ``tau`` is not tied to the grid. Round 1 simulates
    ``n_per_round`` durations evenly spaced on ``[0, upper]`` (0 and ``upper`` included); each
    later round ``n_per_round`` durations inside the brackets: all inside one horizon's bracket
    where only that one is wider than ``tol`` or the two coincide (always, where the horizon
    has converged), half inside each where they differ. Each round is ONE batched post-fault
    :func:`simulate` call of ``t_longer`` for all durations and all operating points
    (durations on a leading batch axis). A bracket is (the longest duration below its shortest
    unstable one, that unstable one), so its width shrinks by ``n_per_round + 1`` per round
    (``n_per_round // 2 + 1`` while the horizons disagree) until it is at most ``tol``.

    Parameters
    ----------
    loop : ClosedLoop
        Plant and controllers, batch shape (...).
    upper : float
        Longest fault duration tried [s], at most :data:`MAX_CCT_UPPER` (10 s). Where a fault
        of ``upper`` is survived the result is ``cct = +inf`` with ``stable_at_upper`` True (a
        bound, not a value: raise ``upper``).
    tol : float
        Final bracket width [s] (1 ms), at both horizons; at least 16 times the loop dtype's
        resolution at ``upper`` (``16 eps upper``: 3.6e-15 s in float64, 1.9e-6 s in float32
        for 1 s). Also the tolerance of :attr:`CCTResult.horizon_converged`.
    n_per_round : int
        Durations simulated per round, >= 2.
    t_after : float
        Horizon after clearing that decides :attr:`CCTResult.cct` [s] (10 s; formerly 3 s,
        which misses multi-swing losses); a whole number (>= 2) of steps ``dt``.
    t_check : float
        How much longer the horizon of :attr:`CCTResult.cct_longer_horizon` is [s] (5 s); a
        whole number (>= 1) of steps ``dt``. Every round simulates ``t_after + t_check``.
    dt : float
        Integration step [s].
    delta_limit : float
        Loss-of-synchronism threshold on ``|δ - δ0|`` [rad], in (0, 2π].
    max_seconds : float or None
        Wall-clock budget [s] (10 minutes): checked after every round from the second on, a
        search that has run longer stops with ``TimeoutError`` stating the bracket reached.
        None: no budget.

    Returns
    -------
    CCTResult

    Raises
    ------
    ValueError
        ``upper``, ``tol``, ``t_after``, ``t_check``, ``dt``, ``delta_limit`` or
        ``max_seconds`` not finite and positive, ``upper`` above :data:`MAX_CCT_UPPER`,
        ``n_per_round`` < 2, ``tol >= upper``, ``tol`` below the dtype's resolution (see
        ``tol``), or ``t_after`` or ``t_check`` not a whole number of steps ``dt``. (A loop
        that is unstable without a fault is not an error: those elements are flagged
        ``unstable_at_rest`` with a NaN CCT and a ``RuntimeWarning``.)
    TimeoutError
        The search took longer than ``max_seconds``.
    """
    upper, tol, t_after, t_check, dt, delta_limit = (
        real_in_range(v, n, 0.0, None, low_open=True) for n, v in (
            ("upper", upper), ("tol", tol), ("t_after", t_after), ("t_check", t_check),
            ("dt", dt), ("delta_limit", delta_limit)))
    if delta_limit > 2 * math.pi:
        raise ValueError(f"delta_limit must be in (0, 2 pi], got {delta_limit!r}")
    if isinstance(n_per_round, bool) or not isinstance(n_per_round, int) or n_per_round < 2:
        raise ValueError(f"n_per_round must be an int >= 2, got {n_per_round!r}")
    if upper > MAX_CCT_UPPER:
        raise ValueError(f"upper must be at most {MAX_CCT_UPPER:g} s (MAX_CCT_UPPER: protection "
                         f"clears faults within seconds), got {upper!r}")
    if max_seconds is not None:
        max_seconds = real_in_range(max_seconds, "max_seconds", 0.0, None, low_open=True)
    if tol >= upper:
        raise ValueError(f"tol ({tol}) must be below upper ({upper})")
    n_after = _whole_steps(t_after, "t_after", dt, 2)
    n_longer = n_after + _whole_steps(t_check, "t_check", dt, 1)
    if not isinstance(loop, ClosedLoop):
        raise TypeError(f"loop must be a ClosedLoop, got {type(loop).__name__}")
    _check_system_tensors(loop)
    dtype = loop.initial_state().dtype
    resolution = torch.finfo(dtype).eps * upper
    if tol < _CCT_TOL_ULPS * resolution:
        raise ValueError(
            f"tol ({tol!r} s) is below the resolution of the loop's {dtype} at upper = "
            f"{upper!r} s ({resolution:.3g} s): the bracket could not shrink to it; use "
            f"tol >= {_CCT_TOL_ULPS * resolution:.3g} s")
    start = time.monotonic()
    at_rest = _unstable_at_rest(loop)
    with torch.no_grad():
        traj, t_lost = _fault_on_trajectory(loop, upper, dt, delta_limit)
    batch, dtype, device = traj.shape[:-2], traj.dtype, traj.device

    def run(tau: Tensor) -> _PostFault:
        return _post_fault(loop, traj, t_lost, tau, dt, n_after, n_longer, delta_limit)

    # round 1: a grid on [0, upper]
    frac = torch.linspace(0.0, 1.0, n_per_round, dtype=dtype, device=device)
    tau = (upper * frac).reshape(-1, *([1] * len(batch))).expand(n_per_round, *batch)
    runs = run(tau)
    at_rest = at_rest.expand(batch) | runs.lost_longer[0]
    # an element without a CCT takes no part in the search (as if stable at upper) and is NaN
    primary = _Bracket.unbounded(batch, dtype, device).refined(tau, runs.lost & ~at_rest,
                                                               runs.turns)
    longer = _Bracket.unbounded(batch, dtype, device).refined(tau, runs.lost_longer & ~at_rest,
                                                              runs.turns)
    stable_at_upper, stable_longer = torch.isinf(primary.hi), torch.isinf(longer.hi)
    primary = primary.closed_at(upper, stable_at_upper)
    longer = longer.closed_at(upper, stable_longer)
    rounds = 1
    while True:
        need, need_longer = primary.open(tol, stable_at_upper), longer.open(tol, stable_longer)
        if not bool((need | need_longer).any()):
            break
        tau = _durations(primary, longer, need, need_longer, n_per_round)
        runs = run(tau)
        primary = primary.refined(tau, runs.lost, runs.turns)
        longer = longer.refined(tau, runs.lost_longer, runs.turns)
        rounds += 1
        elapsed = time.monotonic() - start
        if max_seconds is not None and elapsed > max_seconds:
            width = max(float(torch.where(done, 0.0, b.hi - b.lo).max())
                        for b, done in ((primary, stable_at_upper), (longer, stable_longer)))
            raise TimeoutError(
                f"critical_clearing_time ran {elapsed:.0f} s, beyond max_seconds={max_seconds:g}, "
                f"after {rounds} rounds with brackets up to {width:.3g} s wide (tol={tol:g}); "
                "raise max_seconds, coarsen tol or shrink the batch")
    nan = torch.full_like(primary.lo, math.nan)

    def final(b: _Bracket, stable: Tensor) -> tuple[Tensor, Tensor]:
        hi = torch.where(stable, math.inf, b.hi)
        cct = torch.where(stable, math.inf, 0.5 * (b.lo + b.hi)).where(~at_rest, nan)
        return cct, torch.stack([b.lo, hi], -1).where(~at_rest.unsqueeze(-1), nan.unsqueeze(-1))

    cct, bracket = final(primary, stable_at_upper)
    cct_longer, bracket_longer = final(longer, stable_longer)
    converged = ((cct - cct_longer).abs() <= tol) | (torch.isinf(cct) & torch.isinf(cct_longer))
    turns = torch.where(stable_at_upper | at_rest, -1, primary.turns)
    if bool(at_rest.any()):
        warnings.warn(f"critical_clearing_time: {int(at_rest.sum())} of {at_rest.numel()} "
                      "systems are unstable without a fault (no CCT; NaN, see "
                      "unstable_at_rest)", RuntimeWarning, stacklevel=2)
    n_moved = int((~converged & ~at_rest).sum())
    if n_moved:
        logger.warning("critical_clearing_time: %d of %d CCTs move by more than tol = %g s "
                       "from t_after = %g s to %g s (horizon_converged False): raise t_after",
                       n_moved, cct.numel(), tol, t_after, t_after + t_check)
    logger.debug("critical_clearing_time: %d rounds for %d operating points", rounds,
                 cct.numel())
    return CCTResult(cct=cct, stable_at_upper=stable_at_upper & ~at_rest,
                     unstable_at_rest=at_rest, bracket=bracket, rounds=rounds,
                     t_after=t_after, t_longer=t_after + t_check, cct_longer_horizon=cct_longer,
                     bracket_longer_horizon=bracket_longer, horizon_converged=converged,
                     turns_before_loss=turns)
