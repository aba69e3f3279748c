"""The fixed-speed SCIG farm (powersys.scig, docs/model.md section 4c) against closed forms of the
induction machine (Kundur 1994 §3.1; Krause 1986), finite differences and simulations."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from scipy.optimize import minimize_scalar

from powersys import (
    ClosedLoop,
    Disturbance,
    SCIGFarm,
    StudyCase,
    linearize,
    operating_point,
    scig,
    simulate,
)
from powersys.scig import SCIGTrip

F64 = torch.float64
FARM = SCIGFarm()
CASE = StudyCase(wind=FARM)


def z_np(s, f=FARM):
    """Z(s) = R_s + jX_s + jX_m (R_r/s + jX_r) / (R_r/s + j(X_m + X_r)), complex NumPy."""
    s = np.asarray(s, float)
    zr = f.R_r / s + 1j * f.X_r
    return f.R_s + 1j * f.X_s + 1j * f.X_m * zr / (zr + 1j * f.X_m)


def torque_thevenin_np(s, V=1.0, f=FARM):
    """T_e = |V_th|² (R_r/s) / ((R_th + R_r/s)² + (X_th + X_r)²) (motor convention)."""
    den = f.R_s + 1j * (f.X_s + f.X_m)
    v_th = abs(1j * f.X_m / den) * V
    z_th = 1j * f.X_m * (f.R_s + 1j * f.X_s) / den
    rs = f.R_r / np.asarray(s, float)
    return v_th**2 * rs / ((z_th.real + rs) ** 2 + (z_th.imag + f.X_r) ** 2), z_th, v_th


def test_circuit_impedance_and_torque_against_the_textbook_forms():
    s = np.concatenate([-np.logspace(-4, -0.3, 40), np.logspace(-4, -0.3, 40)])
    z_re, z_im, _ = scig.circuit(FARM, torch.tensor(s, dtype=F64))
    np.testing.assert_allclose(z_re.numpy() + 1j * z_im.numpy(), z_np(s), rtol=1e-12)
    for V in (1.0, 0.8):
        t = scig.torque(FARM, torch.tensor(s, dtype=F64), V).numpy()
        # |I_r|² R_r / s from the current divider on the complex circuit
        i_s = V / z_np(s)
        zr = FARM.R_r / s + 1j * FARM.X_r
        i_r = i_s * 1j * FARM.X_m / (zr + 1j * FARM.X_m)
        np.testing.assert_allclose(t, np.abs(i_r) ** 2 * FARM.R_r / s, rtol=1e-11)
        np.testing.assert_allclose(t, torque_thevenin_np(s, V)[0], rtol=1e-11)
    assert float(scig.torque(FARM, 0.0, 1.0)) == 0.0  # regular at s = 0


def test_pullout_slip_and_torque_are_the_closed_forms_and_the_extremum():
    s_max, t_max = scig.pullout(FARM, 1.0)
    _, z_th, v_th = torque_thevenin_np(0.01)
    root = math.hypot(z_th.real, z_th.imag + FARM.X_r)
    assert s_max == pytest.approx(FARM.R_r / root, rel=1e-14)
    assert t_max == pytest.approx(-(v_th**2) / (2 * (root - z_th.real)), rel=1e-14)
    # the generating extremum of the torque-slip curve: dT/ds = 0 there, and no lower torque
    h = 1e-7
    t_up = float(scig.torque(FARM, torch.tensor(-s_max + h, dtype=F64), 1.0))
    t_dn = float(scig.torque(FARM, torch.tensor(-s_max - h, dtype=F64), 1.0))
    assert abs(t_up - t_dn) / (2 * h) < 1e-6
    assert float(scig.torque(FARM, torch.tensor(-s_max, dtype=F64), 1.0)) == pytest.approx(
        t_max, rel=1e-13)
    res = minimize_scalar(lambda s: float(scig.torque(FARM, torch.tensor(s, dtype=F64), 1.0)),
                          bounds=(-0.3, -1e-4), method="bounded", options={"xatol": 1e-12})
    assert res.x == pytest.approx(-s_max, rel=1e-3)  # a flat extremum: the location to ~sqrt(eps)
    assert res.fun == pytest.approx(t_max, rel=1e-13)  # the closed form is the minimum
    assert scig.pullout(FARM, 0.9)[1] == pytest.approx(0.81 * t_max, rel=1e-14)


@pytest.mark.parametrize("v", [8.0, 12.0, 15.0, 18.0])
def test_operating_point_balances_the_torques_and_the_pitch_holds_rated_power(v):
    op = operating_point(CASE, P=0.9, Vt=1.0, wind_speed=v)
    eq = op.farm
    s, V = float(eq["slip"]), float(op.Vm0)
    assert -scig.pullout(FARM)[0] < s < 0.0  # generating, on the stable branch
    t_e = float(scig.torque(FARM, torch.tensor(s, dtype=F64), V))
    t_m = float(scig.aero_power(FARM, torch.tensor(1.0 - s, dtype=F64), eq["beta"], v)) / (1 - s)
    assert t_m + t_e == pytest.approx(0.0, abs=1e-10)
    p_e = -(V**2) * z_np(s).real / abs(z_np(s)) ** 2
    assert float(eq["P_w"]) == pytest.approx(p_e, rel=1e-10)
    if v > 15.0:
        assert bool(eq["pitched"]) and float(eq["beta"]) > 0.5
        assert float(eq["P_w"]) == pytest.approx(FARM.P_rated, abs=1e-10)
    else:
        assert float(eq["beta"]) == 0.0 and float(eq["P_w"]) < FARM.P_rated
    # the machine absorbs reactive power; the capacitor compensates part of it
    q_machine = -(V**2) * z_np(s).imag / abs(z_np(s)) ** 2
    assert q_machine < 0
    assert float(eq["Q_w"]) == pytest.approx(q_machine + FARM.B_cap * V**2, rel=1e-10)
    # aerodynamics normalisation: P_aero = 1 at v_rated, omega_r = 1, beta = 0
    one = torch.tensor(1.0, dtype=F64)
    assert float(scig.aero_power(FARM, one, 0.0, 15.0)) == pytest.approx(1.0, rel=1e-14)


def test_pq_specification_with_the_scig_farm():
    op = operating_point(CASE, P=0.9, Vt=1.0, Q=0.2, wind_speed=12.0)
    assert float(op.Q) == pytest.approx(0.2, abs=1e-12)
    dx, _ = ClosedLoop(op)(op.x0)
    assert float(dx.abs().max()) < 1e-9


def test_linearisation_couples_the_farm_and_matches_finite_differences():
    op = operating_point(CASE, P=0.9, Vt=1.0, wind_speed=torch.tensor([8.0, 12.0, 18.0]))
    lin = linearize(CASE, op)
    assert lin.state_names[5:] == ("wind.slip", "wind.beta", "wind.z_pitch")
    assert float(lin.A[:, 5, :5].abs().amax(-1).min()) > 1e-3  # slip row sees the generator
    loop = ClosedLoop(op)
    h = 1e-6
    cols = []
    for j in range(lin.x0.shape[-1]):
        e = torch.zeros_like(lin.x0)
        e[..., j] = h
        with torch.no_grad():
            cols.append((loop(lin.x0 + e)[0] - loop(lin.x0 - e)[0]) / (2 * h))
    J = torch.stack(cols, dim=-1)
    # the beta column has the one-sided kink of Cp(lam, max(beta, 0)) at beta = 0 (below rated)
    keep = [j for j in range(J.shape[-1]) if j != 6]
    torch.testing.assert_close(lin.A[..., keep], J[..., keep], rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(lin.A[2, :, 6], J[2, :, 6], rtol=1e-5, atol=1e-6)  # pitched


def test_fault_moves_the_slip_and_a_long_fault_runs_the_machine_away_flagged_per_element():
    # P = 0.5: the electromechanical mode is stable; slip_limit 0.03 flags the run-away slip of
    # the long fault while the generator's angle is still within the limit
    case = StudyCase(wind=SCIGFarm(slip_limit=0.03))
    op = operating_point(case, P=0.5, Vt=1.0, wind_speed=torch.tensor([12.0, 12.0]))
    res = simulate(ClosedLoop(op), [Disturbance(fault_time=0.1, fault_duration=0.1),
                                    Disturbance(fault_time=0.1, fault_duration=0.3)],
                   t_end=1.0, dt=0.005, warn_diverged=False)
    slip = res["wind.slip"]
    assert float((slip[0] - op.x0[0, 5]).abs().max()) > 5e-3  # the short fault moves the slip
    assert float(slip[0, -1] - op.x0[0, 5]) == pytest.approx(0.0, abs=2e-3)  # and it recovers
    assert res.diverged.tolist() == [False, True]
    k = int(round(float(res.t_diverged[1]) / 0.005))
    assert float((res["delta"][1, :k] - op.delta0[1]).abs().max()) < math.pi
    assert float(slip[1, k - 1]) < -0.029  # frozen at the last good state, near the limit
    assert bool(torch.isfinite(res.x).all())


def test_no_steady_state_beyond_pull_out_is_reported():
    weak = SCIGFarm(X_s=0.6, X_r=0.6)  # pull-out torque below the rated aerodynamic torque
    assert abs(scig.pullout(weak)[1]) < 1.0
    with pytest.raises(ValueError, match="pull-out"):
        operating_point(StudyCase(wind=weak), P=0.9, Vt=1.0, wind_speed=14.5)


@pytest.mark.parametrize("name, value", [("R_r", 0.0), ("X_m", -1.0), ("B_cap", -0.1),
                                         ("slip_limit", 1.5), ("cp_model", "x")])
def test_bad_parameters_raise_naming_the_field(name, value):
    with pytest.raises(ValueError, match=name):
        SCIGFarm(**{name: value})


def test_gust_moves_the_slip_and_float32_follows_float64():
    op = operating_point(CASE, P=0.5, Vt=1.0, wind_speed=torch.tensor([10.0, 16.0]))
    dist = Disturbance(gust_amplitude=2.0, gust_time=0.2, gust_duration=2.0)
    res = simulate(ClosedLoop(op), dist, t_end=3.0, dt=0.01)
    assert not res.diverged.any()
    slip = res["wind.slip"]
    assert float(slip[0].min() - slip[0, 0]) < -1e-3  # more torque: more negative slip
    assert float(res.P_farm[0].max() - res.P_farm[0, 0]) > 0.02
    assert float(res["wind.beta"][1].max() - res["wind.beta"][1, 0]) > 0.2  # pitch responds
    r32 = simulate(ClosedLoop(op.to(torch.float32)), dist, t_end=3.0, dt=0.01)
    torch.testing.assert_close(r32.x[..., :2].double(), res.x[..., :2], rtol=0, atol=1e-4)
    torch.testing.assert_close(r32["wind.slip"].double(), slip, rtol=0, atol=1e-5)


# --------------------------------------------------------------------------------------------
# loss of stability of the farm: the first violation and the optional protection (SCIGTrip)
# --------------------------------------------------------------------------------------------

#: P = 0.3 (a generator far from its own limit) at 20 m/s (pitched, rated power): a 350 ms fault
#: at bus m carries the slip past pull-out and it runs away; 300 ms it survives (tests below)
RUNAWAY_OP = operating_point(CASE, P=0.3, Vt=1.0, wind_speed=20.0)
LONG_FAULT = Disturbance(fault_time=0.1, fault_duration=0.35)
DT = 0.005


def test_the_farm_past_pull_out_is_the_first_violation_before_the_rotor_angle():
    """The farm loses stability, not the generator: the slip passes the pull-out slip, the
    machine draws ever more reactive power, the bus voltage sags, and the slip reaches its limit
    while the rotor angle is still well within its own (the flag names ``wind.slip``)."""
    s_max, _ = scig.pullout(FARM)
    res = simulate(ClosedLoop(RUNAWAY_OP), [Disturbance(fault_time=0.1, fault_duration=0.3),
                                            LONG_FAULT], t_end=4.0, dt=DT, warn_diverged=False)
    assert res.diverged.tolist() == [False, True]
    assert res.violation_names().tolist() == ["", "wind.slip"]
    assert res.first_violation.tolist() == [-1, res.state_names.index("wind.slip")]
    slip = res["wind.slip"][1]
    k_div = int(round(float(res.t_diverged[1]) / DT))
    past = int(torch.nonzero(slip < -s_max)[0])
    assert past * DT < 0.5 < 1.5 < k_div * DT  # past pull-out soon after clearing, flagged later
    assert float(slip[k_div - 1]) < -0.29  # frozen at its last state within slip_limit (0.3)
    delta0 = float(RUNAWAY_OP.delta0)
    assert float((res["delta"][1, :k_div] - delta0).abs().max()) < math.radians(120.0)
    # past pull-out the machine absorbs far more reactive power and the voltage sags
    q0 = float(res.Q_farm[1, 0])
    assert float(res.Q_farm[1, k_div - 1]) < q0 - 0.5
    assert float(res.Vm[1, k_div - 1]) < 0.9 < float(res.Vm[0, -1])
    # the 300 ms fault also passes pull-out briefly, but the slip comes back
    assert float(res["wind.slip"][0].min()) < -s_max
    assert float(res["wind.slip"][0, -1]) == pytest.approx(float(RUNAWAY_OP.x0[5]), abs=2e-3)


def test_the_generator_losing_synchronism_first_is_named_too():
    # P = 0.5 at 18 m/s: the same fault costs the generator its synchronism first
    op = operating_point(CASE, P=torch.tensor([0.3, 0.5]), Vt=1.0,
                         wind_speed=torch.tensor([20.0, 18.0]))
    res = simulate(ClosedLoop(op), [LONG_FAULT, Disturbance(fault_time=0.1, fault_duration=0.3)],
                   t_end=3.0, dt=DT, warn_diverged=False)
    assert res.violation_names().tolist() == ["wind.slip", "delta"]


#: (pinned) values of the existing slip-limit run (test_fault_moves_the_slip_..., above) from
#: the simulator before first_violation and the farm trip existed
PINNED = {("x", 0, 100, 5): -0.006870982090094703, ("x", 0, 200, 0): 0.656819965282844,
          ("x", 1, 68, 5): -0.02998799628722398, ("x", 1, 60, 1): 1.0141341134807436,
          ("Vm", 0, 150): 0.9859094924041105, ("P_farm", 0, 150): 0.17754453364235842}


def test_the_trip_is_off_by_default_and_a_trip_that_never_fires_changes_no_bit():
    with pytest.warns(UserWarning, match="pull-out"):
        case = StudyCase(wind=SCIGFarm(slip_limit=0.03))
    op = operating_point(case, P=0.5, Vt=1.0, wind_speed=torch.tensor([12.0, 12.0]))
    dist = [Disturbance(fault_time=0.1, fault_duration=0.1),
            Disturbance(fault_time=0.1, fault_duration=0.3)]
    plain = simulate(ClosedLoop(op), dist, t_end=1.0, dt=DT, warn_diverged=False)
    assert plain.t_farm_trip is None and plain.farm_trip is None
    with pytest.raises(ValueError, match="no farm trip"):
        plain.farm_trip_names()
    for (name, *index), value in PINNED.items():
        assert float(getattr(plain, name)[tuple(index)]) == pytest.approx(value, rel=1e-11,
                                                                          abs=1e-14)
    assert plain.t_diverged[1].item() == pytest.approx(0.345, abs=1e-12)
    # a protection whose stages never act goes through the masked trip path: the same bits
    idle = SCIGTrip(undervoltage=((0.01, 100.0),), overspeed_slip=0.9)
    tripless = simulate(ClosedLoop(op), dist, t_end=1.0, dt=DT, warn_diverged=False,
                        farm_trip=idle)
    assert torch.isinf(tripless.t_farm_trip).all() and tripless.farm_trip.tolist() == [0, 0]
    assert tripless.farm_trip_names().tolist() == ["", ""]
    for name in ("x", "Pe", "Vt", "Vm", "P_farm", "Q_farm", "diverged", "t_diverged",
                 "first_violation"):
        assert torch.equal(getattr(tripless, name), getattr(plain, name)), name


def test_the_undervoltage_trip_stops_the_injection_after_its_delay():
    trip = SCIGTrip(undervoltage=((0.5, 0.16),), overspeed_slip=None)
    free = simulate(ClosedLoop(RUNAWAY_OP), LONG_FAULT, t_end=2.5, dt=DT, warn_diverged=False)
    res = simulate(ClosedLoop(RUNAWAY_OP), LONG_FAULT, t_end=2.5, dt=DT, warn_diverged=False,
                   farm_trip=trip)
    # the fault at bus m holds V_m below 0.5 pu from 0.1 s: the stage acts 0.16 s later
    assert float(res.Vm[int(round(0.1 / DT))]) < 0.5
    assert float(res.t_farm_trip) == pytest.approx(0.1 + 0.16, abs=1e-9)
    assert res.farm_trip_names() == "undervoltage" and int(res.farm_trip) == 1
    k = int(round(float(res.t_farm_trip) / DT))
    assert torch.all(res.P_farm[k:] == 0.0) and torch.all(res.Q_farm[k:] == 0.0)
    assert float(res.P_farm[:k].abs().min()) > 0.0  # connected before (also in the fault)
    # until the trip the run is the unprotected one; afterwards the farm's states are frozen
    assert torch.equal(res.x[:k + 1], free.x[:k + 1])
    assert torch.all(res["wind.slip"][k:] == res["wind.slip"][k])
    # disconnected before it ran away, the farm is no longer flagged, and the bus voltage
    # swings about 1 pu instead of sagging with the running-away machine
    assert bool(free.diverged) and not bool(res.diverged)
    last = int(round(1.0 / DT))
    assert float(res.Vm[-last:].mean()) > 0.95 > 0.9 > float(free.Vm[-last:].mean())


def test_the_overspeed_trip_acts_past_its_slip_after_its_delay():
    stage = dict(undervoltage=(), overspeed_slip=0.1)
    runs = [simulate(ClosedLoop(RUNAWAY_OP), LONG_FAULT, t_end=2.0, dt=DT, warn_diverged=False,
                     farm_trip=SCIGTrip(**stage, overspeed_delay=delay)) for delay in (0.0, 0.05)]
    instant, delayed = runs
    assert instant.farm_trip_names() == "overspeed" == delayed.farm_trip_names()
    slip = instant["wind.slip"]
    k0 = int(torch.nonzero(slip < -0.1)[0])  # the first step that starts beyond the limit
    # trips the farm at its end without a delay, 0.05 s after its start with one
    assert float(instant.t_farm_trip) == pytest.approx(float(instant.t[k0]) + DT, abs=1e-9)
    assert float(delayed.t_farm_trip) == pytest.approx(float(instant.t[k0]) + 0.05, abs=1e-9)
    k = k0 + 1
    assert torch.all(instant.P_farm[k:] == 0.0) and float(instant.P_farm[k - 1]) != 0.0
    assert torch.all(slip[k:] == slip[k])  # the disconnected farm's states are frozen
    assert not instant.diverged and not delayed.diverged


def test_the_trip_is_per_element_in_a_batch_and_float32_follows():
    op = operating_point(CASE, P=0.3, Vt=1.0, wind_speed=torch.tensor([20.0, 20.0]))
    trip = SCIGTrip(undervoltage=(), overspeed_slip=0.1)
    dist = [Disturbance(fault_time=0.1, fault_duration=0.1), LONG_FAULT]
    res = simulate(ClosedLoop(op), dist, t_end=1.5, dt=DT, warn_diverged=False, farm_trip=trip)
    assert res.farm_trip_names().tolist() == ["", "overspeed"]
    assert math.isinf(res.t_farm_trip[0]) and 0.3 < float(res.t_farm_trip[1]) < 1.0
    alone = simulate(ClosedLoop(operating_point(CASE, P=0.3, Vt=1.0, wind_speed=20.0)), dist[0],
                     t_end=1.5, dt=DT, warn_diverged=False)
    torch.testing.assert_close(res.x[0], alone.x, rtol=0, atol=1e-12)
    r32 = simulate(ClosedLoop(op.to(torch.float32)), dist, t_end=1.5, dt=DT,
                   warn_diverged=False, farm_trip=trip)
    assert r32.t_farm_trip.dtype == torch.float32
    assert float(r32.t_farm_trip[1]) == pytest.approx(float(res.t_farm_trip[1]), abs=2 * DT)


@pytest.mark.parametrize("kwargs, field", [
    ({"undervoltage": ((0.0, 1.0),)}, "undervoltage"),
    ({"undervoltage": ((0.8, -1.0),)}, "undervoltage"),
    ({"undervoltage": ((0.8,),)}, "undervoltage"),
    ({"undervoltage": 0.8}, "undervoltage"),
    ({"overspeed_slip": 0.0}, "overspeed_slip"),
    ({"overspeed_slip": 1.5}, "overspeed_slip"),
    ({"overspeed_delay": math.nan}, "overspeed_delay"),
    ({"undervoltage": (), "overspeed_slip": None}, "stage"),
])
def test_bad_trip_settings_raise_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        SCIGTrip(**kwargs)


def test_a_trip_needs_an_scig_farm():
    from powersys import WindFarm
    loop = ClosedLoop(operating_point(StudyCase(wind=WindFarm()), P=0.5, Vt=1.0,
                                      wind_speed=12.0))
    with pytest.raises(ValueError, match="farm_trip"):
        simulate(loop, None, t_end=0.1, dt=0.01, farm_trip=SCIGTrip())
    with pytest.raises(TypeError, match="farm_trip"):
        simulate(ClosedLoop(RUNAWAY_OP), None, t_end=0.1, dt=0.01, farm_trip=0.8)
