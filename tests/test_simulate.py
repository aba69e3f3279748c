"""The batched RK4 simulator (powersys.simulate).

References: the exact step response of the linearised model (matrix exponential), an adaptive
high-order integrator (scipy's DOP853 at rtol 1e-10) on the same right-hand side integrated
piecewise between switching instants, the convergence order of RK4 (error / 16 when dt / 2),
finite differences for gradients, and single-element runs for batching.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
import torch
from scipy.integrate import solve_ivp

from powersys import (
    ClosedLoop,
    Disturbance,
    Exciter,
    LeadLag,
    StudyCase,
    WindFarm,
    linearize,
    operating_point,
    simulate,
    standard_disturbances,
)
from powersys.metrics import itae
from powersys.simulate import _first_cause

CASE = StudyCase()
NO_FARM = CASE.without_wind()


# ---------------------------------------------------------------------------------------------
# small-signal response = linear model
# ---------------------------------------------------------------------------------------------


def _linear_step_response(A: np.ndarray, b: np.ndarray, dt: float, n: int) -> np.ndarray:
    """Exact response x(k dt) of dx/dt = A x + b (x(0) = 0) by the matrix exponential."""
    m = A.shape[0]
    aug = np.zeros((m + 1, m + 1))
    aug[:m, :m], aug[:m, m] = A, b
    phi = scipy.linalg.expm(aug * dt)
    z = np.zeros(m + 1)
    z[m] = 1.0
    out = [z[:m].copy()]
    for _ in range(n):
        z = phi @ z
        out.append(z[:m].copy())
    return np.stack(out)


def test_small_pm_step_matches_the_linear_model():
    """Δx of the nonlinear model after a P_m step -> the linear response, with an error that is
    quadratic in the step (so the linear model is the exact first-order term)."""
    op = operating_point(CASE, P=0.5, Vt=1.0, wind_speed=12.0)  # a stable case (EM mode -0.19)
    lin = linearize(CASE, op)
    A = lin.A.numpy()
    assert np.linalg.eigvals(A).real.max() <= 1e-12
    steps = (1e-2, 1e-3, 1e-4)
    dist = [Disturbance(pm_step=s, pm_time=0.0) for s in steps]
    dt, t_end = 0.005, 2.0
    res = simulate(ClosedLoop(op), dist, t_end=t_end, dt=dt)
    assert res.x.shape == (3, 401, ClosedLoop(op).n_states) and not res.diverged.any()
    dx = (res.x - op.x0).numpy()
    M = CASE.generator.M
    b = np.zeros(A.shape[0])
    b[1] = 1.0 / M  # the P_m input column: e_omega / M
    unit = _linear_step_response(A, b, dt, 400)
    rel = []
    for i, s in enumerate(steps):
        lin_x = s * unit
        err = np.abs(dx[i, :, :4] - lin_x[:, :4]).max(0)
        peak = np.abs(lin_x[:, :4]).max(0)
        rel.append(err / peak)
    rel = np.array(rel)  # (step, state) for δ, ω, E'q, E_fd
    assert rel[2].max() < 1e-3, rel  # 1e-4 pu step: within 1e-3 of the peak
    # the deviation from the linear model is second order: x10 step -> x10 relative error
    ratio = rel[0] / rel[1]
    assert np.all((ratio > 8) & (ratio < 12)), ratio
    ratio = rel[1] / rel[2]
    assert np.all((ratio > 8) & (ratio < 12)), ratio


# ---------------------------------------------------------------------------------------------
# RK4 against an adaptive reference on a fault: convergence order 4
# ---------------------------------------------------------------------------------------------

FAULT_T, FAULT_D, T_END = 0.1, 0.1, 0.4


def _reference_fault_run(op, grid):
    """DOP853 (rtol 1e-10, atol 1e-12) on the torch rhs, piecewise over fault-off/on/off."""
    loop = ClosedLoop(op, network_iterations=8)  # cold-started, converged network every call

    def rhs(fault):
        def f(t, x):
            with torch.no_grad():
                dx, _ = loop(torch.from_numpy(x), 0.0, fault, 0.0, force_newton=True)
            return dx.numpy()
        return f

    x = op.x0.numpy()
    ref = {}
    for a, b, fault in ((0.0, FAULT_T, 0.0), (FAULT_T, FAULT_T + FAULT_D, 1.0),
                        (FAULT_T + FAULT_D, T_END, 0.0)):
        t_eval = grid[(grid >= a - 1e-12) & (grid <= b + 1e-12)]
        sol = solve_ivp(rhs(fault), (a, b), x, method="DOP853", rtol=1e-10, atol=1e-12,
                        t_eval=t_eval)
        assert sol.success
        for i, t in enumerate(sol.t):
            ref[round(float(t), 9)] = sol.y[:, i]
        x = sol.y[:, -1]
    return np.stack([ref[round(float(t), 9)] for t in grid])


def test_rk4_converges_with_fourth_order_to_an_adaptive_reference_on_a_fault():
    # Wide exciter ceilings keep the right-hand side smooth between the switching instants (the
    # condition for RK4's order; the limiter's kinks are a separate matter, see below). The
    # legacy constant-power farm for the same reason: the default farm's circular current limit
    # sqrt(I_max^2 - I_q^2) is not Lipschitz where the reactive current saturates in the fault,
    # which costs RK4 its order there (docs/wind.md).
    case = StudyCase(exciter=Exciter(Efd_min=-1e3, Efd_max=1e3),
                     wind=WindFarm(grid_side=False))
    op = operating_point(case, P=0.5, Vt=1.0, wind_speed=12.0)
    grid = np.round(np.arange(0.0, T_END + 1e-9, 0.01), 9)
    ref = _reference_fault_run(op, grid)
    dist = Disturbance(fault_time=FAULT_T, fault_duration=FAULT_D)
    errors = []
    for dt in (0.01, 0.005, 0.0025):
        res = simulate(ClosedLoop(op), dist, t_end=T_END, dt=dt)
        assert not bool(res.diverged)
        k = int(round(0.01 / dt))
        x = res.x[::k].numpy()
        assert x.shape[0] == grid.size
        errors.append(np.abs(x[:, :2] - ref[:, :2]).max(0))  # δ, ω
    errors = np.array(errors)
    # the fault really is a large disturbance (not a test on a flat trajectory)
    assert np.ptp(ref[:, 1]) > 5e-3 and res.Vm.min() < 0.02
    for k in range(2):
        ratio = errors[k] / errors[k + 1]
        assert np.all((ratio > 13) & (ratio < 20)), (errors, ratio)
    # at the default step the error is ~ C dt^4 with C from the coarse step
    assert np.all(errors[1] < 1e-6), errors


def test_exciter_ceiling_holds_during_a_fault():
    op = operating_point(CASE, P=0.5, Vt=1.0, wind_speed=12.0)
    res = simulate(ClosedLoop(op), Disturbance(fault_time=0.1, fault_duration=0.1),
                   t_end=0.3, dt=0.005)
    efd = res["Efd"]
    assert float(efd.max()) >= CASE.exciter.Efd_max - 1e-9  # the ceiling is reached ...
    assert float(efd.max()) <= CASE.exciter.Efd_max + 1e-9  # ... and never exceeded


@pytest.mark.slow
def test_fault_with_exciter_limits_is_accurate_at_the_default_step():
    op = operating_point(CASE, P=0.5, Vt=1.0, wind_speed=12.0)
    grid = np.round(np.arange(0.0, T_END + 1e-9, 0.01), 9)
    ref = _reference_fault_run(op, grid)
    res = simulate(ClosedLoop(op), Disturbance(fault_time=FAULT_T, fault_duration=FAULT_D),
                   t_end=T_END, dt=0.005)
    err = np.abs(res.x[::2, 0].numpy() - ref[:, 0]).max()
    # first order across the limiter's switching: error ~ |dE_fd/dt| dt^2 / T'd0 ... ~ 1e-3
    assert err < 2e-3, err


# ---------------------------------------------------------------------------------------------
# divergence, batching, precision
# ---------------------------------------------------------------------------------------------


def test_divergence_is_flagged_per_batch_element():
    op = operating_point(NO_FARM, P=torch.tensor([0.5, 0.5, 0.5]), Vt=1.0)
    small = Disturbance(pm_step=0.01, pm_time=0.1)
    huge = Disturbance(pm_step=3.0, pm_time=0.1)
    res = simulate(ClosedLoop(op), [small, huge, small], t_end=2.0, dt=0.01)
    assert res.diverged.tolist() == [False, True, False]
    assert math.isinf(res.t_diverged[0]) and math.isinf(res.t_diverged[2])
    assert 0.1 < float(res.t_diverged[1]) < 2.0
    assert torch.isfinite(res.x).all()  # the lost element is frozen, not NaN
    # the lost element is frozen after the flag
    k = int(round(float(res.t_diverged[1]) / 0.01))
    assert torch.all(res.x[1, k:] == res.x[1, k])
    # the others are exactly what they are when simulated alone
    alone = simulate(ClosedLoop(operating_point(NO_FARM, P=0.5, Vt=1.0)), small, t_end=2.0,
                     dt=0.01)
    for i in (0, 2):
        torch.testing.assert_close(res.x[i], alone.x, rtol=0, atol=1e-12)


def test_first_violation_names_the_state_that_left_its_limit_first(caplog):
    op = operating_point(NO_FARM, P=torch.tensor([0.5, 0.5, 0.5]), Vt=1.0)
    small = Disturbance(pm_step=0.01, pm_time=0.1)
    huge = Disturbance(pm_step=3.0, pm_time=0.1)
    loop = ClosedLoop(op)
    with caplog.at_level("WARNING", logger="powersys.simulate"):
        res = simulate(loop, [small, huge, small], t_end=2.0, dt=0.01)
    assert "first violation: delta 1" in caplog.text
    assert res.first_violation.dtype == torch.int64
    assert res.violation_names().tolist() == ["", "delta", ""]
    assert res.first_violation.tolist() == [-1, loop.state_index["delta"], -1]
    # a tight speed limit is crossed before the angle limit: then omega is named
    tight = simulate(loop, [small, huge, small], t_end=2.0, dt=0.01, omega_limit=0.002,
                     warn_diverged=False)
    assert tight.violation_names().tolist() == ["", "omega", ""]
    assert float(tight.t_diverged[1]) < float(res.t_diverged[1])
    # the unflagged trajectory confirms it: at the flagged step the speed is beyond 0.002 pu,
    # the angle within its limit, and one step earlier both were within
    free = simulate(loop, huge, t_end=2.0, dt=0.01, delta_limit=1e3, omega_limit=1e3,
                    warn_diverged=False)
    k = int(round(float(tight.t_diverged[1]) / 0.01))
    domega, ddelta = free.domega[1].abs(), (free["delta"][1] - op.delta0[1]).abs()
    assert float(domega[k]) > 0.002 >= float(domega[k - 1])
    assert float(ddelta[k]) < math.pi
    # a single element: a name, not an array
    one = simulate(ClosedLoop(operating_point(NO_FARM, P=0.5, Vt=1.0)), huge, t_end=1.0,
                   dt=0.01, warn_diverged=False)
    assert one.violation_names() == "delta"


def test_first_cause_rules():
    """The cause of a step: the state furthest beyond its limit relative to it, a non-finite
    state before any finite one, the first state on a tie, the network where no state is
    beyond its limit."""
    limit = torch.tensor([1.0, 0.1, torch.finfo(torch.float64).max], dtype=torch.float64)
    dev = torch.tensor([[2.0, 0.15, 0.0],      # 2x beyond vs 1.5x: state 0
                        [1.2, 0.5, 0.0],       # 1.2x vs 5x: state 1
                        [5.0, math.nan, 0.0],  # NaN first
                        [0.5, 0.05, math.inf],  # an unlimited state gone infinite
                        [2.0, 0.2, 0.0],       # a tie: the first
                        [0.5, 0.05, 1e300]],   # all within: the network (n_states)
                       dtype=torch.float64)
    assert _first_cause(dev, limit, dev <= limit).tolist() == [0, 1, 1, 2, 0, 3]


def test_batch_shapes_of_operating_points_and_disturbances():
    P = torch.tensor([0.4, 0.5, 0.6], dtype=torch.float64)
    d1 = Disturbance(pm_step_frac=0.1, pm_time=0.05, name="pm")
    d2 = Disturbance(pm_step=-0.02, pm_time=0.1, name="pm_down")
    one = simulate(ClosedLoop(operating_point(NO_FARM, P=P)), d1, t_end=0.3, dt=0.01)
    assert one.x.shape == (3, 31, 5) and one.Pe.shape == (3, 31) and one.t.shape == (31,)
    assert one.diverged.shape == (3,)
    two = simulate(ClosedLoop(operating_point(NO_FARM, P=P[:, None])), [d1, d2], t_end=0.3,
                   dt=0.01)
    assert two.x.shape == (3, 2, 31, 5) and two.Vt.shape == (3, 2, 31)
    assert two.diverged.shape == (3, 2)
    torch.testing.assert_close(two.x[:, 0], one.x, rtol=0, atol=1e-13)
    single = simulate(ClosedLoop(operating_point(NO_FARM, P=0.6)), d2, t_end=0.3, dt=0.01)
    torch.testing.assert_close(two.x[2, 1], single.x, rtol=0, atol=1e-13)
    # pm_step_frac scales with each operating point's P_m: +10 % of 0.4, 0.5, 0.6 equals three
    # absolute steps paired element-wise with the three operating points
    absolute = [Disturbance(pm_step=0.1 * float(p), pm_time=0.05) for p in P]
    paired = simulate(ClosedLoop(operating_point(NO_FARM, P=P)), absolute, t_end=0.3, dt=0.01)
    assert paired.x.shape == (3, 31, 5)
    torch.testing.assert_close(paired.x, one.x, rtol=0, atol=1e-13)
    # record_every keeps every k-th sample of the same trajectory
    sparse = simulate(ClosedLoop(operating_point(NO_FARM, P=P)), d1, t_end=0.3, dt=0.01,
                      record_every=3)
    torch.testing.assert_close(sparse.x, one.x[:, ::3], rtol=0, atol=1e-13)
    assert sparse.t.tolist() == pytest.approx(one.t[::3].tolist())


def test_equilibrium_is_a_fixed_point_of_the_simulator():
    op = operating_point(CASE, P=0.9, Vt=1.0, wind_speed=torch.tensor([8.0, 12.0, 18.0]))
    res = simulate(ClosedLoop(op), None, t_end=0.5, dt=0.01)
    assert res.x.shape == (3, 51, ClosedLoop(op).n_states)
    # the AVR-only case is unstable at P = 0.9, so rounding grows slowly: still ~ 1e-12
    torch.testing.assert_close(res.x, op.x0[:, None, :].expand_as(res.x), rtol=0, atol=1e-10)
    torch.testing.assert_close(res.Pe, op.P[:, None].expand_as(res.Pe), rtol=0, atol=1e-10)


def test_float32_runs_and_stays_close_to_float64():
    op = operating_point(CASE, P=0.5, Vt=1.0, wind_speed=12.0)
    dist = [Disturbance(pm_step_frac=0.1, pm_time=0.1), Disturbance(fault_time=0.1)]
    r64 = simulate(ClosedLoop(op), dist, t_end=1.0, dt=0.01)
    r32 = simulate(ClosedLoop(op.to(torch.float32)), dist, t_end=1.0, dt=0.01)
    assert r32.x.dtype == torch.float32 and r32.t.dtype == torch.float32
    assert not r32.diverged.any() and torch.isfinite(r32.x).all()
    for name, atol in (("delta", 5e-5), ("omega", 1e-6), ("Eq_p", 1e-5)):
        torch.testing.assert_close(r32[name].double(), r64[name], rtol=0, atol=atol, msg=name)


# ---------------------------------------------------------------------------------------------
# input checking
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def small_loop():
    return ClosedLoop(operating_point(NO_FARM, P=0.5, Vt=1.0))


def test_switching_time_off_the_grid_warns(small_loop):
    with pytest.warns(UserWarning, match="not a multiple of dt"):
        simulate(small_loop, Disturbance(pm_step=0.01, pm_time=0.0123), t_end=0.05, dt=0.01)
    with pytest.warns(UserWarning, match="not a multiple of dt"):
        simulate(small_loop, Disturbance(fault_time=0.02, fault_duration=0.015), t_end=0.05,
                 dt=0.01)


@pytest.mark.parametrize("dt", [0.0, -0.01, math.nan, math.inf])
def test_bad_step_raises_naming_dt(small_loop, dt):
    with pytest.raises(ValueError, match="dt"):
        simulate(small_loop, None, t_end=0.1, dt=dt)


def test_bad_inputs_raise_naming_the_argument(small_loop):
    with pytest.raises(ValueError, match="t_end"):
        simulate(small_loop, None, t_end=0.001, dt=0.01)
    with pytest.raises(ValueError, match="record_every"):
        simulate(small_loop, None, t_end=0.1, dt=0.01, record_every=0)
    with pytest.raises(ValueError, match="x0"):
        x0 = small_loop.initial_state().clone()
        x0[0] = math.nan
        simulate(small_loop, None, t_end=0.1, dt=0.01, x0=x0)
    with pytest.raises(TypeError, match="disturbance"):
        simulate(small_loop, "pm_step", t_end=0.1, dt=0.01)
    with pytest.raises(TypeError, match="disturbance"):
        simulate(small_loop, [], t_end=0.1, dt=0.01)
    with pytest.raises(ValueError, match="fault_duration"):
        Disturbance(fault_time=0.1, fault_duration=0.0)


def test_mismatched_disturbance_batch_raises():
    loop = ClosedLoop(operating_point(NO_FARM, P=torch.tensor([0.4, 0.5, 0.6])))
    d = standard_disturbances(0.05)
    with pytest.raises(ValueError, match="disturbances"):
        simulate(loop, [d["pm_step"], d["fault"]], t_end=0.1, dt=0.01)


# ---------------------------------------------------------------------------------------------
# gradients through the simulation
# ---------------------------------------------------------------------------------------------


def test_gradient_of_itae_wrt_a_leadlag_gain_matches_finite_differences():
    op = operating_point(NO_FARM, P=0.9, Vt=1.0)
    dist = Disturbance(pm_step_frac=0.1, pm_time=0.1)

    def loss(K: torch.Tensor) -> torch.Tensor:
        ll = LeadLag(K=K, Tw=12.0, T1=0.4, T2=0.1, T3=0.3, T4=0.1, trainable=())
        res = simulate(ClosedLoop(op, tcsc=ll), dist, t_end=1.0, dt=0.01)
        assert not bool(res.diverged)
        return itae(res.t, res.domega)

    K = torch.tensor(0.5, dtype=torch.float64, requires_grad=True)
    J = loss(K)
    (g,) = torch.autograd.grad(J, K)
    assert torch.isfinite(g) and abs(float(g)) > 0
    h = 1e-5
    with torch.no_grad():
        fd = (loss(K + h) - loss(K - h)) / (2 * h)
    assert float(g) == pytest.approx(float(fd), rel=1e-5)
    # and a trainable nn.Parameter gain gets the same gradient through .backward()
    ll = LeadLag(K=0.5, Tw=12.0, T1=0.4, T2=0.1, T3=0.3, T4=0.1)
    res = simulate(ClosedLoop(op, tcsc=ll), dist, t_end=1.0, dt=0.01)
    itae(res.t, res.domega).backward()
    assert float(ll.K.grad) == pytest.approx(float(g), rel=1e-10)


@pytest.mark.slow
def test_compiled_loop_reports_the_first_violation_and_the_farm_trip_as_eager():
    """``compile=True`` with the SCIG farm's protection (about 2-3 minutes of cold compilation
    on 2 cores, hence ``-m slow``): the same trajectories, first violations and trips as the
    eager loop; one element trips on overspeed, one on undervoltage and then loses
    synchronism, one rides through."""
    from powersys import SCIGFarm
    from powersys.scig import SCIGTrip

    op = operating_point(StudyCase(wind=SCIGFarm()), P=torch.tensor([0.3, 0.3, 0.5]), Vt=1.0,
                         wind_speed=torch.tensor([20.0, 20.0, 18.0]))
    dist = [Disturbance(fault_time=0.1, fault_duration=f) for f in (0.1, 0.35, 0.3)]
    kwargs = dict(t_end=1.0, dt=0.005, warn_diverged=False,
                  farm_trip=SCIGTrip(undervoltage=((0.6, 0.4),), overspeed_slip=0.1))
    with torch.no_grad():
        eager = simulate(ClosedLoop(op), dist, **kwargs)
        compiled = simulate(ClosedLoop(op), dist, compile=True, **kwargs)
    assert eager.violation_names().tolist() == ["", "", "delta"]
    assert eager.farm_trip_names().tolist() == ["", "overspeed", "undervoltage"]
    assert eager.t_farm_trip[2].item() == pytest.approx(0.5, abs=1e-9)
    for name in ("first_violation", "farm_trip", "diverged"):
        assert torch.equal(getattr(compiled, name), getattr(eager, name)), name
    torch.testing.assert_close(compiled.t_farm_trip, eager.t_farm_trip, rtol=0, atol=1e-12)
    torch.testing.assert_close(compiled.t_diverged, eager.t_diverged, rtol=0, atol=1e-12)
    torch.testing.assert_close(compiled.x, eager.x, rtol=0, atol=1e-10)
    torch.testing.assert_close(compiled.P_farm, eager.P_farm, rtol=0, atol=1e-10)
