"""Data sets of Jang's (1993) ANFIS examples, generated from their definitions.

Reference: J.-S. R. Jang, "ANFIS: adaptive-network-based fuzzy inference system", IEEE Trans.
Systems, Man, and Cybernetics 23(3), 665-685, 1993 (examples 1 and 3).

Everything here is plain NumPy (float64) so that the benchmark's peer runner, which lives in a
virtual environment of its own, receives exactly the same arrays as torchanfis.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "mackey_glass",
    "mackey_glass_dataset",
    "ndei",
    "rmse",
    "sinc_dataset",
    "sinc_grid",
]


def _sinc(x: np.ndarray) -> np.ndarray:
    """Unnormalised sinc, ``sin(x) / x`` with ``sin(0) / 0 = 1``; same shape as ``x``."""
    x = np.asarray(x, dtype=np.float64)
    out = np.ones_like(x)
    nz = x != 0.0
    out[nz] = np.sin(x[nz]) / x[nz]
    return out


def sinc_grid(n: int = 11, limit: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
    """Two-input sinc on a regular grid: ``z = sin(x)/x * sin(y)/y``.

    Jang's example 1 uses the 11 x 11 grid of ``[-10, 10]^2`` (121 samples).

    Parameters
    ----------
    n : int
        Number of grid points per axis (``n >= 2``).
    limit : float
        The grid spans ``[-limit, limit]`` on both axes (``limit > 0``).

    Returns
    -------
    X : ndarray, shape (n * n, 2)
        Grid points, ``x`` varying slowest.
    z : ndarray, shape (n * n,)
        ``sin(x)/x * sin(y)/y`` at the points (``sin(0)/0 := 1``).
    """
    if not isinstance(n, (int, np.integer)) or n < 2:
        raise ValueError(f"n must be an integer >= 2, got {n!r}")
    if not np.isfinite(limit) or limit <= 0:
        raise ValueError(f"limit must be a positive finite number, got {limit!r}")
    axis = np.linspace(-limit, limit, int(n))
    xx, yy = np.meshgrid(axis, axis, indexing="ij")
    X = np.stack([xx.ravel(), yy.ravel()], axis=1)
    return X, _sinc(X[:, 0]) * _sinc(X[:, 1])


def sinc_dataset(n: int = 11, limit: float = 10.0) -> dict[str, np.ndarray]:
    """Jang's sinc example as train / test arrays.

    Jang trains on the ``n x n`` grid and reports only the training error. As a test set this
    benchmark adds the ``(n - 1) x (n - 1)`` grid of cell midpoints (for ``n = 11``: the odd
    coordinates -9, -7, ..., 9), which no training point touches.

    Parameters
    ----------
    n, limit
        As in :func:`sinc_grid`.

    Returns
    -------
    dict
        ``X_train (n*n, 2)``, ``y_train (n*n,)``, ``X_test ((n-1)^2, 2)``, ``y_test ((n-1)^2,)``.
    """
    X, y = sinc_grid(n, limit)
    step = 2.0 * limit / (n - 1)
    mid = np.linspace(-limit + step / 2, limit - step / 2, n - 1)
    mx, my = np.meshgrid(mid, mid, indexing="ij")
    Xt = np.stack([mx.ravel(), my.ravel()], axis=1)
    return {"X_train": X, "y_train": y, "X_test": Xt, "y_test": _sinc(Xt[:, 0]) * _sinc(Xt[:, 1])}


def _mg_rhs(x: float, x_delayed: float, beta: float, gamma: float, power: float) -> float:
    return beta * x_delayed / (1.0 + x_delayed**power) - gamma * x


def mackey_glass(
    t_max: float = 1200.0,
    tau: float = 17.0,
    x0: float = 1.2,
    dt: float = 0.1,
    beta: float = 0.2,
    gamma: float = 0.1,
    power: float = 10.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Mackey-Glass delay differential equation by classical RK4, sampled at integer times.

    ``dx/dt = beta x(t - tau) / (1 + x(t - tau)^power) - gamma x(t)``, ``x(0) = x0``,
    ``x(t) = 0`` for ``t < 0`` (Jang 1993, example 3: ``tau = 17``, ``x0 = 1.2``, ``dt = 0.1``).

    The RK4 stages need the delayed value at ``t - tau``, ``t - tau + dt/2`` and
    ``t - tau + dt``; it is taken from the history (0 before time 0) and, from time 0 on,
    linearly interpolated between the stored grid values (so at the half steps it is the mean
    of the two neighbouring grid values when ``tau`` is a multiple of ``dt``). The last stage of
    the step that ends at ``t = tau`` uses the left limit 0 (the delayed term is 0 on the whole
    open step), not ``x0``; the jump then enters at the start of the next step, exactly. Because
    of the linear interpolation the scheme is second order in ``dt`` overall, not fourth.

    Parameters
    ----------
    t_max : float
        Last time to return (integer times ``0, 1, ..., floor(t_max)``).
    tau : float
        Delay (``tau >= dt``).
    x0 : float
        Initial value ``x(0)``.
    dt : float
        RK4 step; ``1 / dt`` must be an integer so that integer times lie on the grid.
    beta, gamma, power : float
        Equation coefficients (Mackey and Glass's 0.2, 0.1, 10).

    Returns
    -------
    t : ndarray, shape (floor(t_max) + 1,)
        The integer times.
    x : ndarray, shape (floor(t_max) + 1,)
        ``x(t)`` at those times.
    """
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive finite number, got {dt!r}")
    steps_per_unit = round(1.0 / dt)
    if abs(steps_per_unit * dt - 1.0) > 1e-9:
        raise ValueError(f"1/dt must be an integer so integer times lie on the grid, got dt={dt!r}")
    if not (np.isfinite(tau) and tau >= dt):
        raise ValueError(f"tau must be >= dt, got tau={tau!r}, dt={dt!r}")
    if not (np.isfinite(t_max) and t_max >= 1):
        raise ValueError(f"t_max must be >= 1, got {t_max!r}")
    n_units = int(np.floor(t_max))
    n_steps = n_units * steps_per_unit
    x = np.empty(n_steps + 1)
    x[0] = x0
    lag = tau / dt  # delay in steps (may be fractional)

    def delayed(step_pos: float, end_of_step: bool = False) -> float:
        """History at grid position ``step_pos - lag`` (0 before time 0, linear in between).

        The last stage of a step takes the limit from inside the step, so the step that ends
        exactly at ``t = tau`` integrates the zero history and not the jump to ``x0``.
        """
        p = step_pos - lag
        if p < 0.0 or (end_of_step and p <= 0.0):
            return 0.0
        i = int(np.floor(p))
        f = p - i
        if f < 1e-12:
            return float(x[i])
        return float((1.0 - f) * x[i] + f * x[i + 1])

    for k in range(n_steps):
        xk = x[k]
        d0 = delayed(k)
        dh = delayed(k + 0.5)
        d1 = delayed(k + 1.0, end_of_step=True)
        k1 = _mg_rhs(xk, d0, beta, gamma, power)
        k2 = _mg_rhs(xk + 0.5 * dt * k1, dh, beta, gamma, power)
        k3 = _mg_rhs(xk + 0.5 * dt * k2, dh, beta, gamma, power)
        k4 = _mg_rhs(xk + dt * k3, d1, beta, gamma, power)
        x[k + 1] = xk + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    t = np.arange(n_units + 1, dtype=np.float64)
    return t, x[::steps_per_unit].copy()


def mackey_glass_dataset(
    t_start: int = 118,
    t_end: int = 1117,
    n_train: int = 500,
    dt: float = 0.1,
) -> dict[str, np.ndarray]:
    """Jang's Mackey-Glass prediction task.

    Inputs ``[x(t-18), x(t-12), x(t-6), x(t)]``, output ``x(t+6)``, for
    ``t = t_start, ..., t_end`` (1000 samples); the first ``n_train`` train, the rest test.

    Parameters
    ----------
    t_start, t_end : int
        First and last ``t`` (``t_start >= 18``).
    n_train : int
        Number of leading samples used for training.
    dt : float
        RK4 step passed to :func:`mackey_glass`.

    Returns
    -------
    dict
        ``X_train (n_train, 4)``, ``y_train (n_train,)``, ``X_test (n - n_train, 4)``,
        ``y_test (n - n_train,)``, ``t (n,)`` (the ``t`` of every sample).
    """
    if t_start < 18 or t_end < t_start:
        raise ValueError(f"need 18 <= t_start <= t_end, got t_start={t_start}, t_end={t_end}")
    n = t_end - t_start + 1
    if not 0 < n_train < n:
        raise ValueError(f"n_train must be in (0, {n}), got {n_train}")
    _, x = mackey_glass(t_max=t_end + 6, dt=dt)
    ts = np.arange(t_start, t_end + 1)
    X = np.stack([x[ts - 18], x[ts - 12], x[ts - 6], x[ts]], axis=1)
    y = x[ts + 6]
    return {
        "X_train": X[:n_train],
        "y_train": y[:n_train],
        "X_test": X[n_train:],
        "y_test": y[n_train:],
        "t": ts.astype(np.float64),
    }


def rmse(y_true: np.ndarray, y_pred: np.ndarray) -> float:
    """Root-mean-square error of two arrays of the same number of elements."""
    a = np.asarray(y_true, dtype=np.float64).ravel()
    b = np.asarray(y_pred, dtype=np.float64).ravel()
    if a.shape != b.shape:
        raise ValueError(f"y_true and y_pred differ in size: {a.shape} vs {b.shape}")
    return float(np.sqrt(np.mean((a - b) ** 2)))


def ndei(y_true: np.ndarray, y_pred: np.ndarray) -> float:
    """Non-dimensional error index: RMSE divided by the (population) std of ``y_true``."""
    return rmse(y_true, y_pred) / float(np.std(np.asarray(y_true, dtype=np.float64)))
