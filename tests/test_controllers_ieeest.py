"""The IEEEST (PSS1A) stabiliser: its linear block against the analytic product of its blocks
(numpy at s = jω), the nonlinear equations against the linear block, the structures of zero
time constants (ANDES's), the output limits, gradients and the saved description."""

import json

import numpy as np
import pytest
import scipy.signal
import torch

from powersys import StudyCase, linearize, operating_point
from powersys.controllers import (
    CONTROLLER_REGISTRY,
    IEEEST,
    IEEEST_DEFAULTS,
    IEEEST_PARAMETERS,
    controller_from_dict,
    controller_to_dict,
)
from powersys.linear import close_loop
from powersys.plant import Signals

FULL = dict(A1=0.05, A2=0.002, A3=0.03, A4=0.001, A5=0.02, A6=0.0005, T1=0.15, T2=0.03,
            T3=0.4, T4=0.08, T5=1.4, T6=1.2, KS=20.0)
CASES = {
    "full": (FULL, ("F1_x", "F1_y", "F2_x1", "F2_x2", "LL1_x", "LL2_x", "WO_x")),
    "no_filter": ({**FULL, **{f"A{i}": 0.0 for i in range(1, 7)}}, ("LL1_x", "LL2_x", "WO_x")),
    "first_order_F1": ({**FULL, "A2": 0.0}, ("F1_y", "F2_x1", "F2_x2", "LL1_x", "LL2_x", "WO_x")),
    # ANDES's LeadLag2ndOrd(zero_out=True): A4 = 0 bypasses F2, A3, A5, A6 included
    "F2_bypassed": ({**FULL, "A4": 0.0}, ("F1_x", "F1_y", "LL1_x", "LL2_x", "WO_x")),
    # ANDES's LeadLag(zero_out=True): T2 = 0 bypasses LL1, T1 included
    "LL1_bypassed": ({**FULL, "T2": 0.0}, ("F1_x", "F1_y", "F2_x1", "F2_x2", "LL2_x", "WO_x")),
    "lag_not_washout": ({**FULL, "T5": 0.0, "A1": 0.0, "A2": 0.0},
                        ("F2_x1", "F2_x2", "LL1_x", "LL2_x", "WO_x")),
}


def _analytic(p, s, *, f2=True, ll1=True, ll2=True, washout=True):
    """The blocks' product at complex ``s`` (numpy), with ANDES's bypasses."""
    h = 1.0 / (1 + p["A1"] * s + p["A2"] * s**2)
    if f2:
        h = h * (1 + p["A5"] * s + p["A6"] * s**2) / (1 + p["A3"] * s + p["A4"] * s**2)
    if ll1:
        h = h * (1 + p["T1"] * s) / (1 + p["T2"] * s)
    if ll2:
        h = h * (1 + p["T3"] * s) / (1 + p["T4"] * s)
    wo = p["KS"] * p["T5"] * s if washout else p["KS"]
    return h * wo / (1 + p["T6"] * s)


def _block_response(ctrl, s):
    A, B, C, D = (m.detach().numpy() for m in ctrl.linear_block())
    n = A.shape[-1]
    return np.array([(C @ np.linalg.solve(sk * np.eye(n) - A, B) + D)[0, 0] for sk in s])


@pytest.mark.parametrize("case", list(CASES))
def test_linear_block_is_the_product_of_the_blocks(case):
    params, names = CASES[case]
    ctrl = IEEEST(**params, trainable=())
    assert ctrl.state_names == names and ctrl.n_states == len(names)
    w = np.array([0.05, 0.5, 2.0, 6.3, 15.0, 60.0, 300.0])
    s = 1j * w
    ref = _analytic(params, s, f2=params["A4"] > 0, ll1=params["T2"] > 0,
                    washout=params["T5"] > 0)
    got = _block_response(ctrl, s)
    np.testing.assert_allclose(got, ref, rtol=1e-10)
    np.testing.assert_allclose(ctrl.frequency_response(torch.tensor(w)).numpy(), ref,
                               rtol=1e-12)
    # the input is the speed deviation's column; the rate's column is zero
    A, B, C, D = ctrl.linear_block()
    assert B.shape == (len(names), 2) and D.shape == (1, 2)
    assert bool((B[:, 1] == 0).all()) and float(D[0, 1]) == 0.0


def test_the_filter_with_zero_constants_is_one():
    """A1..A6 = 0: no filter states, and the response is the lead-lags and washout alone."""
    params = {**FULL, **{f"A{i}": 0.0 for i in range(1, 7)}}
    ctrl = IEEEST(**params)
    s = 1j * np.array([0.3, 3.0, 30.0])
    p = params
    ref = (p["KS"] * p["T5"] * s / (1 + p["T6"] * s) * (1 + p["T1"] * s) / (1 + p["T2"] * s)
           * (1 + p["T3"] * s) / (1 + p["T4"] * s))
    np.testing.assert_allclose(_block_response(ctrl, s), ref, rtol=1e-12)
    A, _, _, _ = ctrl.linear_block()
    assert bool(torch.isfinite(A).all()) and A.shape == (3, 3)


def test_a_batch_of_parameters_gives_a_batch_of_blocks():
    KS = torch.tensor([[5.0], [10.0], [20.0]], dtype=torch.float64)
    T1 = torch.tensor([[0.1], [0.2], [0.3]], dtype=torch.float64)
    ctrl = IEEEST(**{**FULL, "KS": KS, "T1": T1}, trainable=())
    A, B, C, D = ctrl.linear_block()
    assert A.shape == (3, 1, 7, 7) and B.shape == (3, 1, 7, 2) and D.shape == (3, 1, 1, 2)
    for k in range(3):
        one = IEEEST(**{**FULL, "KS": float(KS[k, 0]), "T1": float(T1[k, 0])})
        for m, ref in zip((A, B, C, D), one.linear_block(), strict=True):
            torch.testing.assert_close(m[k, 0], ref, rtol=1e-14, atol=1e-14)


@pytest.mark.parametrize("case", list(CASES))
def test_nonlinear_equations_equal_the_linear_block_inside_the_limits(case):
    params, _ = CASES[case]
    ctrl = IEEEST(**params, limits=(-0.3, 0.3))
    gen = np.random.default_rng(1)
    z = torch.tensor(gen.normal(0, 1e-7, (20, ctrl.n_states)))
    u = torch.tensor(gen.normal(0, 1e-7, 20))
    dz, y = ctrl(z, Signals(u, torch.zeros_like(u)))
    A, B, C, D = ctrl.linear_block()
    x = torch.cat([u[:, None], torch.zeros_like(u)[:, None]], -1)
    A, B, C, D = (m.detach() for m in (A, B, C, D))
    dz, y = dz.detach(), y.detach()
    torch.testing.assert_close(dz, z @ A.T + x @ B.T, rtol=1e-12, atol=1e-18)
    torch.testing.assert_close(y, (z @ C.T + x @ D.T)[:, 0], rtol=1e-12, atol=1e-18)
    assert float(y.abs().max()) < 0.3  # the test stayed inside the limits
    # at rest: no motion, no output
    dz0, y0 = ctrl(torch.zeros(ctrl.n_states, dtype=torch.float64),
                   Signals(torch.tensor(0.0, dtype=torch.float64), torch.tensor(0.0)))
    assert float(dz0.detach().abs().max()) == 0.0 and float(y0.detach()) == 0.0


@pytest.mark.parametrize("case", ["full", "lag_not_washout"])
def test_step_response_equals_the_analytic_transfer_function(case):
    """A speed step integrated through the nonlinear equations (RK4, inside the limits)
    against scipy's step response of the analytic transfer function (polynomial products)."""
    params, _ = CASES[case]
    p = {**params, "KS": 1.0}
    ctrl = IEEEST(**p, limits=None, trainable=())
    fn = ctrl.prepare()
    num = np.polymul(np.polymul([p["A6"], p["A5"], 1.0], [p["T1"], 1.0]), [p["T3"], 1.0])
    num = np.polymul(num, [p["T5"], 0.0] if p["T5"] > 0 else [1.0])
    den = np.polymul(np.polymul([p["A2"], p["A1"], 1.0], [p["A4"], p["A3"], 1.0]),
                     np.polymul(np.polymul([p["T2"], 1.0], [p["T4"], 1.0]), [p["T6"], 1.0]))
    dt, n = 1e-3, 1500
    t = np.arange(n + 1) * dt
    _, ref = scipy.signal.step(scipy.signal.lti(np.trim_zeros(num, "f"),
                                                np.trim_zeros(den, "f")), T=t)
    du = torch.tensor(1.0, dtype=torch.float64)
    sig = Signals(du, torch.tensor(0.0, dtype=torch.float64))
    z = torch.zeros(ctrl.n_states, dtype=torch.float64)
    out = [float(fn(z, sig)[1])]
    for _ in range(n):
        k1 = fn(z, sig)[0]
        k2 = fn(z + 0.5 * dt * k1, sig)[0]
        k3 = fn(z + 0.5 * dt * k2, sig)[0]
        k4 = fn(z + dt * k3, sig)[0]
        z = z + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(float(fn(z, sig)[1]))
    scale = np.abs(ref).max()
    np.testing.assert_allclose(np.array(out[1:]) / scale, ref[1:] / scale, rtol=0, atol=1e-7)


def test_output_limits_clip():
    ctrl = IEEEST(**FULL, limits=(-0.1, 0.2))
    assert (ctrl.LSMIN, ctrl.LSMAX) == (-0.1, 0.2)
    z = torch.zeros(4, ctrl.n_states, dtype=torch.float64)
    u = torch.tensor([1.0, -1.0, 1e-6, -1e-6], dtype=torch.float64)
    sig = Signals(u, torch.zeros_like(u))
    assert ctrl(z, sig)[1].detach().tolist() == [0.0] * 4  # F1 has no feedthrough
    z[:, 1] = u  # F1_y = u: now the signal passes, with the feedthrough of the rest
    hf = (FULL["KS"] * FULL["T5"] / FULL["T6"] * FULL["A6"] / FULL["A4"]
          * FULL["T1"] / FULL["T2"] * FULL["T3"] / FULL["T4"])
    y = ctrl(z, sig)[1].detach()
    assert y.tolist()[:2] == [0.2, -0.1]
    assert float(y[2]) == pytest.approx(1e-6 * hf, rel=1e-12)
    assert float(y[3]) == pytest.approx(-1e-6 * hf, rel=1e-12)
    # ANDES's default limits, and none
    assert IEEEST().limits == (-0.3, 0.3)
    free = IEEEST(**FULL, limits=None)
    assert float(free(z, sig)[1][0].detach()) == pytest.approx(hf, rel=1e-12)


def test_gradcheck_of_the_equations():
    """float64 gradcheck in the states, the input and the parameters (fixed tensors keep
    their graph, the GA population's way)."""
    names = ("KS", "T1", "T2", "T3", "T5", "T6", "A1", "A2", "A4", "A5", "A6")
    gen = np.random.default_rng(2)
    z = torch.tensor(gen.normal(0, 0.1, (3, 7)), requires_grad=True)
    u = torch.tensor(gen.normal(0, 0.1, 3), requires_grad=True)
    values = [torch.tensor(FULL[n], dtype=torch.float64, requires_grad=True) for n in names]

    def f(z, u, *p):
        ctrl = IEEEST(**{**FULL, **dict(zip(names, p, strict=True))}, limits=None,
                      trainable=())
        return ctrl(z, Signals(u, torch.zeros_like(u)))

    assert torch.autograd.gradcheck(f, (z, u, *values), eps=1e-7, atol=1e-6, rtol=1e-6)


def test_gradients_reach_the_parameters_through_the_linear_block():
    ctrl = IEEEST(**FULL)
    A, B, C, D = ctrl.linear_block()
    (A.sum() + B.sum() + C.sum() + D.sum()).backward()
    assert all(getattr(ctrl, n).grad is not None and float(getattr(ctrl, n).grad) != 0.0
               for n in ("KS", "T1", "T3"))
    assert not isinstance(ctrl.T2, torch.nn.Parameter)


def test_description_round_trips_through_json():
    ctrl = IEEEST(**{**FULL, "KS": torch.tensor([[3.0], [4.5]], dtype=torch.float64)},
                  limits=(-0.05, None), trainable=("KS", "T5"))
    data = json.loads(json.dumps(controller_to_dict(ctrl), allow_nan=False))
    assert data["type"] == "IEEEST" and data["limits"] == [-0.05, None]
    assert set(data) == {"type", *IEEEST_PARAMETERS, "limits", "trainable", "signal"}
    back = controller_from_dict(data)
    assert isinstance(back, IEEEST) and back.to_dict() == ctrl.to_dict()
    assert back.state_names == ctrl.state_names and back.trainable == ("KS", "T5")
    z = torch.full((2, 1, ctrl.n_states), 0.01, dtype=torch.float64)
    sig = Signals(torch.tensor(0.02, dtype=torch.float64), torch.tensor(0.0))
    for a, b in zip(ctrl(z, sig), back(z, sig), strict=True):
        assert torch.equal(a, b)
    assert CONTROLLER_REGISTRY["IEEEST"] is IEEEST
    # a description without limits takes ANDES's
    plain = {k: v for k, v in IEEEST().to_dict().items() if k != "limits"}
    assert IEEEST.from_dict(plain).limits == (-0.3, 0.3)


@pytest.mark.parametrize("data, match", [
    ({**IEEEST_DEFAULTS, "T7": 1.0}, "unknown key"),
    ({k: v for k, v in IEEEST_DEFAULTS.items() if k != "T6"}, "missing key"),
    ({**IEEEST_DEFAULTS, "T1": float("nan")}, "non-finite"),
    ({**IEEEST_DEFAULTS, "type": "LeadLag"}, "'type' is 'LeadLag'"),
    ({**IEEEST_DEFAULTS, "T2": -0.1}, "T2 must be non-negative"),
])
def test_invalid_descriptions_are_refused(data, match):
    with pytest.raises(ValueError, match="not a valid IEEEST description") as info:
        IEEEST.from_dict(data)
    assert match in str(info.value)


@pytest.mark.parametrize("kwargs, match", [
    (dict(T6=0.0), "T6 must be positive"),
    (dict(A3=-1.0), "A3 must be non-negative"),
    (dict(KS=True), "KS must be a real number"),
    (dict(T2=torch.tensor([0.0, 0.1])), "T2 must be zero throughout or positive throughout"),
    (dict(A2=0.0, A1=0.0, trainable=("A1",)), "which this structure does not use"),
    (dict(T4=0.0, trainable=("KS", "T3")), r"\['T3'\]"),
    (dict(signal="power"), "signal must be one of"),
    (dict(trainable=("K",)), "unknown parameters"),
    (dict(limits=(0.1, -0.1)), "low < high"),
])
def test_bad_arguments_are_refused(kwargs, match):
    with pytest.raises((TypeError, ValueError), match=match):
        IEEEST(**kwargs)


def test_the_rate_signal_can_be_the_input():
    ctrl = IEEEST(**FULL, signal="domega_dot")
    _, B, _, D = (m.detach() for m in ctrl.linear_block())
    assert bool((B[:, 0] == 0).all()) and bool((B[:, 1] != 0).any())
    assert float(D[0, 0]) == 0.0


def test_closed_loop_linearisation_equals_the_nonlinear_loop():
    """The protocol end to end: ``close_loop`` with the IEEEST's linear block equals the
    autograd Jacobian of the nonlinear SMIB loop with the IEEEST on the exciter input."""
    case = StudyCase()
    op = operating_point(case, P=0.9, Vt=1.0, wind_speed=12.0)
    pss = IEEEST(**{**FULL, "KS": 2.0})
    loop = close_loop(linearize(case, op), pss=pss)
    direct = linearize(case, op, pss=pss)
    assert loop.state_names == direct.state_names
    assert loop.state_names[-pss.n_states:] == tuple(f"pss.{n}" for n in pss.state_names)
    torch.testing.assert_close(loop.A, direct.A, rtol=1e-9, atol=1e-9)
