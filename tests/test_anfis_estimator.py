"""ANFISRegressor: scikit-learn conventions without scikit-learn."""

import sys

import numpy as np
import pytest
import torch

from torchanfis import ANFIS, ANFISRegressor, History


def _data(n=150, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-2, 2, size=(n, 2))
    y = np.sin(X[:, 0]) + 0.3 * X[:, 1] ** 2
    return X, y


def test_sklearn_is_not_imported():
    assert "sklearn" not in sys.modules


def test_init_only_stores_hyperparameters():
    est = ANFISRegressor(n_mfs=-5, mf="nonsense", epochs=0)  # validated at fit, not here
    assert est.get_params()["n_mfs"] == -5
    assert not hasattr(est, "model_")
    with pytest.raises(ValueError):
        est.fit(*_data())


def test_get_set_params_round_trip():
    est = ANFISRegressor()
    params = est.get_params()
    assert params["n_mfs"] == 3 and params["trainer"] == "hybrid" and params["dtype"] == "float64"
    expected = {
        "n_mfs",
        "order",
        "mf",
        "rules",
        "n_rules",
        "epochs",
        "trainer",
        "lr",
        "step_rule",
        "ridge",
        "batch_size",
        "patience",
        "validation_fraction",
        "dtype",
        "seed",
        "progress",
    }
    assert expected <= set(params)
    assert est.set_params(n_mfs=2, epochs=5) is est
    assert est.get_params()["n_mfs"] == 2 and est.epochs == 5
    clone = ANFISRegressor(**est.get_params())
    assert clone.get_params() == est.get_params()
    with pytest.raises(ValueError, match="invalid parameter 'n_mf'"):
        est.set_params(n_mf=3)


def test_fit_predict_score():
    X, y = _data()
    est = ANFISRegressor(n_mfs=3, epochs=20, step_rule="jang", lr=0.05)
    assert est.fit(X, y) is est
    assert isinstance(est.model_, ANFIS) and isinstance(est.history_, History)
    assert est.n_features_in_ == 2 and est.n_outputs_ == 1
    pred = est.predict(X)
    assert isinstance(pred, np.ndarray) and pred.shape == (150,)
    r2 = est.score(X, y)
    ref = 1 - ((y - pred) ** 2).sum() / ((y - y.mean()) ** 2).sum()
    assert r2 == pytest.approx(ref, rel=1e-12)
    assert r2 > 0.99


def test_torch_inputs_two_d_targets_and_backprop():
    X, y = _data()
    Y = np.stack([y, -y], 1)
    est = ANFISRegressor(n_mfs=2, epochs=5, trainer="backprop", dtype="float32")
    est.fit(torch.as_tensor(X), torch.as_tensor(Y))
    pred = est.predict(torch.as_tensor(X))
    assert pred.shape == (150, 2) and pred.dtype == np.float32
    assert est.model_.dtype == torch.float32
    assert np.isfinite(est.score(X, Y))


def test_validation_fraction_and_scatter():
    X, y = _data()
    est = ANFISRegressor(
        rules="scatter", n_rules=6, epochs=10, validation_fraction=0.2, patience=3, seed=1
    ).fit(X, y)
    assert est.model_.n_rules == 6
    assert len(est.history_.val_rmse) == est.history_.epochs_run
    a = ANFISRegressor(n_mfs=2, epochs=5, validation_fraction=0.3, seed=2).fit(X, y).predict(X)
    b = ANFISRegressor(n_mfs=2, epochs=5, validation_fraction=0.3, seed=2).fit(X, y).predict(X)
    np.testing.assert_array_equal(a, b)


def test_errors():
    X, y = _data()
    with pytest.raises(RuntimeError, match="not fitted"):
        ANFISRegressor().predict(X)
    with pytest.raises(ValueError, match="trainer"):
        ANFISRegressor(trainer="sgd").fit(X, y)
    with pytest.raises(ValueError, match="validation_fraction"):
        ANFISRegressor(validation_fraction=1.0).fit(X, y)
    with pytest.raises(ValueError, match="dtype"):
        ANFISRegressor(dtype="int64").fit(X, y)
    with pytest.raises(ValueError, match="step_rule"):
        ANFISRegressor(trainer="backprop", step_rule="jang").fit(X, y)
    Xn = X.copy()
    Xn[0, 0] = np.nan
    with pytest.raises(ValueError, match="X contains NaN"):
        ANFISRegressor().fit(Xn, y)
    est = ANFISRegressor(n_mfs=2, epochs=2).fit(X, y)
    with pytest.raises(ValueError, match=r"\(n_samples, 2\)"):
        est.predict(X[:, :1])
    with pytest.raises(ValueError, match="X contains NaN"):
        est.predict(Xn)
