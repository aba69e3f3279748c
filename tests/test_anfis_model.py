"""The ANFIS model: layer composition, design matrix, construction, validation."""

import itertools
import math

import numpy as np
import pytest
import torch
from torch.autograd import gradcheck

from torchanfis import ANFIS, GaussianMF, SugenoConsequents

D = torch.float64


def _random_consequents(m, seed=0):
    with torch.no_grad():
        m.consequents.coefficients.normal_(generator=torch.Generator().manual_seed(seed))
    return m


@pytest.mark.parametrize("order", [0, 1])
@pytest.mark.parametrize("rules", ["grid", "scatter"])
@pytest.mark.parametrize("n_outputs", [1, 3])
def test_design_matrix_times_coefficients_is_forward_exactly(order, rules, n_outputs):
    m = ANFIS(
        3,
        2,
        order=order,
        n_outputs=n_outputs,
        rules=rules,
        n_rules=5 if rules == "scatter" else None,
        dtype=D,
    )
    _random_consequents(m)
    x = torch.randn(11, 3, dtype=D)
    A = m.design_matrix(x)
    width = 4 if order == 1 else 1
    assert A.shape == (11, m.n_rules * width)
    out = m(x)
    assert out.shape == (11, n_outputs)
    assert torch.equal(A @ m.consequents.coefficients.reshape(-1, n_outputs), out)


def test_design_matrix_column_layout_and_sugeno_reference():
    """Column r*(n+1)+j is wbar_r * [x, 1]_j; forward = sum_r wbar_r (a_r . x + b_r)."""
    m = _random_consequents(ANFIS(2, [2, 3], dtype=D, input_ranges=[[-1, 1], [0, 2]]))
    x = torch.rand(7, 2, dtype=D)
    A = m.design_matrix(x)
    wbar = m.normalized_firing(x)
    xa = torch.cat([x, torch.ones(7, 1, dtype=D)], 1)
    for r, j in itertools.product(range(m.n_rules), range(3)):
        torch.testing.assert_close(A[:, r * 3 + j], wbar[:, r] * xa[:, j], rtol=0, atol=0)
    C = m.consequents.coefficients[:, :, 0]  # (R, 3): [a_r1, a_r2, b_r]
    ref = sum(wbar[:, r] * (xa @ C[r]) for r in range(m.n_rules))
    torch.testing.assert_close(m(x)[:, 0], ref, rtol=1e-14, atol=1e-14)
    torch.testing.assert_close(m.rule_outputs(x)[:, :, 0], xa @ C.T, rtol=1e-14, atol=1e-14)


def test_per_input_mf_counts_grid():
    m = ANFIS(3, [2, 1, 3], dtype=D)
    assert m.n_rules == 6 and m.n_mfs == (2, 1, 3)
    assert m.rules.index.tolist() == [
        list(t) for t in itertools.product(range(2), range(1), range(3))
    ]
    # padded MFs are never used: their gradient is exactly zero
    _random_consequents(m)
    m(torch.randn(5, 3, dtype=D)).sum().backward()
    assert (m.membership.centers.grad[1, 1:] == 0).all()
    assert (m.membership.centers.grad[0, 2:] == 0).all()


def test_any_leading_batch_shape():
    m = _random_consequents(ANFIS(2, 3, dtype=D))
    x = torch.randn(4, 5, 2, dtype=D)
    assert m(x).shape == (4, 5, 1)
    torch.testing.assert_close(m(x).reshape(20, 1), m(x.reshape(20, 2)))
    assert m.normalized_firing(x).shape == (4, 5, 9)
    assert m.design_matrix(x).shape == (4, 5, 27)


@pytest.mark.parametrize("mf", ["gaussian", "bell", "triangular", "sigmoid"])
def test_full_model_gradcheck(mf):
    m = _random_consequents(ANFIS(2, 2, mf=mf, dtype=D, input_ranges=[[-1, 1], [-1, 1]]))
    names = [n for n, _ in m.named_parameters()]
    params = [p.detach().clone().requires_grad_(True) for p in m.parameters()]
    x = torch.rand(4, 2, dtype=D, generator=torch.Generator().manual_seed(2)) * 1.6 - 0.8
    x.requires_grad_(True)

    def f(x, *ps):
        return torch.func.functional_call(m, dict(zip(names, ps, strict=True)), (x,))

    assert gradcheck(f, (x, *params), eps=1e-6, atol=1e-6)


def test_attributes_and_parameter_groups():
    m = ANFIS(4, 2, order=1, n_outputs=2, mf="bell", dtype=D)
    assert (m.n_inputs, m.n_outputs, m.n_rules, m.order) == (4, 2, 16, 1)
    prem = list(m.premise_parameters())
    cons = list(m.consequent_parameters())
    assert {id(p) for p in prem} == {id(p) for p in m.membership.parameters()}
    assert len(cons) == 1 and cons[0] is m.consequents.coefficients
    assert cons[0].shape == (16, 5, 2)
    assert "consequents.coefficients" in m.state_dict()
    assert "rules.index" in m.state_dict()
    assert m.dtype == D and m.device.type == "cpu"


def test_consequents_shape_order0():
    c = SugenoConsequents(3, 4, n_outputs=2, order=0)
    assert c.coefficients.shape == (4, 1, 2) and c.n_features == 4


def test_max_rules_and_memory_budget_errors_suggest_scatter():
    with pytest.raises(ValueError, match=r"6561 rules.*max_rules=4096.*rules='scatter'"):
        ANFIS(8, 3)
    # 4096 rules of 12 inputs: a 53248 x 53248 float64 system is ~21 GiB
    with pytest.raises(ValueError, match=r"4096 rules.*GiB.*rules='scatter'"):
        ANFIS(12, 2)
    m = ANFIS(12, 2, memory_budget=2**36)  # explicit budget: allowed
    assert m.n_rules == 4096
    small = ANFIS(2, 3, memory_budget=10**6)
    with pytest.raises(ValueError, match="9 rules.*design matrix"):
        small.check_design_budget(10**6)
    scatter = ANFIS(12, 8, rules="scatter", n_rules=8)
    assert scatter.n_rules == 8


def test_dtype_and_device_defaults_follow_arguments():
    assert ANFIS(2, 2).dtype == torch.get_default_dtype()
    assert ANFIS(2, 2, dtype="float64").dtype == D
    m = ANFIS(2, 2, dtype=torch.float32)
    x = torch.rand(3, 2)
    assert m(x).dtype == torch.float32
    m64 = m.double()
    assert m64.dtype == D and m64(x.double()).dtype == D


def _data(n=200, seed=0, dtype=D):
    g = torch.Generator().manual_seed(seed)
    X = torch.rand(n, 2, generator=g, dtype=dtype) * 4 - 2
    y = torch.sin(X[:, 0]) * torch.cos(X[:, 1])
    return X, y


def test_from_data_grid_covers_data_range_and_fits_consequents():
    X, y = _data()
    m = ANFIS.from_data(X, y, n_mfs=3)
    assert m.dtype == D and m.n_rules == 9
    torch.testing.assert_close(m.membership.centers[:, 0], X.min(0).values)
    torch.testing.assert_close(m.membership.centers[:, -1], X.max(0).values)
    # consequents are the (ridge 1e-8) least-squares solution for the initial premises
    A = m.design_matrix(X).detach().numpy()
    ref = np.linalg.solve(A.T @ A + 1e-8 * np.eye(A.shape[1]), A.T @ y.numpy())
    np.testing.assert_allclose(
        m.consequents.coefficients.reshape(-1).detach().numpy(), ref, rtol=1e-7, atol=1e-9
    )
    m32 = ANFIS.from_data(X.float(), y.float(), n_mfs=2)
    assert m32.dtype == torch.float32


def test_from_data_scatter_kmeans_and_subtractive():
    g = torch.Generator().manual_seed(0)
    centres = torch.tensor([[-3.0, -3.0], [0.0, 3.0], [3.0, -1.0]], dtype=D)
    X = torch.cat([c + 0.2 * torch.randn(60, 2, generator=g, dtype=D) for c in centres])
    y = X.sum(1)
    m = ANFIS.from_data(X, y, rules="scatter", n_rules=3, init="kmeans")
    found = m.membership.centers.detach().T  # (rules, inputs)
    dist = torch.cdist(found, centres)
    assert dist.min(0).values.max() < 0.15
    ms = ANFIS.from_data(X, y, rules="scatter", init="subtractive")
    assert ms.n_rules == 3
    assert torch.cdist(ms.membership.centers.detach().T, centres).min(0).values.max() < 0.3
    mb = ANFIS.from_data(X, y, rules="scatter", n_rules=3, mf="bell")
    assert mb.n_rules == 3
    mg = ANFIS.from_data(X, y, n_mfs=3, init="kmeans")
    assert (mg.membership.centers.diff(dim=1) > 0).all()  # sorted per input


@pytest.mark.parametrize(
    "kwargs, exc, match",
    [
        ({"n_inputs": 0, "n_mfs": 2}, ValueError, "n_inputs"),
        ({"n_inputs": 2, "n_mfs": 0}, ValueError, "n_mfs"),
        ({"n_inputs": 2, "n_mfs": [2, 0]}, ValueError, r"n_mfs\[1\]"),
        ({"n_inputs": 2, "n_mfs": [2, 2, 2]}, ValueError, "n_mfs"),
        ({"n_inputs": 2, "n_mfs": 2.5}, TypeError, "n_mfs"),
        ({"n_inputs": 2, "n_mfs": 2, "order": 2}, ValueError, "order"),
        ({"n_inputs": 2, "n_mfs": 2, "mf": "gauss"}, ValueError, "mf"),
        ({"n_inputs": 2, "n_mfs": 2, "rules": "tree"}, ValueError, "rules"),
        ({"n_inputs": 2, "n_mfs": 2, "n_outputs": 0}, ValueError, "n_outputs"),
        ({"n_inputs": 2, "n_mfs": [2, 3], "rules": "scatter"}, ValueError, "n_rules"),
        ({"n_inputs": 2, "n_mfs": 2, "rules": "scatter", "mf": "sigmoid"}, ValueError, "sigmoid"),
        ({"n_inputs": 2, "n_mfs": 2, "n_rules": 3}, ValueError, "n_rules"),
        ({"n_inputs": 2, "n_mfs": 2, "input_ranges": [[0, 1]]}, ValueError, "input_ranges"),
        ({"n_inputs": 2, "n_mfs": 2, "input_ranges": [[1, 0], [0, 1]]}, ValueError, "low < high"),
        ({"n_inputs": 2, "n_mfs": 2, "dtype": torch.int32}, ValueError, "dtype"),
        ({"n_inputs": True, "n_mfs": 2}, TypeError, "n_inputs"),
    ],
)
def test_constructor_validation(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        ANFIS(**kwargs)


def test_forward_validation():
    m = ANFIS(2, 2, dtype=D)
    with pytest.raises(ValueError, match=r"n_inputs=2"):
        m(torch.zeros(3, 3, dtype=D))
    with pytest.raises(TypeError, match="dtype"):
        m(torch.zeros(3, 2, dtype=torch.float32))
    with pytest.raises(TypeError, match="torch.Tensor"):
        m(np.zeros((3, 2)))


@pytest.mark.parametrize(
    "X, y, match",
    [
        (np.full((5, 2), np.nan), np.zeros(5), "X contains NaN"),
        (np.zeros((5, 2)), np.array([0, 0, np.inf, 0, 0]), "y contains NaN or inf"),
        (np.zeros(5), np.zeros(5), "X must be 2-D"),
        (np.zeros((5, 2)), np.zeros(4), "same number of samples"),
        (np.zeros((5, 2)), np.zeros((5, 1, 1)), "y must be 1-D"),
    ],
)
def test_from_data_validation(X, y, match):
    with pytest.raises(ValueError, match=match):
        ANFIS.from_data(X, y)


def test_from_data_init_validation():
    X, y = _data(50)
    with pytest.raises(ValueError, match="subtractive"):
        ANFIS.from_data(X, y, init="subtractive")
    with pytest.raises(ValueError, match="init"):
        ANFIS.from_data(X, y, init="random")
    with pytest.raises(ValueError, match="exceeds the number of samples"):
        ANFIS.from_data(X[:3], y[:3], rules="scatter", n_rules=5)


def test_uniform_default_ranges_and_mf_registry():
    m = ANFIS(1, 3, dtype=D)
    assert isinstance(m.membership, GaussianMF)
    torch.testing.assert_close(m.membership.centers[0], torch.tensor([-1.0, 0.0, 1.0], dtype=D))
    assert math.isclose(m.membership(torch.tensor([[0.5]], dtype=D))[0, 0, 1].item(), 0.5)
