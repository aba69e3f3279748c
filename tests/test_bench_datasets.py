"""Checks of the benchmark's data generators (benchmarks/datasets.py) against independent math."""

from __future__ import annotations

import importlib.util
import math
import pathlib

import numpy as np
import pytest
from scipy.integrate import solve_ivp

_PATH = pathlib.Path(__file__).resolve().parents[1] / "benchmarks" / "datasets.py"
_spec = importlib.util.spec_from_file_location("_bench_datasets", _PATH)
ds = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ds)


# --------------------------------------------------------------------------- sinc
def test_sinc_grid_shape_and_known_values():
    X, z = ds.sinc_grid()
    assert X.shape == (121, 2) and z.shape == (121,)
    axis = np.linspace(-10.0, 10.0, 11)
    assert np.array_equal(np.unique(X[:, 0]), axis) and np.array_equal(np.unique(X[:, 1]), axis)
    table = {tuple(p): v for p, v in zip(X.tolist(), z.tolist(), strict=True)}
    assert table[(0.0, 0.0)] == 1.0  # sin(0)/0 := 1 on both axes
    assert table[(2.0, 0.0)] == pytest.approx(math.sin(2.0) / 2.0, rel=1e-15)
    assert table[(-4.0, 6.0)] == pytest.approx(math.sin(4.0) / 4.0 * math.sin(6.0) / 6.0, rel=1e-14)
    assert table[(10.0, -10.0)] == pytest.approx((math.sin(10.0) / 10.0) ** 2, rel=1e-14)


def test_sinc_dataset_test_grid_is_the_cell_midpoints():
    d = ds.sinc_dataset()
    assert d["X_test"].shape == (100, 2)
    assert np.array_equal(np.unique(d["X_test"]), np.arange(-9.0, 10.0, 2.0))
    expect = np.sin(d["X_test"]).prod(axis=1) / d["X_test"].prod(axis=1)
    np.testing.assert_allclose(d["y_test"], expect, rtol=1e-14)


def test_sinc_grid_rejects_bad_arguments():
    with pytest.raises(ValueError, match="n"):
        ds.sinc_grid(1)
    with pytest.raises(ValueError, match="limit"):
        ds.sinc_grid(11, -1.0)


# --------------------------------------------------------------------------- Mackey-Glass
def test_mackey_glass_before_the_delay_is_exponential_decay():
    # For t <= tau the delayed term is the zero history, so the ODE is x' = -0.1 x. RK4 on a
    # linear ODE multiplies by R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24 per step (z = -0.1 dt):
    # the scheme's exact output. It differs from x0 exp(-0.1 t) by n z^5 / 120, i.e. at most
    # 170 * 1e-10 / 120 ~ 1.4e-10 relative by t = 17.
    t, x = ds.mackey_glass(t_max=17, dt=0.1)
    z = -0.01
    R = 1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24
    np.testing.assert_allclose(x, 1.2 * R ** (10 * t), rtol=1e-13, atol=0)
    np.testing.assert_allclose(x, 1.2 * np.exp(-0.1 * t), rtol=1.5e-10, atol=0)


def _second_interval_reference(t_eval: np.ndarray) -> np.ndarray:
    """On [17, 34] the delayed value is 1.2 exp(-0.1 (t - 17)) in closed form: a plain ODE."""

    def rhs(t, x):
        g = 1.2 * math.exp(-0.1 * (t - 17.0))
        return [0.2 * g / (1.0 + g**10) - 0.1 * x[0]]

    sol = solve_ivp(rhs, (17.0, 34.0), [1.2 * math.exp(-1.7)], t_eval=t_eval, method="DOP853",
                    rtol=1e-13, atol=1e-15)
    return sol.y[0]


def test_mackey_glass_half_step_interpolation_is_second_order():
    # Between t = 17 and 34 the delayed values at the RK4 half steps come from linear
    # interpolation of the grid; its error h^2/8 x'' makes the scheme second order in dt.
    # (Taking the grid value of the step start instead would make it first order.)
    t_eval = np.arange(17.0, 35.0)
    ref = _second_interval_reference(t_eval)
    errs = []
    for dt in (0.1, 0.05):
        _, x = ds.mackey_glass(t_max=34, dt=dt)
        errs.append(np.max(np.abs(x[17:35] - ref)))
    assert errs[0] < 1e-5
    order = math.log2(errs[0] / errs[1])
    assert 1.8 < order < 2.3, (errs, order)


def test_mackey_glass_step_halving_agrees_and_converges():
    t1, x1 = ds.mackey_glass(t_max=300, dt=0.1)
    _, x2 = ds.mackey_glass(t_max=300, dt=0.05)
    _, x4 = ds.mackey_glass(t_max=300, dt=0.025)
    assert np.array_equal(t1, np.arange(301.0))
    d12 = np.max(np.abs(x1 - x2))
    d24 = np.max(np.abs(x2 - x4))
    assert d12 < 2e-4  # close agreement (series amplitude ~ 1)
    assert 1.8 < math.log2(d12 / d24) < 2.5  # differences shrink like dt^2


def test_mackey_glass_series_range_and_reproducibility():
    _, x = ds.mackey_glass(t_max=1123)
    _, again = ds.mackey_glass(t_max=1123)
    assert np.array_equal(x, again)
    tail = x[100:]
    # The tau = 17 attractor lives in about [0.2, 1.4] and keeps oscillating (chaos).
    assert 0.2 < tail.min() < 0.5 and 1.2 < tail.max() < 1.4
    assert 0.2 < tail.std() < 0.3


def test_mackey_glass_dataset_layout():
    d = ds.mackey_glass_dataset()
    assert d["X_train"].shape == (500, 4) and d["X_test"].shape == (500, 4)
    _, x = ds.mackey_glass(t_max=1123)
    ts = np.arange(118, 1118)
    np.testing.assert_array_equal(d["t"], ts)
    X = np.concatenate([d["X_train"], d["X_test"]])
    y = np.concatenate([d["y_train"], d["y_test"]])
    for col, lag in enumerate((-18, -12, -6, 0)):
        np.testing.assert_array_equal(X[:, col], x[ts + lag])
    np.testing.assert_array_equal(y, x[ts + 6])


def test_mackey_glass_rejects_bad_arguments():
    with pytest.raises(ValueError, match="dt"):
        ds.mackey_glass(dt=0.3)
    with pytest.raises(ValueError, match="tau"):
        ds.mackey_glass(tau=0.0)
    with pytest.raises(ValueError, match="n_train"):
        ds.mackey_glass_dataset(n_train=0)


def test_ndei_and_rmse():
    y = np.array([1.0, 2.0, 3.0, 4.0])
    p = y + np.array([1.0, -1.0, 1.0, -1.0])
    assert ds.rmse(y, p) == 1.0
    assert ds.ndei(y, p) == pytest.approx(1.0 / math.sqrt(1.25), rel=1e-15)
    with pytest.raises(ValueError, match="size"):
        ds.rmse(y, p[:3])
