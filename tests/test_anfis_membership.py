"""Membership functions: closed forms, log-space stability, gradients, constraints."""

import math

import numpy as np
import pytest
import torch
from torch.autograd import gradcheck

from torchanfis import (
    MEMBERSHIP_FUNCTIONS,
    BellMF,
    GaussianMF,
    SigmoidMF,
    TriangularMF,
)
from torchanfis.membership import log_floor

D = torch.float64


def _mfs(dtype=D):
    g = torch.Generator().manual_seed(0)
    c = torch.randn(3, 2, generator=g, dtype=dtype)
    w = 0.5 + torch.rand(3, 2, generator=g, dtype=dtype)
    return {
        "gaussian": GaussianMF(c, w),
        "bell": BellMF(c, w, 1.0 + torch.rand(3, 2, generator=g, dtype=dtype)),
        "triangular": TriangularMF(c - w, c, c + 2 * w),
        "sigmoid": SigmoidMF(c, torch.tensor([[2.0, -1.5], [0.7, 3.0], [-2.0, 1.0]], dtype=dtype)),
    }


def _reference(name, mf, x):
    """Numpy closed forms (independent of the torch code path)."""
    xn = x.detach().numpy()[..., None]
    if name == "gaussian":
        c, s = mf.centers.detach().numpy(), mf.sigmas.detach().numpy()
        return np.exp(-0.5 * ((xn - c) / s) ** 2)
    if name == "bell":
        c, a, b = (t.detach().numpy() for t in (mf.centers, mf.widths, mf.slopes))
        return 1.0 / (1.0 + np.abs((xn - c) / a) ** (2 * b))
    if name == "triangular":
        a, b, c = (t.detach().numpy() for t in (mf.a, mf.b, mf.c))
        return np.maximum(np.minimum((xn - a) / (b - a), (c - xn) / (c - b)), 0.0)
    c, s = mf.centers.detach().numpy(), mf.slopes.detach().numpy()
    return 1.0 / (1.0 + np.exp(-s * (xn - c)))


@pytest.mark.parametrize("name", list(MEMBERSHIP_FUNCTIONS))
def test_forward_matches_closed_form_and_log_is_consistent(name):
    mf = _mfs()[name]
    x = torch.linspace(-4, 4, 97, dtype=D).unsqueeze(-1).expand(97, 3).contiguous()
    mu = mf(x)
    assert mu.shape == (97, 3, 2)
    np.testing.assert_allclose(mu.detach().numpy(), _reference(name, mf, x), rtol=1e-12, atol=1e-15)
    logmu = mf.log_forward(x)
    pos = mu > 1e-300
    torch.testing.assert_close(logmu[pos], mu[pos].log(), rtol=1e-10, atol=1e-12)


def test_any_leading_batch_shape():
    mf = _mfs()["bell"]
    x = torch.randn(4, 5, 3, dtype=D)
    out = mf.log_forward(x)
    assert out.shape == (4, 5, 3, 2)
    torch.testing.assert_close(out.reshape(20, 3, 2), mf.log_forward(x.reshape(20, 3)))


class _Call(torch.nn.Module):
    def __init__(self, inner, method):
        super().__init__()
        self.inner, self.method = inner, method

    def forward(self, x):
        return getattr(self.inner, self.method)(x)


@pytest.mark.parametrize("name", list(MEMBERSHIP_FUNCTIONS))
@pytest.mark.parametrize("method", ["forward", "log_forward"])
def test_gradcheck(name, method):
    """Analytic gradients w.r.t. inputs and every (raw) parameter match finite differences."""
    wrap = _Call(_mfs()[name], method)
    names = [n for n, _ in wrap.named_parameters()]
    params = [p.detach().clone().requires_grad_(True) for _, p in wrap.named_parameters()]
    x = torch.randn(5, 3, dtype=D, generator=torch.Generator().manual_seed(1), requires_grad=True)

    def f(x, *ps):
        return torch.func.functional_call(wrap, dict(zip(names, ps, strict=True)), (x,))

    assert gradcheck(f, (x, *params), eps=1e-6, atol=1e-6)


@pytest.mark.parametrize("name", list(MEMBERSHIP_FUNCTIONS))
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_log_forward_finite_far_away_and_for_extreme_inputs(name, dtype):
    mf = _mfs(dtype)[name]
    big = torch.finfo(dtype).max / 4
    x = torch.tensor([[1e3, -1e3, 0.0], [big, -big, 1e30 if dtype == D else 1e18]], dtype=dtype)
    x = x.requires_grad_(True)
    out = mf.log_forward(x)
    assert torch.isfinite(out).all()
    assert (out >= log_floor(dtype)).all() and (out <= 0).all()
    # gradients at 1e3 widths from the centres are finite (not NaN)
    x1 = torch.full((2, 3), 1e3, dtype=dtype, requires_grad=True)
    mf.log_forward(x1).sum().backward()
    assert torch.isfinite(x1.grad).all()
    assert all(torch.isfinite(p.grad).all() for p in mf.parameters())


def test_gaussian_log_is_exact_far_from_centre():
    """-0.5 z^2 exactly at z = 1e3 (a log(exp(.)) implementation would give -inf)."""
    mf = GaussianMF(torch.zeros(1, 1, dtype=D), torch.ones(1, 1, dtype=D))
    out = mf.log_forward(torch.tensor([[1e3]], dtype=D))
    assert out.item() == pytest.approx(-5e5, rel=1e-15)
    assert mf(torch.tensor([[1e3]], dtype=D)).item() == 0.0


def test_bell_log_is_exact_far_from_centre():
    mf = BellMF(
        torch.zeros(1, 1, dtype=D), torch.ones(1, 1, dtype=D), torch.full((1, 1), 2.0, dtype=D)
    )
    z = 1e100
    # log(1 / (1 + z^4)) = -4 log z to double precision
    assert mf.log_forward(torch.tensor([[z]], dtype=D)).item() == pytest.approx(
        -4 * math.log(z), rel=1e-14
    )


def test_triangular_floor_outside_support():
    mf = TriangularMF([[0.0]], [[1.0]], [[3.0]], dtype=D)
    x = torch.tensor([[-5.0], [0.5], [2.0], [10.0]], dtype=D)
    mu = mf(x)[:, 0, 0]
    torch.testing.assert_close(mu, torch.tensor([0.0, 0.5, 0.5, 0.0], dtype=D))
    lg = mf.log_forward(x)[:, 0, 0]
    assert lg[0].item() == pytest.approx(math.log(torch.finfo(D).tiny))
    assert lg[3].item() == lg[0].item()


def test_widths_positive_by_construction_and_roundtrip():
    s = torch.tensor([[1e-8, 0.3, 25.0, 1e3]], dtype=D)
    mf = GaussianMF(torch.zeros_like(s), s)
    torch.testing.assert_close(mf.sigmas, s, rtol=1e-12, atol=0)
    with torch.no_grad():
        mf.raw_sigmas.sub_(100.0)  # any raw value still gives positive widths
    assert (mf.sigmas > 0).all()
    b = BellMF(torch.zeros_like(s), s, s)
    torch.testing.assert_close(b.widths, s, rtol=1e-12, atol=0)
    torch.testing.assert_close(b.slopes, s, rtol=1e-12, atol=0)
    t = TriangularMF([[0.0, 1.0]], [[1.0, 1.5]], [[3.0, 4.0]], dtype=D)
    torch.testing.assert_close(t.a, torch.tensor([[0.0, 1.0]], dtype=D))
    torch.testing.assert_close(t.c, torch.tensor([[3.0, 4.0]], dtype=D))


@pytest.mark.parametrize("name", ["gaussian", "bell", "triangular"])
def test_uniform_neighbours_cross_at_half(name):
    cls = MEMBERSHIP_FUNCTIONS[name]
    mf = cls.uniform([-1.0, 0.0], [1.0, 10.0], 5, dtype=D)
    assert (mf.n_inputs, mf.n_mfs) == (2, 5)
    centres = torch.stack([torch.linspace(-1, 1, 5, dtype=D), torch.linspace(0, 10, 5, dtype=D)])
    mids = (centres[:, :-1] + centres[:, 1:]) / 2  # (2, 4)
    for k in range(4):
        mu = mf(mids[:, k].unsqueeze(0))[0]  # (2, 5)
        torch.testing.assert_close(mu[:, k], torch.full((2,), 0.5, dtype=D))
        torch.testing.assert_close(mu[:, k + 1], torch.full((2,), 0.5, dtype=D))
    # peak 1 at every centre
    for k in range(5):
        torch.testing.assert_close(mf(centres[:, k].unsqueeze(0))[0, :, k], torch.ones(2, dtype=D))


def test_uniform_unequal_counts_and_sigmoid_directions():
    mf = GaussianMF.uniform([0.0, 0.0], [1.0, 1.0], [2, 3], dtype=D)
    torch.testing.assert_close(mf.centers[0, :2], torch.tensor([0.0, 1.0], dtype=D))
    torch.testing.assert_close(mf.centers[1], torch.tensor([0.0, 0.5, 1.0], dtype=D))
    sg = SigmoidMF.uniform([0.0], [1.0], 2, dtype=D)
    assert sg.slopes[0, 0] < 0 < sg.slopes[0, 1]


def test_dtype_and_device_follow_inputs():
    mf = GaussianMF(np.zeros((2, 2)), np.ones((2, 2)))
    assert mf.centers.dtype == torch.float64  # numpy float64 keeps its dtype
    mf32 = GaussianMF.uniform(torch.zeros(2), torch.ones(2), 3)
    assert mf32.centers.dtype == torch.float32
    assert mf32.log_forward(torch.rand(4, 2)).dtype == torch.float32
    # converting the module keeps log space finite (floors are chosen per call dtype)
    mf64 = GaussianMF.uniform(torch.zeros(1, dtype=D), torch.ones(1, dtype=D), 2).float()
    assert torch.isfinite(mf64.log_forward(torch.tensor([[1e30]]))).all()


@pytest.mark.parametrize(
    "build, match",
    [
        (lambda: GaussianMF([[0.0, 1.0]], [[1.0, 0.0]]), "sigmas"),
        (lambda: GaussianMF([[0.0, 1.0]], [[1.0, -2.0]]), "sigmas"),
        (lambda: GaussianMF([[0.0, float("nan")]], [[1.0, 1.0]]), "centers"),
        (lambda: GaussianMF([0.0, 1.0], [1.0, 1.0]), "centers"),
        (lambda: GaussianMF([[0.0, 1.0]], [[1.0, 1.0, 1.0]]), "sigmas"),
        (lambda: BellMF([[0.0]], [[1.0]], [[0.0]]), "slopes"),
        (lambda: BellMF([[0.0]], [[-1.0]], [[1.0]]), "widths"),
        (lambda: TriangularMF([[1.0]], [[0.0]], [[2.0]]), "a < b < c"),
        (lambda: SigmoidMF([[0.0]], [[0.0]]), "slopes"),
        (lambda: GaussianMF.uniform([1.0], [0.0], 3), "low < high"),
        (lambda: GaussianMF.uniform([0.0], [1.0], 0), "n_mfs"),
    ],
)
def test_bad_parameters_raise_naming_the_argument(build, match):
    with pytest.raises(ValueError, match=match):
        build()


def test_bad_input_shape():
    mf = _mfs()["gaussian"]
    with pytest.raises(ValueError, match="n_inputs=3"):
        mf(torch.zeros(4, 2, dtype=D))
