"""powersys.loadflow: Newton-Raphson against closed forms, a textbook case and scipy.

References: the two-bus quadratic in |V2|^2, the lossless transfer P = V1 V2 sin(θ)/x, Grainger &
Stevenson's four-bus example (Power System Analysis, 1994, Example 9.5, published to three
decimals), scipy.optimize.fsolve from a different start, finite differences of full re-solves
and torch.autograd.gradcheck.
"""

import dataclasses
import math

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.optimize import fsolve

from powersys.loadflow import (
    PQ,
    PV,
    SLACK,
    LoadFlowError,
    LoadFlowResult,
    newton_raphson,
    power_injections,
)
from powersys.ybus import build_ybus

D = torch.float64


def _t(values, dtype=D):
    return torch.tensor(values, dtype=dtype)


def _two_bus(r, x, dtype=D):
    return build_ybus(2, torch.tensor([0]), torch.tensor([1]), _t([r], dtype), _t([x], dtype))


# --------------------------------------------------------------------------- two buses
def test_two_bus_pq_load_against_the_quadratic():
    """Slack E∠0 feeding P_L + jQ_L through r + jx. With V2 the receiving voltage,
    E V2 - |V2|^2 = S_L conj(z) (conj of S = V2 conj(I)), whose modulus gives
    |V2|^4 + (2(P r + Q x) - E^2)|V2|^2 + (P^2 + Q^2)|z|^2 = 0 (high-voltage root) and whose
    imaginary part gives E Im(V2) = Q r - P x."""
    r, x, E = 0.05, 0.4, 1.02
    loads = [(0.2, 0.05), (0.8, 0.3), (1.0, -0.2), (0.5, 0.5), (0.0, 0.0)]
    P_L, Q_L = (np.array(v) for v in zip(*loads, strict=True))
    Y = _two_bus(r, x)
    n = len(loads)
    res = newton_raphson(Y, torch.tensor([SLACK, PQ]),
                         P_spec=torch.stack([torch.zeros(n, dtype=D), -_t(P_L)], -1),
                         Q_spec=torch.stack([torch.zeros(n, dtype=D), -_t(Q_L)], -1),
                         V_spec=_t([E, 1.0]), theta_spec=0.0)
    a = 2 * (P_L * r + Q_L * x) - E**2
    V2_sq = (-a + np.sqrt(a**2 - 4 * (P_L**2 + Q_L**2) * (r**2 + x**2))) / 2
    np.testing.assert_allclose(res.V[:, 1].numpy(), np.sqrt(V2_sq), rtol=0, atol=1e-12)
    np.testing.assert_allclose(res.V[:, 0].numpy(), E, atol=1e-14)
    np.testing.assert_allclose((res.V[:, 1] * torch.sin(res.theta[:, 1])).numpy(),
                               (Q_L * r - P_L * x) / E, atol=1e-12)
    # the slack supplies the load plus the series loss r |I|^2
    I_sq = (P_L**2 + Q_L**2) / V2_sq
    np.testing.assert_allclose(res.P[:, 0].numpy(), P_L + r * I_sq, atol=1e-12)
    np.testing.assert_allclose(res.Q[:, 0].numpy(), Q_L + x * I_sq, atol=1e-12)
    assert res.converged.all() and (res.mismatch < 1e-10).all()


def test_two_bus_against_fsolve_from_another_start():
    r, x, P_L, Q_L = 0.1, 0.3, 0.6, 0.3

    def equations(z):
        th, v = z
        V2 = v * np.exp(1j * th)
        S2 = V2 * np.conj((V2 - 1.0) / complex(r, x))
        return [S2.real + P_L, S2.imag + Q_L]

    th_ref, v_ref = fsolve(equations, [-0.3, 0.8], xtol=1e-14)
    res = newton_raphson(_two_bus(r, x), torch.tensor([SLACK, PQ]), _t([0.0, -P_L]),
                         _t([0.0, -Q_L]), _t([1.0, 1.0]), _t([0.0, 0.0]))
    assert res.V[1].item() == pytest.approx(v_ref, abs=1e-10)
    assert res.theta[1].item() == pytest.approx(th_ref, abs=1e-10)


@pytest.mark.parametrize("P", [0.1, 0.9, 1.5])
def test_lossless_pv_transfer(P):
    """P = V1 V2 sin(θ2 - θ1) / x exactly, the PV bus holding its voltage."""
    x, V1, V2, th1 = 0.5, 1.05, 0.98, 0.2
    res = newton_raphson(_two_bus(0.0, x), torch.tensor([SLACK, PV]), _t([0.0, P]),
                         _t([0.0, 0.0]), _t([V1, V2]), _t([th1, 0.0]))
    assert res.V.tolist() == pytest.approx([V1, V2], abs=1e-14)
    assert res.theta[0].item() == pytest.approx(th1, abs=1e-14)
    delta = res.theta[1].item() - th1
    assert delta == pytest.approx(math.asin(P * x / (V1 * V2)), abs=1e-12)
    assert res.P.tolist() == pytest.approx([-P, P], abs=1e-12)  # lossless


def test_grainger_stevenson_four_bus_example():
    """Example 9.5 of Grainger & Stevenson (100 MVA base), results to the book's digits."""
    half_b = [0.05125, 0.03875, 0.03875, 0.06375]
    Y = build_ybus(4, torch.tensor([0, 0, 1, 2]), torch.tensor([1, 2, 3, 3]),
                   _t([0.01008, 0.00744, 0.00744, 0.01272]),
                   _t([0.05040, 0.03720, 0.03720, 0.06360]), 2 * _t(half_b))
    P_load, Q_load = _t([0.50, 1.70, 2.00, 0.80]), _t([0.3099, 1.0535, 1.2394, 0.4958])
    P_gen = _t([0.0, 0.0, 0.0, 3.18])
    res = newton_raphson(Y, torch.tensor([SLACK, PQ, PQ, PV]), P_gen - P_load, -Q_load,
                         _t([1.0, 1.0, 1.0, 1.02]), torch.zeros(4, dtype=D))
    assert res.V.numpy().round(3).tolist() == [1.0, 0.982, 0.969, 1.02]
    assert torch.rad2deg(res.theta).numpy().round(3).tolist() == [0.0, -0.976, -1.872, 1.523]
    assert round((res.P[0] + P_load[0]).item() * 100, 2) == 186.81  # slack generation [MW]
    assert round((res.Q[0] + Q_load[0]).item() * 100, 2) == 114.50  # [Mvar]
    assert res.iterations.item() <= 5


# --------------------------------------------------------------------------- a test system
def _five_bus(x=None, dtype=D):
    f, t = torch.tensor([0, 0, 1, 1, 2, 3]), torch.tensor([1, 2, 2, 3, 4, 4])
    r = _t([0.02, 0.08, 0.06, 0.06, 0.01, 0.08], dtype)
    x = _t([0.06, 0.24, 0.18, 0.18, 0.03, 0.24], dtype) if x is None else x
    b = _t([0.06, 0.05, 0.04, 0.04, 0.02, 0.05], dtype)
    return build_ybus(5, f, t, r, x, b, shunt_b=_t([0.0, 0.0, 0.0, 0.1, 0.0], dtype))


BUS_TYPE = torch.tensor([SLACK, PV, PQ, PQ, PQ])
P5 = _t([0.0, 0.4, -0.45, -0.4, -0.6])
Q5 = _t([0.0, 0.0, -0.3, -0.1, -0.2])
V5 = _t([1.06, 1.05, 1.0, 1.0, 1.0])


def _solve5(Y=None, P=P5, Q=Q5, V=V5, **kw):
    return newton_raphson(_five_bus() if Y is None else Y, BUS_TYPE, P, Q, V, 0.0, **kw)


def test_result_record_and_power_injections():
    res = _solve5()
    assert isinstance(res, LoadFlowResult)
    Vc = res.voltage.detach().numpy()
    S = Vc * np.conj(_five_bus().numpy() @ Vc)  # numpy reference of the injections
    P, Q = power_injections(_five_bus(), res.V, res.theta)
    np.testing.assert_allclose(P.numpy(), S.real, atol=1e-13)
    np.testing.assert_allclose(Q.numpy(), S.imag, atol=1e-13)
    np.testing.assert_allclose(res.P.numpy()[1:], P5.numpy()[1:], atol=1e-10)
    np.testing.assert_allclose(res.Q.numpy()[2:], Q5.numpy()[2:], atol=1e-10)
    np.testing.assert_allclose(res.V.numpy()[:2], V5.numpy()[:2], atol=1e-12)
    assert not res.at_limit.any() and res.converged.item() and res.iterations.item() <= 6
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.V = res.V


# --------------------------------------------------------------------------- derivatives
def test_gradcheck_against_specs_and_line_reactance():
    x0 = _t([0.06, 0.24, 0.18, 0.18, 0.03, 0.24])

    def fn(P, Q, V, x):
        res = newton_raphson(_five_bus(x), BUS_TYPE, P, Q, V, 0.0, tol=1e-12)
        return torch.cat([res.theta, res.V])

    args = [v.clone().requires_grad_() for v in (P5, Q5, V5, x0)]
    assert torch.autograd.gradcheck(fn, args, atol=1e-6, rtol=1e-5)


def test_gradient_matches_finite_differences_of_full_resolves():
    """d(slack generation + Σ V^2)/d(line reactance, load, slack angle) by central differences."""
    x0 = _t([0.06, 0.24, 0.18, 0.18, 0.03, 0.24])

    def objective(x, P, theta_slack):
        res = newton_raphson(_five_bus(x), BUS_TYPE, P, Q5, V5,
                             torch.stack([theta_slack, *[torch.zeros((), dtype=D)] * 4]))
        return res.P[0] + (res.V**2).sum() + res.theta[4]

    x = x0.clone().requires_grad_()
    P = P5.clone().requires_grad_()
    th = torch.tensor(0.1, dtype=D, requires_grad=True)
    objective(x, P, th).backward()
    h = 1e-6
    for k in range(6):
        e = torch.zeros(6, dtype=D)
        e[k] = h
        fd = (objective(x0 + e, P5, th.detach()) - objective(x0 - e, P5, th.detach())) / (2 * h)
        assert x.grad[k].item() == pytest.approx(fd.item(), rel=1e-6, abs=1e-8)
    for k in range(1, 5):
        e = torch.zeros(5, dtype=D)
        e[k] = h
        fd = (objective(x0, P5 + e, th.detach()) - objective(x0, P5 - e, th.detach())) / (2 * h)
        assert P.grad[k].item() == pytest.approx(fd.item(), rel=1e-6, abs=1e-8)
    assert P.grad[0].item() == 0.0  # P_spec at the slack does not enter the equations
    assert th.grad.item() == pytest.approx(1.0, abs=1e-10)  # every angle moves with the slack's


def test_gradient_through_a_reactive_limit():
    """At a limit the bus's V_spec has no effect and Q_max acts like a load's Q_spec."""
    q_max = torch.tensor([math.inf, 0.1, math.inf, math.inf, math.inf], dtype=D,
                         requires_grad=True)
    V = V5.clone().requires_grad_()
    res = _solve5(V=V, Q_max=q_max)
    assert res.at_limit.tolist() == [False, True, False, False, False]
    res.V[4].backward()
    assert V.grad[1].item() == 0.0 and V.grad[0].item() > 0
    h = 1e-6
    plus = _solve5(Q_max=q_max.detach() + _t([0, h, 0, 0, 0])).V[4]
    minus = _solve5(Q_max=q_max.detach() - _t([0, h, 0, 0, 0])).V[4]
    assert q_max.grad[1].item() == pytest.approx(((plus - minus) / (2 * h)).item(), rel=1e-6)
    assert q_max.grad[1].item() > 0  # more reactive support, higher voltage


# --------------------------------------------------------------------------- batching
def test_a_batch_equals_its_elements_solved_one_by_one():
    rng = np.random.default_rng(0)
    batch = 4
    x = _t(rng.uniform(0.8, 1.2, (batch, 6)) * [0.06, 0.24, 0.18, 0.18, 0.03, 0.24])
    P = P5 * _t(rng.uniform(0.5, 1.5, (batch, 1)))
    Q = Q5 * _t(rng.uniform(0.5, 1.5, (batch, 5)))
    Y = _five_bus(x)
    res = _solve5(Y, P, Q)
    assert res.V.shape == (batch, 5) and res.iterations.shape == (batch,)
    for k in range(batch):
        one = _solve5(Y[k], P[k], Q[k])
        torch.testing.assert_close(res.V[k], one.V, rtol=0, atol=1e-13)
        torch.testing.assert_close(res.theta[k], one.theta, rtol=0, atol=1e-13)
        assert res.iterations[k] == one.iterations
    # a shared Y broadcasts against batched injections, and 2-D batches work
    grid = _solve5(_five_bus(), P.reshape(2, 2, 5), Q.reshape(2, 2, 5))
    assert grid.V.shape == (2, 2, 5) and grid.mismatch.shape == (2, 2)


def test_float32_solves_to_its_precision():
    """float32: the tolerance is raised to the rounding floor of the dtype (module docstring);
    the result agrees with float64 to about 1e-6 pu."""
    ref = _solve5()
    res = _solve5(_five_bus(dtype=torch.float32), P5.float(), Q5.float(), V5.float())
    assert res.V.dtype == torch.float32 and res.converged.item()
    assert res.mismatch.item() < 1e-4
    np.testing.assert_allclose(res.V.double().numpy(), ref.V.numpy(), atol=1e-5)
    np.testing.assert_allclose(res.theta.double().numpy(), ref.theta.numpy(), atol=1e-5)


# --------------------------------------------------------------------------- reactive limits
def test_tight_q_max_holds_the_generator_at_the_limit():
    Q_load = _t([0.0, 0.05, 0.0, 0.0, 0.0])
    free = _solve5(Q=Q5 - Q_load, Q_load=Q_load)
    q_free = (free.Q[1] + Q_load[1]).item()
    assert q_free > 0.15  # the unlimited generator would produce this much
    q_max = _t([[math.inf, 0.1, math.inf, math.inf, math.inf],
                [math.inf, math.inf, math.inf, math.inf, math.inf]])
    res = _solve5(Q=Q5 - Q_load, Q_load=Q_load, Q_max=q_max)
    assert res.at_limit.tolist() == [[False, True, False, False, False], [False] * 5]
    assert (res.Q[0, 1] + Q_load[1]).item() == pytest.approx(0.1, abs=1e-10)
    assert res.V[0, 1].item() < V5[1].item() - 1e-3
    assert res.V[1, 1].item() == pytest.approx(V5[1].item(), abs=1e-12)
    torch.testing.assert_close(res.V[1], free.V)
    # the same as declaring the bus PQ with its generation at the limit
    Q_pq = Q5.clone()
    Q_pq[1] = 0.1 - Q_load[1]
    as_pq = newton_raphson(_five_bus(), torch.tensor([SLACK, PQ, PQ, PQ, PQ]), P5, Q_pq, V5,
                           0.0)
    torch.testing.assert_close(res.V[0], as_pq.V, rtol=0, atol=1e-12)


def test_pv_pq_switching_switches_a_bus_back():
    """Two generators, both outside their limits at first: once the first is held at Q_max the
    voltages sag and the second, held at Q_min, falls below its set point and goes back to PV.
    The final state satisfies the PV-PQ complementarity at every generator."""
    Y = build_ybus(4, torch.tensor([0, 1, 2, 1]), torch.tensor([3, 3, 3, 2]),
                   _t([0.01, 0.01, 0.01, 0.005]), _t([0.1, 0.1, 0.1, 0.05]))
    bt = torch.tensor([SLACK, PV, PV, PQ])
    P, Q = _t([0.0, 0.5, 0.5, -1.5]), _t([0.0, 0.0, 0.0, -0.8])
    V_set = _t([1.0, 1.05, 1.0, 1.0])
    q_min, q_max = _t([-9, -9, -0.05, -9]), _t([9, 0.3, 9, 9])
    free = newton_raphson(Y, bt, P, Q, V_set)
    assert free.Q[1] > q_max[1] and free.Q[2] < q_min[2]  # both violate at first
    res = newton_raphson(Y, bt, P, Q, V_set, Q_min=q_min, Q_max=q_max)
    assert res.at_limit.tolist() == [False, True, False, False]
    for k in (1, 2):
        q, v = res.Q[k].item(), res.V[k].item()
        if res.at_limit[k]:
            assert (q == pytest.approx(q_max[k].item(), abs=1e-10) and v <= V_set[k]) or \
                (q == pytest.approx(q_min[k].item(), abs=1e-10) and v >= V_set[k])
        else:
            assert q_min[k] <= q <= q_max[k] and v == pytest.approx(V_set[k].item(), abs=1e-12)


# --------------------------------------------------------------------------- failures
def test_a_load_beyond_the_nose_raises_naming_the_element():
    """Lossless 2-bus: the largest transferable power at unity power factor is E^2 / (2x)."""
    P_nose = 1.0 / (2 * 0.5)
    P = torch.stack([torch.zeros(3, dtype=D), -_t([0.5, 0.9, 3.0]) * P_nose], -1)
    with pytest.raises(LoadFlowError, match=r"batch element\(s\) \[\(2,\)\]") as info:
        newton_raphson(_two_bus(0.0, 0.5), torch.tensor([SLACK, PQ]), P,
                       torch.zeros(2, dtype=D), torch.ones(2, dtype=D), 0.0)
    err = info.value
    assert isinstance(err, ValueError)
    assert err.batch_index == (2,) and err.bus_index == 1 and err.mismatch > 1e-3
    assert [f[0] for f in err.failures] == [(2,)]
    res = newton_raphson(_two_bus(0.0, 0.5), torch.tensor([SLACK, PQ]), P,
                         torch.zeros(2, dtype=D), torch.ones(2, dtype=D), 0.0,
                         raise_on_failure=False)
    assert res.converged.tolist() == [True, True, False]
    assert torch.isfinite(res.V).all()


def test_input_errors():
    Y, bt = _five_bus(), BUS_TYPE
    with pytest.raises(ValueError, match="no slack bus"):
        newton_raphson(Y, torch.tensor([PV, PV, PQ, PQ, PQ]), P5, Q5, V5, 0.0)
    with pytest.raises(ValueError, match=r"bus_type\[2\] = 5"):
        newton_raphson(Y, torch.tensor([SLACK, PV, 5, PQ, PQ]), P5, Q5, V5, 0.0)
    with pytest.raises(ValueError, match=r"bus_type must have shape \(5,\).*\(4,\)"):
        newton_raphson(Y, bt[:4], P5, Q5, V5, 0.0)
    bad = P5.clone()
    bad[3] = math.nan
    with pytest.raises(ValueError, match="P_spec must not contain NaN.*bus 3"):
        newton_raphson(Y, bt, bad, Q5, V5, 0.0)
    with pytest.raises(ValueError, match="V_spec must not contain NaN or inf"):
        newton_raphson(Y, bt, P5, Q5, V5 * math.inf, 0.0)
    with pytest.raises(ValueError, match="Y \\(real part\\) must not contain"):
        newton_raphson(Y * math.nan, bt, P5, Q5, V5, 0.0)
    with pytest.raises(ValueError, match=r"Q_spec must have shape \(\.\.\., 5\).*\(4,\)"):
        newton_raphson(Y, bt, P5, Q5[:4], V5, 0.0)
    with pytest.raises(ValueError, match="batch shapes do not broadcast"):
        newton_raphson(Y, bt, P5.expand(2, 5), Q5.expand(3, 5), V5, 0.0)
    with pytest.raises(ValueError, match="Q_min must not exceed Q_max.*bus 1"):
        newton_raphson(Y, bt, P5, Q5, V5, 0.0, Q_min=_t([0, 1, 0, 0, 0]),
                       Q_max=_t([0, 0.5, 0, 0, 0]))
    with pytest.raises(ValueError, match="V_spec must be > 0 at PV and slack buses.*bus 1"):
        newton_raphson(Y, bt, P5, Q5, _t([1.0, 0.0, 1, 1, 1]), 0.0)
    with pytest.raises(ValueError, match="tol must be finite and > 0"):
        newton_raphson(Y, bt, P5, Q5, V5, 0.0, tol=0.0)
    with pytest.raises(TypeError, match="Y must be a complex tensor"):
        newton_raphson(Y.real, bt, P5, Q5, V5, 0.0)
    with pytest.raises(ValueError, match=r"Y must have shape \(\.\.\., n, n\)"):
        newton_raphson(Y[:4], bt, P5, Q5, V5, 0.0)


# --------------------------------------------------------------------------- a property
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 6), load=st.floats(0.0, 0.2))
def test_power_balance_of_passive_lossy_networks(seed, n, load):
    """Σ P_i = the series losses Σ r |I|^2 >= 0 (lossy lines, lossless charging). The total
    load (at most ``load``, shared by the buses) stays well inside the transfer limit of the
    weakest radial network drawn (five lines of x = 0.2 in series)."""
    rng = np.random.default_rng(seed)
    f = np.array([int(rng.integers(0, i)) for i in range(1, n)])
    t = np.arange(1, n)
    r, x, b = rng.uniform(0.01, 0.1, n - 1), rng.uniform(0.05, 0.2, n - 1), \
        rng.uniform(0, 0.05, n - 1)
    Y = build_ybus(n, torch.as_tensor(f), torch.as_tensor(t), _t(r), _t(x), _t(b))
    share = load / (n - 1)
    P = _t(np.r_[0.0, -share * rng.uniform(0, 1, n - 1)])
    Q = _t(np.r_[0.0, -share * rng.uniform(-0.5, 1, n - 1)])
    res = newton_raphson(Y, torch.tensor([SLACK] + [PQ] * (n - 1)), P, Q,
                         torch.ones(n, dtype=D), 0.0)
    Vc = res.voltage.numpy()
    I_series = (Vc[f] - Vc[t]) / (r + 1j * x)
    losses = np.sum(r * np.abs(I_series) ** 2)
    assert res.P.sum().item() == pytest.approx(losses, abs=1e-10)
    assert res.P.sum().item() >= -1e-12


def test_an_island_without_a_slack_is_reported_as_a_breakdown():
    Y = build_ybus(4, torch.tensor([0, 2]), torch.tensor([1, 3]), torch.zeros(2, dtype=D),
                   _t([0.1, 0.1]))
    with pytest.raises(LoadFlowError, match="singular Jacobian") as info:
        newton_raphson(Y, torch.tensor([SLACK, PQ, PQ, PQ]), _t([0.0, -0.1, -0.1, 0.1]),
                       torch.zeros(4, dtype=D), torch.ones(4, dtype=D), 0.0)
    assert info.value.batch_index == () and info.value.bus_index in (1, 2, 3)
