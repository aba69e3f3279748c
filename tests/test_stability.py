"""Post-disturbance equilibrium and critical clearing time (powersys.stability), and the
Disturbance's onset and time validation.

References:
* the end of a long simulation (:func:`powersys.simulate`, 60 s), extrapolated by Aitken's
  Δ² process over its last three 10-s samples to remove the slowest mode (the lead-lag's 12 s
  washout, which still leaves ~1e-5 at 60 s); RK4's fixed points are exactly the equilibria
  of the right-hand side, so the step does not bias the end point;
* the steady-state power-angle curve of a salient-pole machine with a constant field
  (Kundur 1994 ch. 3, with ``E_q = E_fd``), solved by ``scipy.optimize.brentq``, for an
  exciter on its ceiling;
* the equal-area criterion for a classical machine with ``P_e = 0`` during the fault and the
  pre-fault network after clearing (Kundur 1994 §13.1):
  ``δ_cr = arccos[(π - 2δ0) sin δ0 - cos δ0]``, ``t_cr = sqrt(4H (δ_cr - δ0) / (ω_b P_m))``
  from ``dω/dt = P_m / (2H)``, ``dδ/dt = ω_b (ω - 1)`` during the fault.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from scipy.optimize import brentq

from powersys import (
    CPSS,
    ClosedLoop,
    Disturbance,
    Exciter,
    Generator,
    LeadLag,
    Network,
    StudyCase,
    WindFarm,
    operating_point,
    simulate,
)
from powersys.linear import jacobian
from powersys.stability import (
    FIRST_SWING,
    MULTI_SWING,
    critical_clearing_time,
    post_disturbance_equilibrium,
)

WINDS = (8.0, 12.0, 18.0)


def study_tcsc() -> LeadLag:
    return LeadLag(K=70.0, T1=0.12, T3=0.09, limits=(-0.15, 0.15))


def aitken(x0: torch.Tensor, x1: torch.Tensor, x2: torch.Tensor) -> torch.Tensor:
    """Aitken's Δ² limit of x_k = x* + a r^k, componentwise (x2 where already constant)."""
    d1, d2 = x1 - x0, x2 - x1
    den = d2 - d1
    ok = den.abs() > 1e-14
    return torch.where(ok, x2 - d2 * d2 / torch.where(ok, den, torch.ones_like(den)), x2)


# --------------------------------------------------------------------------------------------
# post-disturbance equilibrium
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def long_run():
    """P_m +10 % and a +2 m/s wind step at 8, 12, 18 m/s with the study's lead-lag on the TCSC,
    one batched 60-s simulation (operating points (3, 1) x disturbances (2,))."""
    op = operating_point(StudyCase(), P=0.9, Vt=1.0,
                         wind_speed=torch.tensor(WINDS, dtype=torch.float64)[:, None])
    loop = ClosedLoop(op, tcsc=study_tcsc())
    dists = [Disturbance(pm_step_frac=0.1, pm_time=1.0, name="pm"),
             Disturbance(wind_step=2.0, wind_time=1.0, name="wind")]
    eq = post_disturbance_equilibrium(loop, dists)
    with torch.no_grad():
        # dt 0.01: the grid-side farm's fastest modes (converter lags of 0.02 s, the voltage
        # droop loop) need |dt * lambda| inside RK4's stability region (2.78 on the real axis)
        res = simulate(loop, dists, t_end=60.0, dt=0.01, record_every=1000)
    return op, loop, eq, res


def test_equilibrium_equals_the_end_of_a_long_simulation(long_run):
    op, loop, eq, res = long_run
    assert eq.x.shape == (3, 2, loop.n_states) and eq.state_names == loop.state_names
    assert bool(eq.converged.all()) and float(eq.residual.max()) <= 1e-10
    assert bool(eq.stable.all()) and bool(eq.within_limits.all())
    assert not res.diverged.any()
    assert res.t[-3:].tolist() == [40.0, 50.0, 60.0]
    x40, x50, x60 = res.x[..., -3, :], res.x[..., -2, :], res.x[..., -1, :]
    limit = aitken(x40, x50, x60)
    # the wind step at 8 m/s mixes two slow modes (washout -0.084, rotor -0.22 1/s) whose
    # Δ² limit is not exact: checked against the raw end below only
    err = (limit - eq.x).abs().amax(-1)
    assert float(err[:, 0].max()) <= 1e-6, err  # P_m step, all three wind speeds
    assert float(err[1:, 1].max()) <= 1e-6, err  # wind step at 12 and 18 m/s
    # the raw end is still off by the washout tail, which decays at the slowest eigenvalue
    gap60, gap50 = (x60 - eq.x).abs().amax(-1), (x50 - eq.x).abs().amax(-1)
    assert float(gap60.max()) < 1e-4
    lam = torch.linalg.eigvals(jacobian(lambda x: loop(x, eq.Pm - loop.Pm, dv=eq.wind_speed
                                                         - loop.wind_speed)[0], eq.x))
    slowest = lam.real.amax(-1)[:, 0]  # P_m step: the washout mode
    torch.testing.assert_close(gap60[:, 0] / gap50[:, 0], torch.exp(10.0 * slowest), rtol=0.02,
                               atol=0)
    # the lasting inputs: P_m raised by 10 %, wind 2 m/s up
    torch.testing.assert_close(eq.Pm[:, 0], 1.1 * op.Pm[:, 0])
    torch.testing.assert_close(eq.wind_speed[:, 1], op.wind_speed[:, 0] + 2.0)
    assert float((eq.omega - 1.0).abs().max()) < 1e-12


def test_equilibrium_is_a_zero_of_the_right_hand_side(long_run):
    _, loop, eq, _ = long_run
    with torch.no_grad():
        dx, aux = loop(eq.x, eq.Pm - loop.Pm, dv=eq.wind_speed - loop.wind_speed)
    assert float(dx.abs().max()) <= 1e-10
    # the damping controller is at rest: no output, so the TCSC sits at X0
    assert float(aux["u_tcsc"].abs().max()) < 1e-12
    torch.testing.assert_close(eq["X_tcsc"], torch.full_like(eq["X_tcsc"], 0.15), atol=1e-12,
                               rtol=0)


@pytest.mark.parametrize("v0, dist", [
    (14.0, Disturbance(wind_step=3.0)),  # MPPT -> pitch control
    (16.0, Disturbance(wind_step=-6.0)),  # pitch control -> MPPT, sub-synchronous
    (12.0, Disturbance(pm_step_frac=0.1, wind_step=2.0, wind_time=3.0)),
    (12.0, Disturbance(wind_series=([1.0, 2.0, 5.0], [0.0, -1.0, 3.0]))),  # held at +3 m/s
    (20.0, Disturbance(wind_step=6.0)),  # beyond cut-out: the farm stops injecting
    (3.0, Disturbance(pm_step=0.05)),  # below cut-in: farm off, its Jacobian rows are zero
])
def test_equilibrium_is_the_operating_point_of_the_new_loading(v0, dist):
    """Independent check by the operating-point solver (a Newton iteration on the terminal
    angle and bus-m voltage): the (P, V_t) point with P = the new P_m, V_t = the equilibrium's
    terminal voltage and the final wind speed must reproduce the generator's states and need
    the loop's unchanged voltage reference V_ref (the AVR's set point).

    The farm runs at unity power factor here: with voltage control its reactive power at the new
    point follows the droop around the *old* set-point, which a fresh operating point (set-point
    = the new voltage, Q = 0) does not reproduce by design."""
    case = StudyCase(wind=WindFarm(q_control="unity"))
    op = operating_point(case, P=0.9, Vt=1.0, wind_speed=v0)
    loop = ClosedLoop(op, tcsc=study_tcsc())
    eq = post_disturbance_equilibrium(loop, dist)
    assert bool(eq.converged) and bool(eq.stable) and bool(eq.within_limits)
    with torch.no_grad():
        _, aux = loop(eq.x, eq.Pm - loop.Pm, dv=eq.wind_speed - loop.wind_speed)
    new = operating_point(case, P=eq.Pm, Vt=aux["Vt"], wind_speed=eq.wind_speed)
    names = loop.state_names
    gen = [names.index(n) for n in ("delta", "omega", "Eq_p", "Efd", "X_tcsc")]
    farm = [i for i, n in enumerate(names) if n.startswith("wind.")]
    torch.testing.assert_close(eq.x[gen], new.x0[gen], atol=1e-9, rtol=0)
    torch.testing.assert_close(new.Vref, loop.Vref, atol=1e-9, rtol=0)
    if bool(new.farm["active"]):  # running farm: its own steady state at the final speed
        torch.testing.assert_close(eq.x[farm], new.x0[farm], atol=1e-9, rtol=0)
    else:  # a farm that is off does not move (its rates are zero), as in the simulator
        torch.testing.assert_close(eq.x[farm], op.x0[farm], atol=1e-12, rtol=0)


def test_equilibrium_without_a_lasting_part_is_the_operating_point():
    op = operating_point(StudyCase(), P=0.7, Vt=1.0, wind_speed=10.0)
    loop = ClosedLoop(op, tcsc=study_tcsc())
    for d in (Disturbance(fault_time=1.0, fault_duration=0.1),
              Disturbance(gust_amplitude=2.0, gust_time=1.0)):
        eq = post_disturbance_equilibrium(loop, d)
        # the operating point holds to 1e-8 (its own check); one Newton step polishes it
        assert eq.iterations <= 1 and bool(eq.converged)
        torch.testing.assert_close(eq.x, loop.initial_state(), atol=1e-9, rtol=0)


def _constant_field_angle(case: StudyCase, P: float, Efd: float) -> float:
    """δ of a salient-pole machine at steady state with E_q = E_fd (Kundur 1994 ch. 3):
    P = E_fd V_b sin δ / X_dΣ + V_b² (1/X_qΣ - 1/X_dΣ) sin 2δ / 2, on the stable branch."""
    g, n = case.generator, case.network
    Xe = n.XT + n.XL - case.tcsc.X0
    Xd, Xq, Vb = g.Xd + Xe, g.Xq + Xe, n.Vb

    def p(d):
        return Efd * Vb * math.sin(d) / Xd + 0.5 * Vb**2 * (1 / Xq - 1 / Xd) * math.sin(2 * d)

    d_max = brentq(lambda d: Efd * Vb * math.cos(d) / Xd
                   + Vb**2 * (1 / Xq - 1 / Xd) * math.cos(2 * d), 0.1, math.pi - 0.1)
    return brentq(lambda d: p(d) - P, 0.0, d_max, xtol=1e-15)


def test_exciter_on_its_ceiling_is_pinned_there():
    """E_fd_max = 2.3 pu, E_fd0 = 2.15 pu: after P_m +10 % the AVR asks for more than the
    ceiling; the equilibrium holds E_fd at it (the simulator's projection) and matches the
    constant-field power-angle curve."""
    case = StudyCase(exciter=Exciter(Efd_max=2.3)).without_wind()
    op = operating_point(case, P=0.9, Vt=1.0)
    eq = post_disturbance_equilibrium(ClosedLoop(op), Disturbance(pm_step_frac=0.1))
    assert bool(eq.converged) and bool(eq.stable)
    assert eq.at_limit.tolist() == [False, False, False, True, False]
    assert not bool(eq.within_limits)
    assert float(eq["Efd"]) == 2.3
    exact = _constant_field_angle(case, 1.1 * float(op.Pm), 2.3)
    assert float(eq.delta) == pytest.approx(exact, abs=1e-9)
    # the unconstrained solution (default ceiling 6 pu) needs E_fd above 2.3 pu
    free_op = operating_point(StudyCase().without_wind(), P=0.9, Vt=1.0)
    free = post_disturbance_equilibrium(ClosedLoop(free_op), Disturbance(pm_step_frac=0.1))
    assert bool(free.within_limits) and float(free["Efd"]) > 2.3


def test_no_equilibrium_is_flagged_not_returned():
    """E_fd_max = 2.25 pu: with the field on the ceiling, P_m = 0.99 pu lies beyond the
    constant-field transfer limit; the solver must say so."""
    case = StudyCase(exciter=Exciter(Efd_max=2.25)).without_wind()
    op = operating_point(case, P=0.9, Vt=1.0)
    eq = post_disturbance_equilibrium(ClosedLoop(op), Disturbance(pm_step_frac=0.1))
    assert not bool(eq.converged) and float(eq.residual) > 1e-6


def test_unstable_equilibrium_is_flagged():
    """No stabiliser, P = 1.17 pu: the high-gain exciter's negative damping (Kundur 1994
    ch. 12) makes the new equilibrium unstable; it exists, but nothing settles there."""
    op = operating_point(StudyCase().without_wind(), P=0.9, Vt=1.0)
    eq = post_disturbance_equilibrium(ClosedLoop(op), Disturbance(pm_step_frac=0.3))
    assert bool(eq.converged) and not bool(eq.stable)
    assert float(eq.max_real_eigenvalue) > 0


def test_float32_equilibrium():
    op = operating_point(StudyCase(), P=0.9, Vt=1.0, wind_speed=12.0)
    d = Disturbance(pm_step_frac=0.1)
    ref = post_disturbance_equilibrium(ClosedLoop(op, tcsc=study_tcsc()), d)
    ll32 = LeadLag(K=torch.tensor(70.0), T1=torch.tensor(0.12), T3=torch.tensor(0.09),
                   limits=(-0.15, 0.15))
    eq = post_disturbance_equilibrium(ClosedLoop(op.to(torch.float32), tcsc=ll32), d, tol=1e-4)
    assert eq.x.dtype == torch.float32 and bool(eq.converged)
    torch.testing.assert_close(eq.x.double(), ref.x, atol=1e-4, rtol=0)


def test_equilibrium_bad_input():
    op = operating_point(StudyCase().without_wind(), P=0.9, Vt=1.0)
    loop = ClosedLoop(op)
    d = Disturbance(pm_step_frac=0.1)
    with pytest.raises(ValueError, match="tol"):
        post_disturbance_equilibrium(loop, d, tol=0.0)
    with pytest.raises(ValueError, match="tol"):
        post_disturbance_equilibrium(loop, d, tol=math.nan)
    with pytest.raises(ValueError, match="max_iter"):
        post_disturbance_equilibrium(loop, d, max_iter=0)
    with pytest.raises(TypeError, match="disturbance"):
        post_disturbance_equilibrium(loop, "pm_step")
    with pytest.raises(TypeError, match="loop"):
        post_disturbance_equilibrium(op, d)
    ops = operating_point(StudyCase().without_wind(), P=torch.tensor([0.5, 0.7, 0.9]), Vt=1.0)
    with pytest.raises(ValueError, match="trailing batch axis"):
        post_disturbance_equilibrium(ClosedLoop(ops), [d, d])
    with pytest.raises(KeyError, match="states are"):
        post_disturbance_equilibrium(loop, d)["wind.beta"]


# --------------------------------------------------------------------------------------------
# critical clearing time
# --------------------------------------------------------------------------------------------

#: The classical machine within the model: no saliency (X_q = X'_d), E'_q frozen (T'_d0 = 1e9 s
#: moves it by < 1e-7 pu in 15 s), D = 0, no farm, the TCSC at X0 without a controller, and a
#: near-solid fault (X_fault = 1e-6 pu: P_e during the fault ~ 1e-5 pu).
CLASSICAL = StudyCase(generator=Generator(Xq=0.3, Xd_p=0.3, Td0_p=1e9, D=0.0),
                      network=Network(X_fault=1e-6), wind=None)


def equal_area_cct(op, case: StudyCase) -> torch.Tensor:
    g, n = case.generator, case.network
    pmax = op.Eq_p0 * op.Vb / (g.Xd_p + n.XT + n.XL - case.tcsc.X0)
    d0 = torch.asin(op.Pm / pmax)
    torch.testing.assert_close(d0, op.delta0)  # the classical power-angle curve holds
    d_cr = torch.arccos((math.pi - 2 * d0) * torch.sin(d0) - torch.cos(d0))
    return torch.sqrt(4 * g.H * (d_cr - d0) / (g.omega_b * op.Pm))


def test_cct_of_a_classical_machine_matches_the_equal_area_criterion():
    op = operating_point(CLASSICAL, P=torch.tensor([0.5, 0.7, 0.9], dtype=torch.float64),
                         Vt=1.0)
    res = critical_clearing_time(ClosedLoop(op))
    exact = equal_area_cct(op, CLASSICAL)
    assert res.cct.shape == (3,) and res.bracket.shape == (3, 2)
    assert not bool(res.stable_at_upper.any())
    lo, hi = res.bracket.unbind(-1)
    assert bool(((hi - lo) <= 1e-3).all()) and res.rounds == 4  # 1/7, /9, /9, /9 -> 1.96e-4 s
    # the bracket holds the exact value up to the integration error (RK4, dt = 5 ms)
    assert bool(((lo <= exact + 1e-5) & (exact <= hi + 1e-5)).all()), (res.bracket, exact)
    assert float((res.cct - exact).abs().max()) <= 1e-3
    # the default horizon, 10 s, and its check at 15 s from the same runs: a classical machine
    # that survives the first swing never loses synchronism (no damping, no exciter), so both
    # horizons give the same bracket, and the loss just above the CCT is a first-swing one
    assert (res.t_after, res.t_longer) == (10.0, 15.0)
    assert torch.equal(res.bracket_longer_horizon, res.bracket)
    assert torch.equal(res.cct_longer_horizon, res.cct)
    assert res.horizon_converged.tolist() == [True] * 3
    assert res.turns_before_loss.tolist() == [0] * 3 and bool(res.first_swing.all())
    assert not bool(res.multi_swing.any()) and res.instability_kind().tolist() == [FIRST_SWING] * 3


def test_cct_bracket_agrees_with_plain_simulations_of_the_fault():
    """upper = 0.35 s and 8 durations put the first round on multiples of 50 ms, so its
    bracket ends are exact grid durations for the ordinary fault Disturbance (onset 1 s)."""
    op = operating_point(CLASSICAL, P=0.9, Vt=1.0)
    loop = ClosedLoop(op)
    res = critical_clearing_time(loop, upper=0.35, tol=0.05)
    assert res.rounds == 1
    lo, hi = (float(v) for v in res.bracket)
    assert (round(lo, 12), round(hi, 12)) == (0.1, 0.15)  # exact CCT 0.1402 s
    assert torch.equal(res.bracket_longer_horizon, res.bracket)
    dists = [Disturbance(fault_time=1.0, fault_duration=tau) for tau in (lo, hi)]
    # clearing at 1.1 or 1.15 s, then the horizon and its check (10 + 5 s)
    r = simulate(loop, dists, t_end=16.5, dt=0.005, warn_diverged=False)
    assert r.diverged.tolist() == [False, True]
    # lost on the first swing: δ rises without a turn from the fault to the loss
    t_lost = float(r.t_diverged[1])
    assert t_lost - 1.15 < 1.0
    rising = r["delta"][1][(r.t >= 1.0) & (r.t < t_lost)]
    assert bool((rising.diff() > 0).all()) and res.instability_kind() == FIRST_SWING


def test_cct_with_farm_and_controller_is_batched_over_wind_speeds():
    op = operating_point(StudyCase(), P=0.9, Vt=1.0,
                         wind_speed=torch.tensor(WINDS, dtype=torch.float64))
    res = critical_clearing_time(ClosedLoop(op, tcsc=study_tcsc()), tol=0.05, t_after=1.5,
                                 t_check=0.5, dt=0.01)
    assert res.cct.shape == (3,) and bool(torch.isfinite(res.cct).all())
    assert res.rounds == 2 and bool(((res.bracket[:, 1] - res.bracket[:, 0]) <= 0.05).all())
    single = critical_clearing_time(
        ClosedLoop(operating_point(StudyCase(), P=0.9, Vt=1.0, wind_speed=12.0),
                   tcsc=study_tcsc()), tol=0.05, t_after=1.5, t_check=0.5, dt=0.01)
    torch.testing.assert_close(single.bracket, res.bracket[1])
    torch.testing.assert_close(single.bracket_longer_horizon, res.bracket_longer_horizon[1])
    assert int(single.turns_before_loss) == int(res.turns_before_loss[1])


def test_cct_stable_at_upper_is_inf_with_the_flag():
    op = operating_point(CLASSICAL, P=torch.tensor([0.2, 0.9], dtype=torch.float64), Vt=1.0)
    exact = equal_area_cct(op, CLASSICAL)
    upper = 0.5
    assert float(exact[0]) > upper > float(exact[1])
    res = critical_clearing_time(ClosedLoop(op), upper=upper, tol=1e-2)
    assert res.stable_at_upper.tolist() == [True, False]
    assert math.isinf(float(res.cct[0])) and res.bracket[0].tolist() == [upper, math.inf]
    assert abs(float(res.cct[1]) - float(exact[1])) <= 1e-2
    # both horizons agree: +inf beside +inf counts as converged
    assert torch.equal(res.cct_longer_horizon, res.cct)
    assert res.horizon_converged.tolist() == [True, True]
    assert res.turns_before_loss.tolist() == [-1, 0]
    assert res.instability_kind().tolist() == ["stable at upper", FIRST_SWING]


def test_cct_of_a_loop_unstable_at_rest_is_flagged_per_element():
    """A batch mixing a stabilised and a destabilised loop: NaN and the flag for the unstable
    element only (with a warning); the stable one gets the same CCT as on its own."""
    op = operating_point(StudyCase().without_wind(), P=torch.tensor([0.9, 0.9],
                                                                   dtype=torch.float64), Vt=1.0)
    K = torch.tensor([70.0, -70.0], dtype=torch.float64)
    loop = ClosedLoop(op, tcsc=LeadLag(K=K, T1=0.12, T3=0.09, trainable=()))
    A = jacobian(lambda x: loop(x)[0], loop.initial_state())
    assert torch.linalg.eigvals(A).real.amax(-1).gt(0).tolist() == [False, True]
    with pytest.warns(RuntimeWarning, match="unstable without a fault"):
        res = critical_clearing_time(loop, tol=1e-2)
    assert res.unstable_at_rest.tolist() == [False, True]
    assert math.isnan(float(res.cct[1])) and not bool(res.stable_at_upper[1])
    assert math.isnan(float(res.cct_longer_horizon[1]))
    assert bool(res.bracket_longer_horizon[1].isnan().all())
    assert res.horizon_converged.tolist() == [True, False]
    assert int(res.turns_before_loss[1]) == -1 and res.instability_kind()[1] == "unstable at rest"
    op1 = operating_point(StudyCase().without_wind(), P=0.9, Vt=1.0)
    alone = critical_clearing_time(ClosedLoop(op1, tcsc=LeadLag(K=70.0, T1=0.12, T3=0.09)),
                                   tol=1e-2)
    assert float(res.cct[0]) == pytest.approx(float(alone.cct), abs=1e-2)
    assert not bool(alone.unstable_at_rest)


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_cct_batch_shape_and_dtype(dtype):
    """A (2, 2) batch of classical machines in float64 and float32 (short horizons: a classical
    machine that survives the first swing stays in synchronism): every field has the batch
    shape (the brackets (2, 2, 2)) and the loop's dtype, and the CCTs match the equal-area
    criterion as in float64 at the default horizon."""
    P = torch.tensor([[0.5, 0.7], [0.9, 0.6]], dtype=torch.float64)
    op = operating_point(CLASSICAL, P=P, Vt=1.0)
    exact = equal_area_cct(op, CLASSICAL)
    res = critical_clearing_time(ClosedLoop(op).to(dtype), t_after=1.5, t_check=1.5)
    assert (res.t_after, res.t_longer) == (1.5, 3.0)
    for v in (res.cct, res.cct_longer_horizon):
        assert v.shape == (2, 2) and v.dtype == dtype
    for v in (res.bracket, res.bracket_longer_horizon):
        assert v.shape == (2, 2, 2) and v.dtype == dtype
    for v in (res.stable_at_upper, res.unstable_at_rest, res.horizon_converged):
        assert v.shape == (2, 2) and v.dtype == torch.bool
    assert res.turns_before_loss.shape == (2, 2) and res.turns_before_loss.dtype == torch.int64
    lo, hi = res.bracket.double().unbind(-1)
    assert bool(((hi - lo) <= 1e-3).all()) and res.rounds == 4
    assert bool(((lo <= exact + 1e-5) & (exact <= hi + 1e-5)).all()), (res.bracket, exact)
    assert bool(res.horizon_converged.all()) and bool(res.first_swing.all())
    assert res.instability_kind().tolist() == [[FIRST_SWING] * 2] * 2


#: The study machine without a stabiliser and without the farm at P = 0.5 pu: small-signal
#: stable (largest eigenvalue real part -0.23 1/s) but, through its high-gain exciter (K_A =
#: 200, E_fd between its +-6 pu ceilings), negatively damped at large swings (Kundur 1994
#: ch. 12): past a clearing time the oscillation grows over several swings until a pole slips.
def unstabilised_machine() -> ClosedLoop:
    return ClosedLoop(operating_point(StudyCase().without_wind(), P=0.5, Vt=1.0))


def _extrema(delta: torch.Tensor) -> int:
    """Strict local extrema of a sampled angle trace (1-D)."""
    d = delta.diff()
    return int((d[1:] * d[:-1] < 0).sum())


def test_multi_swing_loss_against_plain_simulations_of_the_fault():
    """upper = 0.35 s and 8 durations put the single round on multiples of 50 ms (tol 60 ms),
    so the brackets are exact grid durations for the ordinary fault Disturbance (onset 1 s,
    the same dt): the reference is four plain simulations of 16.5 s. They show the machine
    losing synchronism 0.32 s (first swing), about 5 s and about 14 s after clearing a fault of
    0.3, 0.25 and 0.2 s, and staying in synchronism after 0.15 s. So the CCT is in (0.25, 0.3)
    with a 3-s horizon, in (0.2, 0.25) with 10 s, in (0.15, 0.2) with 15 s; the loss at 0.25 s
    comes after several turns of δ (multi-swing), the one at 0.3 s before any (first-swing)."""
    loop = unstabilised_machine()
    kw = {"upper": 0.35, "tol": 0.06, "dt": 0.01}
    short = critical_clearing_time(loop, t_after=3.0, t_check=7.0, **kw)
    long = critical_clearing_time(loop, **kw)  # the default horizons, 10 and 15 s
    assert short.rounds == long.rounds == 1

    def grid(b):
        return [round(float(v), 12) for v in b]

    assert grid(short.bracket) == [0.25, 0.3] and grid(short.bracket_longer_horizon) == [0.2, 0.25]
    assert grid(long.bracket) == [0.2, 0.25] and grid(long.bracket_longer_horizon) == [0.15, 0.2]
    # the 10-s horizon from the runs of 10 s and from the runs of 15 s: the same verdicts
    torch.testing.assert_close(short.bracket_longer_horizon, long.bracket, rtol=0, atol=1e-15)
    assert float(short.cct) > float(long.cct) > float(long.cct_longer_horizon)
    assert short.instability_kind() == FIRST_SWING and long.instability_kind() == MULTI_SWING
    taus = (0.15, 0.2, 0.25, 0.3)
    ref = simulate(loop, [Disturbance(fault_time=1.0, fault_duration=tau) for tau in taus],
                   t_end=16.5, dt=0.01, warn_diverged=False)
    after = [float(t) - 1.0 - tau for t, tau in zip(ref.t_diverged, taus, strict=True)]
    assert math.isinf(after[0]) and 10.0 < after[1] <= 15.0 and 3.0 < after[2] <= 10.0
    assert after[3] <= 1.0
    turns = []
    for i, tau in enumerate(taus[2:], start=2):
        window = (ref.t >= 1.0 + tau) & (ref.t < ref.t_diverged[i])
        turns.append(_extrema(ref["delta"][i][window]))
    assert turns[0] >= 2 and turns[1] == 0, turns  # several swings at 0.25 s; none at 0.3 s
    assert int(long.turns_before_loss) == turns[0] and int(short.turns_before_loss) == 0


def test_multi_swing_cct_falls_with_the_horizon_and_is_flagged_not_converged():
    """The same machine to 5 ms: the CCT judged over 3 s is longer than over 10 s, and that one
    longer than over 15 s by more than tol, so the default horizon is flagged not converged;
    the loss just above each CCT is multi-swing (that above the 3-s CCT included)."""
    loop = unstabilised_machine()
    kw = {"tol": 5e-3, "dt": 0.01}
    short = critical_clearing_time(loop, t_after=3.0, t_check=7.0, **kw)
    long = critical_clearing_time(loop, **kw)
    for r in (short, long):
        assert bool((r.bracket[..., 1] - r.bracket[..., 0] <= 5e-3).all())
        assert bool((r.bracket_longer_horizon[..., 1] - r.bracket_longer_horizon[..., 0]
                     <= 5e-3).all())
        assert not bool(r.horizon_converged) and bool(r.multi_swing)
    # the 10-s CCT of both calls (primary of one, check of the other) within one bracket
    assert abs(float(short.cct_longer_horizon) - float(long.cct)) <= 5e-3
    assert float(short.cct) - float(long.cct) > 0.02  # measured 0.264 s and 0.223 s
    assert float(long.cct) - float(long.cct_longer_horizon) > 0.01  # 15 s: 0.198 s


#: The study's GA-tuned CPSS (results/controllers.json, rounded) at 12 m/s, P = 0.9 pu.
def study_cpss_loop(wind_speed: float = 12.0) -> ClosedLoop:
    pss = CPSS(K=10.99, Tw=12.0, T1=0.154, T2=0.1, T3=0.170, T4=0.1, limits=(-0.1, 0.1))
    return ClosedLoop(operating_point(StudyCase(), P=0.9, Vt=1.0, wind_speed=wind_speed),
                      pss=pss)


def test_the_study_cpss_cct_is_cut_short_by_a_3_s_horizon():
    """The referee's case: with 3 s after clearing the CCT of the CPSS at 12 m/s is about 4 ms
    longer than with 10 s (dt = 10 ms here: 0.1395 and 0.1353 s); the loss above the 3-s CCT
    comes after several swings, and the check at 10 s flags the 3-s value."""
    res = critical_clearing_time(study_cpss_loop(), t_after=3.0, t_check=7.0, dt=0.01)
    assert not bool(res.horizon_converged) and bool(res.multi_swing)
    assert int(res.turns_before_loss) >= 2
    assert float(res.cct) - float(res.cct_longer_horizon) > 3e-3


@pytest.mark.slow
def test_the_study_cpss_cct_converges_by_a_10_s_horizon():
    """The study's settings (dt = 5 ms, tol = 1 ms): CCT at 3, 8, 10 and 15 s after clearing
    from two calls (3 + 5 s and the default 10 + 5 s); measured 0.1395, 0.1353, 0.1353,
    0.1353 s. The 10-s value is converged (the 15-s one agrees) and below the 3-s one."""
    loop = study_cpss_loop()
    short = critical_clearing_time(loop, t_after=3.0, t_check=5.0)
    long = critical_clearing_time(loop)
    assert not bool(short.horizon_converged) and bool(long.horizon_converged)
    assert abs(float(short.cct_longer_horizon) - float(long.cct)) <= 1e-3  # 8 s and 10 s
    assert float(short.cct) - float(long.cct) > 3e-3
    assert long.instability_kind() == MULTI_SWING


@pytest.mark.parametrize("kw, match", [
    ({"tol": 0.0}, "tol"), ({"tol": -1e-3}, "tol"), ({"tol": math.inf}, "tol"),
    ({"upper": 0.0}, "upper"), ({"upper": math.nan}, "upper"), ({"tol": 2.0}, "tol"),
    ({"dt": 0.0}, "dt"), ({"t_after": -1.0}, "t_after"), ({"n_per_round": 1}, "n_per_round"),
    ({"delta_limit": 7.0}, "delta_limit"), ({"upper": "a"}, "upper"),
    ({"t_after": 1.0025, "dt": 0.005}, "t_after"), ({"t_after": 0.005}, "t_after"),
    ({"t_check": 0.0}, "t_check"), ({"t_check": -5.0}, "t_check"),
    ({"t_check": math.inf}, "t_check"), ({"t_check": math.nan}, "t_check"),
    ({"t_check": 0.0025, "dt": 0.005}, "t_check"), ({"t_check": "a"}, "t_check"),
])
def test_cct_bad_input(kw, match):
    loop = ClosedLoop(operating_point(CLASSICAL, P=0.9, Vt=1.0))
    with pytest.raises(ValueError, match=match):
        critical_clearing_time(loop, **kw)


# --------------------------------------------------------------------------------------------
# Disturbance: onset and time validation
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("d, onset", [
    (Disturbance(), None),
    (Disturbance(pm_time=3.0), None),  # a time without a step is no event
    (Disturbance(pm_step_frac=0.1, pm_time=2.0), 2.0),
    (Disturbance(pm_step=0.05, pm_time=0.0), 0.0),
    (Disturbance(fault_time=1.5), 1.5),
    (Disturbance(wind_step=1.0, wind_time=4.0, pm_step=0.1, pm_time=5.0), 4.0),
    (Disturbance(gust_amplitude=2.0, gust_time=0.5), 0.5),
    (Disturbance(wind_series=(np.array([2.0, 3.0]), np.array([0.0, 1.0])),
                 fault_time=2.5), 2.0),
])
def test_onset_is_the_earliest_event(d, onset):
    assert d.onset == onset


@pytest.mark.parametrize("kw, field", [
    ({"fault_time": -1.0}, "fault_time"), ({"pm_time": -0.1}, "pm_time"),
    ({"wind_time": -2.0}, "wind_time"), ({"gust_time": -1e-9}, "gust_time"),
    ({"fault_time": math.inf}, "fault_time"),
    ({"wind_series": ([-1.0, 1.0], [0.0, 1.0])}, "wind_series"),
    ({"wind_series": ([], [])}, "wind_series"),
])
def test_negative_or_bad_times_raise_naming_the_field(kw, field):
    with pytest.raises(ValueError, match=field):
        Disturbance(**kw)


def test_equilibrium_with_the_fixed_speed_farm():
    """The SCIG farm (slip state, voltage-dependent) through the P_m step: a converged, stable
    zero of the closed-loop right-hand side with the P_m raised and the same wind."""
    from powersys import SCIGFarm

    op = operating_point(StudyCase(wind=SCIGFarm()), P=0.9, Vt=1.0,
                         wind_speed=torch.tensor(WINDS, dtype=torch.float64))
    loop = ClosedLoop(op, tcsc=study_tcsc())
    eq = post_disturbance_equilibrium(loop, Disturbance(pm_step_frac=0.1, pm_time=1.0))
    assert bool(eq.converged.all()) and bool(eq.stable.all())
    with torch.no_grad():
        dx, _ = loop(eq.x, eq.Pm - loop.Pm)
    assert float(dx.abs().max()) <= 1e-10
    torch.testing.assert_close(eq.Pm, 1.1 * op.Pm)
    # the machine moved to a larger angle; the farm's slip moved with the bus voltage only a bit
    assert bool((eq.delta > op.x0[..., 0]).all())
