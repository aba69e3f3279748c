"""powersys.ybus: the bus admittance matrix against hand computations and the physics it encodes.

The references are independent of the module's own assembly: entries written out by hand in
numpy complex arithmetic, the ideal-transformer-plus-series-impedance circuit solved from its
definition, and full-network solves (numpy) for the Kron reduction.
"""

import math

import numpy as np
import pytest
import torch

from powersys.ybus import branch_admittances, build_ybus, islands, kron_reduce

D = torch.float64


def _t(values, dtype=D):
    return torch.tensor(values, dtype=dtype)


def _random_network(rng, n, extra, shunts=True):
    """A connected random network: a random spanning tree plus ``extra`` branches."""
    f = [int(rng.integers(0, i)) for i in range(1, n)]
    t = list(range(1, n))
    for _ in range(extra):
        a, c = rng.choice(n, size=2, replace=False)
        f.append(int(a))
        t.append(int(c))
    m = len(f)
    data = dict(r=rng.uniform(0.005, 0.05, m), x=rng.uniform(0.02, 0.3, m),
                b=rng.uniform(0.0, 0.1, m))
    if shunts:
        data["shunt_g"] = rng.uniform(0.01, 0.1, n)
        data["shunt_b"] = rng.uniform(-0.2, 0.2, n)
    return np.array(f), np.array(t), data


def _build(n, f, t, data, **kw):
    args = {k: torch.as_tensor(v, dtype=D) for k, v in data.items()}
    args.update(kw)
    return build_ybus(n, torch.as_tensor(f), torch.as_tensor(t), **args)


# --------------------------------------------------------------------------- hand computation
def test_three_bus_entry_by_entry():
    """Two lines with charging, a tap-changing phase shifter 1-2 and a shunt at bus 2."""
    r01, x01, b01 = 0.02, 0.06, 0.06
    r02, x02, b02 = 0.08, 0.24, 0.05
    r12, x12, tap, phi = 0.01, 0.10, 0.95, 0.1
    g2, bs2 = 0.01, 0.2
    Y = build_ybus(3, torch.tensor([0, 0, 1]), torch.tensor([1, 2, 2]),
                   _t([r01, r02, r12]), _t([x01, x02, x12]), _t([b01, b02, 0.0]),
                   _t([1.0, 1.0, tap]), _t([0.0, 0.0, phi]),
                   shunt_g=_t([0.0, 0.0, g2]), shunt_b=_t([0.0, 0.0, bs2]))
    assert Y.dtype == torch.complex128 and Y.shape == (3, 3)
    y01, y02, y12 = 1 / complex(r01, x01), 1 / complex(r02, x02), 1 / complex(r12, x12)
    a = tap * np.exp(1j * phi)  # complex ratio of the from side
    expected = np.array([
        [y01 + 1j * b01 / 2 + y02 + 1j * b02 / 2, -y01, -y02],
        [-y01, y01 + 1j * b01 / 2 + y12 / tap**2, -y12 / np.conj(a)],
        [-y02, -y12 / a, y02 + 1j * b02 / 2 + y12 + g2 + 1j * bs2],
    ])
    np.testing.assert_allclose(Y.numpy(), expected, rtol=1e-13, atol=1e-13)


def test_symmetric_without_taps_and_row_sums_are_the_shunts():
    rng = np.random.default_rng(1)
    f, t, data = _random_network(rng, 7, 4)
    Y = _build(7, f, t, data).numpy()
    np.testing.assert_allclose(Y, Y.T, atol=1e-13)
    # with all voltages 1 pu only the shunts and half the line charging draw current
    charging = np.zeros(7)
    np.add.at(charging, f, data["b"] / 2)
    np.add.at(charging, t, data["b"] / 2)
    np.testing.assert_allclose(Y.sum(1), data["shunt_g"] + 1j * (data["shunt_b"] + charging),
                               atol=1e-12)


def test_tap_changer_against_the_ideal_transformer_circuit():
    """Ideal transformer a = tap e^{j phi} : 1 at the from bus, then z = r + jx and charging."""
    rng = np.random.default_rng(2)
    for _ in range(5):
        r, x, b = rng.uniform(0, 0.05), rng.uniform(0.05, 0.3), rng.uniform(0, 0.1)
        tap, phi = rng.uniform(0.85, 1.15), rng.uniform(-0.5, 0.5)
        Vf, Vt = rng.normal(size=2) + 1j * rng.normal(size=2)
        a = tap * np.exp(1j * phi)
        V_inner = Vf / a  # the transformer's secondary voltage
        I_series = (V_inner - Vt) / complex(r, x)
        I_inner = I_series + 1j * b / 2 * V_inner  # the from-end half of the charging
        I_f = I_inner / np.conj(a)  # lossless: Vf conj(I_f) = V_inner conj(I_inner)
        I_t = -I_series + 1j * b / 2 * Vt
        y_ff, y_ft, y_tf, y_tt = (y.item() for y in branch_admittances(
            _t([r]), _t([x]), _t([b]), _t([tap]), _t([phi])))
        assert y_ff * Vf + y_ft * Vt == pytest.approx(I_f, abs=1e-12)
        assert y_tf * Vf + y_tt * Vt == pytest.approx(I_t, abs=1e-12)
        # with the to end open (and no charging) the secondary sees V_f / a
        y_ff, y_ft, y_tf, y_tt = (y.item() for y in branch_admittances(
            _t([r]), _t([x]), tap=_t([tap]), shift=_t([phi])))
        assert -y_tf / y_tt * Vf == pytest.approx(Vf / a, abs=1e-12)


def test_dtype_and_shapes():
    y = branch_admittances(torch.ones(2, 3, dtype=torch.float32) * 0.01,
                           torch.full((3,), 0.1, dtype=torch.float32))
    assert all(v.dtype == torch.complex64 and v.shape == (2, 3) for v in y)
    Y = build_ybus(3, torch.tensor([0, 1]), torch.tensor([1, 2]),
                   torch.full((4, 2), 0.01), torch.full((2,), 0.1),
                   shunt_b=torch.zeros(5, 1, 3))
    assert Y.shape == (5, 4, 3, 3) and Y.dtype == torch.complex64


# --------------------------------------------------------------------------- Kron reduction
@pytest.mark.parametrize("seed", range(4))
def test_kron_reduction_equals_the_full_solve(seed):
    """Inject currents at the kept buses only, solve the full network, compare I = Y_red V."""
    rng = np.random.default_rng(seed)
    n = 9
    f, t, data = _random_network(rng, n, 5)
    batch = 3
    data = {k: v * rng.uniform(0.7, 1.3, (batch, v.size)) for k, v in data.items()}
    Y = _build(n, f, t, data)
    keep = np.sort(rng.choice(n, size=4, replace=False))
    Y_red = kron_reduce(Y, torch.as_tensor(keep)).numpy()
    assert Y_red.shape == (batch, 4, 4)
    for k in range(batch):
        I = np.zeros(n, complex)
        I[keep] = rng.normal(size=4) + 1j * rng.normal(size=4)
        V = np.linalg.solve(Y[k].numpy(), I)
        np.testing.assert_allclose(Y_red[k] @ V[keep], I[keep], atol=1e-10)


def test_kron_reduce_orders_masks_and_errors():
    Y = build_ybus(3, torch.tensor([0, 1]), torch.tensor([1, 2]), torch.zeros(2, dtype=D),
                   _t([0.1, 0.2]))
    both = kron_reduce(Y, torch.tensor([2, 0]))
    np.testing.assert_allclose(both.imag.numpy(), [[-1 / 0.3, 1 / 0.3], [1 / 0.3, -1 / 0.3]])
    mask = kron_reduce(Y, torch.tensor([True, False, True]))
    torch.testing.assert_close(mask, both)
    assert torch.equal(kron_reduce(Y, torch.arange(3)), Y)
    with pytest.raises(ValueError, match="repeat"):
        kron_reduce(Y, torch.tensor([0, 0]))
    with pytest.raises(ValueError, match=r"\[0, 2\]"):
        kron_reduce(Y, torch.tensor([0, 3]))
    # bus 2 hangs on bus 1 only; eliminating both leaves an isolated, singular block
    Y_open = build_ybus(3, torch.tensor([1]), torch.tensor([2]), _t([0.0]), _t([0.1]))
    with pytest.raises(ValueError, match="singular"):
        kron_reduce(Y_open, torch.tensor([0]))


# --------------------------------------------------------------------------- tripping
def test_tripping_a_circuit_equals_removing_it():
    rng = np.random.default_rng(5)
    n = 6
    f, t, data = _random_network(rng, n, 4)
    m = len(f)
    trips = torch.ones(m, m, dtype=torch.bool)
    trips[torch.arange(m), torch.arange(m)] = False  # element k trips branch k
    Y = _build(n, f, t, data, in_service=trips)
    assert Y.shape == (m, n, n)
    for k in range(m):
        keep = np.arange(m) != k
        part = {key: (v[keep] if v.size == m else v) for key, v in data.items()}
        torch.testing.assert_close(Y[k], _build(n, f[keep], t[keep], part), rtol=0, atol=1e-13)


def test_in_service_float_keeps_gradients_of_the_live_branches():
    x = _t([0.1, 0.2, 0.3]).requires_grad_()
    s = _t([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0]])
    Y = build_ybus(3, torch.tensor([0, 1, 0]), torch.tensor([1, 2, 2]), torch.zeros(3, dtype=D),
                   x, in_service=s)
    Y[0].abs().sum().backward()
    assert x.grad[0] != 0 and x.grad[1] == 0 and x.grad[2] != 0


def test_gradcheck_build_ybus():
    f, t = torch.tensor([0, 1, 0]), torch.tensor([1, 2, 2])

    def fn(r, x, b, tap, shift):
        Y = build_ybus(3, f, t, r, x, b, tap, shift, shunt_b=_t([0.0, 0.1, 0.0]))
        return torch.view_as_real(Y)

    args = [_t(v).requires_grad_() for v in ([0.01, 0.02, 0.03], [0.1, 0.2, -0.05],
                                             [0.01, 0.0, 0.02], [1.0, 0.97, 1.05],
                                             [0.0, 0.1, -0.2])]
    assert torch.autograd.gradcheck(fn, args)


# --------------------------------------------------------------------------- errors
def test_errors_name_the_argument_and_branch():
    f, t = torch.tensor([0, 1]), torch.tensor([1, 2])
    with pytest.raises(ValueError, match="r = x = 0 at branch 1"):
        build_ybus(3, f, t, torch.zeros(2), torch.tensor([0.1, 0.0]))
    with pytest.raises(ValueError, match=r"branch 0 of batch element \(1,\)"):
        branch_admittances(torch.zeros(2, 2), torch.tensor([[0.1, 0.1], [0.0, 0.1]]))
    with pytest.raises(ValueError, match="x must be finite.*nan.*branch 1"):
        build_ybus(3, f, t, torch.zeros(2), torch.tensor([0.1, math.nan]))
    with pytest.raises(ValueError, match="tap must be > 0"):
        build_ybus(3, f, t, torch.zeros(2), torch.ones(2), tap=torch.tensor([1.0, 0.0]))
    with pytest.raises(ValueError, match=r"to_idx\[1\] = 3 .*\[0, 2\]"):
        build_ybus(3, f, torch.tensor([1, 3]), torch.zeros(2), torch.ones(2))
    with pytest.raises(ValueError, match="branch 1 joins bus 1 to itself"):
        build_ybus(3, f, torch.tensor([1, 1]), torch.zeros(2), torch.ones(2))
    with pytest.raises(ValueError, match="n_branch = 2"):
        build_ybus(3, f, t, torch.zeros(3), torch.ones(3))
    with pytest.raises(ValueError, match="in_service must be in"):
        build_ybus(3, f, t, torch.zeros(2), torch.ones(2), in_service=torch.tensor([1.0, 2.0]))
    with pytest.raises(ValueError, match="shunt_b must have shape"):
        build_ybus(3, f, t, torch.zeros(2), torch.ones(2), shunt_b=torch.zeros(2))
    with pytest.raises(TypeError, match="n_bus must be an integer"):
        build_ybus(3.0, f, t, torch.zeros(2), torch.ones(2))
    with pytest.raises(TypeError, match="from_idx must be an integer"):
        build_ybus(3, f.double(), t, torch.zeros(2), torch.ones(2))
    # a series capacitor (x < 0) is admittance math, not an error here
    y = branch_admittances(torch.zeros(1), torch.tensor([-0.1]))[3]
    assert y.imag.item() == pytest.approx(10.0)


# --------------------------------------------------------------------------- islands
def test_islands():
    f, t = torch.tensor([0, 1, 3, 4]), torch.tensor([1, 2, 4, 5])
    assert islands(7, f, t) == [{0, 1, 2}, {3, 4, 5}, {6}]
    assert islands(7, f, t, torch.tensor([1, 0, 1, 1])) == [{0, 1}, {2}, {3, 4, 5}, {6}]
    ring = islands(4, torch.tensor([0, 1, 2, 3]), torch.tensor([1, 2, 3, 0]),
                   torch.tensor([True, False, True, True]))
    assert ring == [{0, 1, 2, 3}]
    with pytest.raises(ValueError, match=r"in_service must have shape \(4,\)"):
        islands(7, f, t, torch.ones(2, 4))
