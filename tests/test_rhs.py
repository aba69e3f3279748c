"""The prepared right-hand side (powersys.plant.RightHandSide) and the controllers' prepare().

The simulator evaluates a :class:`RightHandSide` in which everything state-independent is
computed once; these tests check that every shortcut it takes (static wind factors, the farm's
"all on" mask, prepared controller coefficients, the warm-started network, inference mode) gives
the same numbers as the plain evaluation, and that gradients still reach the parameters.
"""

from __future__ import annotations

import pytest
import torch

from powersys import (
    ANFISController,
    ClosedLoop,
    Disturbance,
    LeadLag,
    Parallel,
    Signals,
    StudyCase,
    operating_point,
    simulate,
)

F64 = torch.float64
CASE = StudyCase()


def _perturbed(loop: ClosedLoop, seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    x = loop.initial_state()
    return x + 1e-2 * torch.randn(x.shape, generator=g, dtype=F64)


def test_static_wind_factors_equal_recomputed_ones():
    """wind_varies=False (factors computed once, the farm known to be on) = recomputing them."""
    op = operating_point(CASE, P=0.9, Vt=1.0, wind_speed=torch.tensor([8.0, 12.0, 18.0]))
    loop = ClosedLoop(op, tcsc=LeadLag(K=5.0))
    x = _perturbed(loop)
    static = loop.right_hand_side(wind_varies=False)
    varying = loop.right_hand_side(wind_varies=True)
    assert static.terms is not None and static.terms.on is None  # the masking is skipped
    dx_s, aux_s = static(x, loop.Pm)
    dx_v, aux_v = varying(x, loop.Pm, dv=torch.zeros(3, dtype=F64))
    torch.testing.assert_close(dx_s, dx_v, rtol=0, atol=1e-15)
    torch.testing.assert_close(aux_s["Pe"], aux_v["Pe"], rtol=0, atol=1e-15)
    # and ClosedLoop.forward is the same function
    dx_f, _ = loop(x)
    torch.testing.assert_close(dx_f, dx_s, rtol=0, atol=1e-15)


def test_farm_outside_its_wind_range_injects_nothing_and_is_frozen():
    op = operating_point(CASE, P=0.9, Vt=1.0, wind_speed=torch.tensor([3.0, 12.0, 30.0]))
    loop = ClosedLoop(op)
    x = _perturbed(loop, seed=1)
    for rhs in (loop.right_hand_side(wind_varies=False), loop.right_hand_side(wind_varies=True)):
        assert rhs.terms is None or rhs.terms.on is not None  # mixed: the mask is applied
        dx, _ = rhs(x, loop.Pm)
        farm = dx[:, 5:9]
        assert torch.all(farm[[0, 2]] == 0)  # 3 m/s (below cut-in) and 30 m/s (above cut-out)
        assert torch.all(farm[1].abs() > 0)
    # without the farm's injection the network is the closed form of the farm-less case
    sol = loop.solve_network(x)
    bare = ClosedLoop(operating_point(CASE.without_wind(), P=0.9, Vt=1.0)).solve_network(
        torch.cat([x[:, :5], x[:, 9:]], dim=-1))
    torch.testing.assert_close(sol.Id[[0, 2]], bare.Id[[0, 2]], rtol=0, atol=1e-13)


def test_network_iterations_must_be_positive():
    op = operating_point(CASE, P=0.9, Vt=1.0, wind_speed=12.0)
    with pytest.raises(ValueError, match="network_iterations"):
        ClosedLoop(op, network_iterations=0)


def test_default_warm_start_matches_a_converged_network_through_a_fault():
    """Two warm-started Newton iterations per evaluation (the default) vs six: the trajectories
    of a fault at bus m, the fastest transient of the study, agree to 1e-10."""
    op = operating_point(CASE, P=0.5, Vt=1.0, wind_speed=torch.tensor([8.0, 18.0]))
    dist = Disturbance(fault_time=0.5, fault_duration=0.1)
    fast = simulate(ClosedLoop(op), dist, t_end=2.0, dt=0.005)
    tight = simulate(ClosedLoop(op, network_iterations=6), dist, t_end=2.0, dt=0.005)
    assert not fast.diverged.any()
    assert float((fast["delta"] - fast["delta"][..., :1]).abs().max()) > 0.1  # a real swing
    torch.testing.assert_close(fast.x, tight.x, rtol=0, atol=1e-10)


def test_simulate_without_grad_returns_ordinary_tensors_with_the_same_values():
    op = operating_point(CASE, P=0.9, Vt=1.0, wind_speed=12.0)
    loop = ClosedLoop(op, tcsc=LeadLag(K=5.0))
    dist = Disturbance(pm_step_frac=0.1, pm_time=0.1)
    with torch.no_grad():
        fast = simulate(loop, dist, t_end=0.5, dt=0.005)  # runs in inference mode inside
    ref = simulate(loop, dist, t_end=0.5, dt=0.005)
    assert not torch.is_inference(fast.x) and not torch.is_inference(fast.Pe)
    torch.testing.assert_close(fast.x, ref.x.detach(), rtol=0, atol=0)
    # the results can be used under autograd afterwards (inference tensors could not)
    w = torch.ones((), dtype=F64, requires_grad=True)
    (w * fast.x).sum().backward()
    assert w.grad is not None


# ---------------------------------------------------------------------------------------------
# controllers' prepare()
# ---------------------------------------------------------------------------------------------


def _signals(n: int, seed: int) -> Signals:
    g = torch.Generator().manual_seed(seed)
    return Signals(1e-2 * torch.randn(n, generator=g, dtype=F64),
                   1e-1 * torch.randn(n, generator=g, dtype=F64))


def test_leadlag_prepare_is_the_documented_state_space():
    """Prepared lead-lag against its own (A, B, C, D) realisation."""
    ll = LeadLag(K=torch.tensor([3.0, -7.0], dtype=F64), Tw=10.0, T1=0.4, T2=0.05, T3=0.2,
                 T4=0.08)
    z = torch.randn(2, 3, dtype=F64)
    sig = _signals(2, seed=2)
    dz, y = ll.prepare()(z, sig)
    A, B, C, D = ll.state_space()
    u = sig.domega
    torch.testing.assert_close(dz, (A @ z.unsqueeze(-1) + B * u[:, None, None]).squeeze(-1),
                               rtol=1e-13, atol=1e-13)
    torch.testing.assert_close(y, ((C @ z.unsqueeze(-1)).squeeze(-1).squeeze(-1)
                                   + D[:, 0, 0] * u), rtol=1e-13, atol=1e-13)


def test_leadlag_prepare_keeps_gradients_to_the_parameters():
    sig, z = _signals(3, seed=3), torch.randn(3, 3, dtype=F64)

    def out(K, T1, T3):
        ll = LeadLag(K=K, T1=T1, T3=T3, trainable=())
        dz, y = ll.prepare()(z, sig)
        return dz, y

    params = tuple(torch.tensor(v, dtype=F64, requires_grad=True) for v in (4.0, 0.3, 0.2))
    assert torch.autograd.gradcheck(out, params)


def test_anfis_controller_prepare_is_zero_at_rest_and_matches_the_network():
    ctrl = ANFISController(k_e=50.0, k_de=5.0, k_u=0.3, rate_time_constant=None)
    with torch.no_grad():
        ctrl.anfis.consequents.coefficients.normal_(generator=torch.Generator().manual_seed(4))
    fn = ctrl.prepare()
    sig = _signals(5, seed=5)
    z = torch.zeros(5, 0, dtype=F64)
    dz, y = fn(z, sig)
    assert dz.shape == (5, 0)
    feats = torch.stack([50.0 * sig.domega, 5.0 * sig.domega_dot], dim=-1)
    expected = 0.3 * (ctrl.anfis(feats) - ctrl.anfis(torch.zeros(1, 2, dtype=F64)))[:, 0]
    torch.testing.assert_close(y, expected, rtol=1e-14, atol=1e-15)
    zero = Signals(torch.zeros(5, dtype=F64), torch.zeros(5, dtype=F64))
    assert torch.all(fn(z, zero)[1] == 0)


def test_parallel_prepare_sums_its_parts():
    ll = LeadLag(K=2.0)
    an = ANFISController(k_u=0.5, rate_time_constant=None)
    with torch.no_grad():
        an.anfis.consequents.coefficients.normal_(generator=torch.Generator().manual_seed(6))
    par = Parallel(ll, an, limits=(-0.1, 0.1))
    sig = _signals(4, seed=7)
    z = 1e-3 * torch.randn(4, 3, dtype=F64)
    dz, y = par.prepare()(z, sig)
    dz_ll, y_ll = ll(z, sig)
    _, y_an = an(z[:, :0], sig)
    torch.testing.assert_close(dz, dz_ll, rtol=0, atol=0)
    torch.testing.assert_close(y, (y_ll + y_an).clamp(-0.1, 0.1), rtol=0, atol=1e-16)


@pytest.mark.parametrize("farm", ["none", "legacy", "grid", "scig"])
def test_rates_on_unbound_states_equal_the_stacked_call(farm):
    """RightHandSide.rates (what the compiled simulator integrates) is the stacked call
    unbound, for every farm model, both controller slots, a fault and a wind change, with
    batch shapes that differ between the operating points (3,) and the controllers (2, 1)."""
    from powersys import SCIGFarm, WindFarm

    case = {"none": CASE.without_wind(), "legacy": StudyCase(wind=WindFarm(grid_side=False)),
            "grid": CASE, "scig": StudyCase(wind=SCIGFarm())}[farm]
    if farm == "none":
        op = operating_point(case, P=torch.tensor([0.6, 0.8, 0.9]), Vt=1.0)
    else:
        op = operating_point(case, P=0.8, Vt=1.0, wind_speed=torch.tensor([9.0, 12.0, 15.0]))
    loop = ClosedLoop(op, pss=LeadLag(K=torch.tensor([[2.0], [6.0]])),
                      tcsc=LeadLag(K=torch.tensor([[5.0], [-3.0]]), T1=0.2))
    x = _perturbed(loop).expand(2, 3, -1)
    fault = torch.tensor([0.0, 1.0, 0.0], dtype=F64)
    dv = torch.tensor([0.5, -1.0, 0.0], dtype=F64)
    for kwargs in ({}, {"fault": fault}) + (({"dv": dv},) if farm != "none" else ()):
        rhs = loop.right_hand_side(newton=True if "fault" in kwargs else None,
                                   wind_varies="dv" in kwargs)
        dx, aux = rhs(x, loop.Pm, **kwargs)
        rates, aux_r = rhs.rates(x.unbind(-1), loop.Pm, **kwargs)
        assert len(rates) == loop.n_states
        stacked = torch.stack(torch.broadcast_tensors(*rates), dim=-1)
        torch.testing.assert_close(stacked, dx, rtol=0, atol=0)
        assert aux_r.keys() == aux.keys()
        for key in aux:
            torch.testing.assert_close(aux_r[key], aux[key], rtol=0, atol=0)
