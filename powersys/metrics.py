"""Time-domain metrics of batched traces: overshoot, settling time, peak, rise time, ITAE/ISE/ITSE.

Every function takes a time vector ``t`` of shape (T,) (strictly increasing) and traces of
shape (..., T) and works on the whole leading batch shape at once; results have shape (...).
Torch tensors are expected; NumPy arrays and sequences are converted (``t`` follows the dtype
and device of the trace). Results are torch tensors of the trace's dtype and device.

Definitions (see ``docs/ga_metrics.md``): ``y0`` is the initial value (default: the first
sample), ``y_end`` the final value (default: the last sample, see :func:`final_value`) and
``s = sign(y_end - y0)`` the direction of travel.

* overshoot [%]: ``100 * max(s * (y - y_end)) / |y_end - y0|``, at least 0. For ``s = +1`` this
  is ``100 max(y - y_end) / |y_end - y0|``; for a falling step the mirrored value, the excursion
  beyond the final value in the direction of travel. It equals python-control's
  ``step_info(...)["Overshoot"]`` for steps that start at 0, rising or falling.
* settling time: the last time ``|y - y_end| >= band * scale``; ``scale = |y_end - y0|``
  (``reference="step"``) or ``max |y - y_end|`` (``reference="peak"``, for deviation signals that
  return to zero such as the speed deviation). ``step_info``'s ``SettlingTime`` is the "step"
  definition with ``y0 = 0`` sampled on the grid (``interpolate=False`` reproduces it exactly).
* the error integrals ``itae = ∫ t |e| dt``, ``ise = ∫ e² dt``, ``itse = ∫ t e² dt`` by the
  trapezoidal rule; differentiable (usable as training or tuning objectives).
"""

from __future__ import annotations

import math
from typing import Any

import torch
from torch import Tensor

__all__ = [
    "final_value",
    "overshoot",
    "settling_time",
    "peak",
    "rise_time",
    "itae",
    "ise",
    "itse",
    "step_metrics",
    "AUTO_STEP_RATIO",
    "REFERENCES",
]

#: ``reference="auto"`` uses the step size as the band's scale unless
#: ``|y_end - y0| < AUTO_STEP_RATIO * max|y - y_end|``, i.e. unless the net change is below 10 %
#: of the peak excursion (a signal that returns close to where it started, such as Δω).
AUTO_STEP_RATIO = 0.1
REFERENCES = ("auto", "step", "peak")


# --------------------------------------------------------------------------------------------
# input handling
# --------------------------------------------------------------------------------------------


def _as_trace(y: Any, name: str) -> Tensor:
    try:
        y = torch.as_tensor(y)
    except (TypeError, ValueError, RuntimeError) as exc:
        raise TypeError(f"{name} must be a tensor or array of shape (..., T)") from exc
    if y.is_complex():
        raise TypeError(f"{name} must be real, got dtype {y.dtype}")
    if not y.is_floating_point():
        y = y.to(torch.get_default_dtype())
    return y


def _check(t: Any, y: Any, name: str = "y", check_finite: bool = True) -> tuple[Tensor, Tensor]:
    """Convert and validate ``t`` (T,) and ``y`` (..., T); ``t`` takes ``y``'s dtype and device."""
    y = _as_trace(y, name)
    if y.ndim < 1:
        raise ValueError(f"{name} must have shape (..., T), got a scalar")
    try:
        t = torch.as_tensor(t, dtype=y.dtype, device=y.device)
    except (TypeError, ValueError, RuntimeError) as exc:
        raise TypeError("t must be a tensor or array of shape (T,)") from exc
    if t.ndim != 1:
        raise ValueError(f"t must have shape (T,), got {tuple(t.shape)}")
    if t.shape[0] < 2:
        raise ValueError(f"t must have at least 2 samples, got {t.shape[0]}")
    if y.shape[-1] != t.shape[0]:
        raise ValueError(
            f"{name} must have shape (..., T) with T = len(t) = {t.shape[0]}, got {tuple(y.shape)}"
        )
    if not bool(torch.isfinite(t).all()):
        raise ValueError("t must be finite")
    if not bool((t[1:] > t[:-1]).all()):
        raise ValueError(f"t must be strictly increasing (in {y.dtype})")
    if check_finite and not bool(torch.isfinite(y).all()):
        raise ValueError(f"{name} contains NaN or inf")
    return t, y


def _level(value: Any, default: Tensor, name: str) -> Tensor:
    """A per-trace level (y0 or y_end): None -> default, else broadcast to default's shape."""
    if value is None:
        return default
    try:
        v = torch.as_tensor(value, dtype=default.dtype, device=default.device)
        v = torch.broadcast_to(v, default.shape)
    except (TypeError, ValueError, RuntimeError) as exc:
        raise ValueError(
            f"{name} must be a number or broadcastable to the batch shape {tuple(default.shape)}"
        ) from exc
    if not bool(torch.isfinite(v).all()):
        raise ValueError(f"{name} must be finite")
    return v


def _check_tail(tail: Any, n: int) -> int:
    if isinstance(tail, bool) or not isinstance(tail, int):
        raise TypeError(f"tail must be an int (number of final samples), got {type(tail).__name__}")
    if not 1 <= tail <= n:
        raise ValueError(f"tail must be in 1..{n} (the number of samples), got {tail}")
    return tail


def _take(x: Tensor, idx: Tensor) -> Tensor:
    """x (..., T) at integer positions idx (...) -> (...)."""
    return x.gather(-1, idx.unsqueeze(-1)).squeeze(-1)


def _levels(y: Tensor, y0: Any, y_end: Any, tail: int) -> tuple[Tensor, Tensor]:
    start = _level(y0, y[..., 0], "y0")
    end = _level(y_end, y[..., -_check_tail(tail, y.shape[-1]) :].mean(-1), "y_end")
    return start, end


# --------------------------------------------------------------------------------------------
# levels and step characteristics
# --------------------------------------------------------------------------------------------


def final_value(y: Any, tail: int = 1) -> Tensor:
    """Final value of traces: the mean of the last ``tail`` samples.

    Parameters
    ----------
    y : Tensor, shape (..., T)
    tail : int
        Number of final samples averaged (1: the last sample, as python-control's step_info).

    Returns
    -------
    Tensor, shape (...)
    """
    y = _as_trace(y, "y")
    if y.ndim < 1:
        raise ValueError("y must have shape (..., T), got a scalar")
    if not bool(torch.isfinite(y).all()):
        raise ValueError("y contains NaN or inf")
    return y[..., -_check_tail(tail, y.shape[-1]) :].mean(-1)


def overshoot(
    t: Any, y: Any, y0: Any = None, y_end: Any = None, tail: int = 1, check_finite: bool = True
) -> Tensor:
    """Percent overshoot beyond the final value in the direction of travel.

    ``100 * max_k(s * (y_k - y_end)) / |y_end - y0|`` with ``s = sign(y_end - y0)``, clipped at 0.
    A rising step gives ``100 max(y - y_end)/|y_end - y0|``; a falling step the mirror image.
    NaN where ``y_end == y0`` (no step: use :func:`peak` for such signals).

    Parameters
    ----------
    t : Tensor, shape (T,)
    y : Tensor, shape (..., T)
    y0, y_end : float or Tensor broadcastable to (...), optional
        Initial and final values (default: first sample, mean of the last ``tail`` samples).
    tail : int
    check_finite : bool
        Raise ValueError if ``y`` has NaN/inf.

    Returns
    -------
    Tensor, shape (...)
    """
    t, y = _check(t, y, check_finite=check_finite)
    start, end = _levels(y, y0, y_end, tail)
    step = end - start
    direction = torch.sign(step)
    excess = (direction.unsqueeze(-1) * (y - end.unsqueeze(-1))).amax(-1).clamp_min(0.0)
    out = 100.0 * excess / step.abs()
    return torch.where(step != 0, out, torch.full_like(out, math.nan))


def peak(t: Any, y: Any, y0: Any = None, check_finite: bool = True) -> tuple[Tensor, Tensor]:
    """Peak value and time: the sample farthest from the initial value.

    ``k = argmax |y_k - y0|`` (first occurrence); returns ``(y_k, t_k)``. For a step this is the
    overshoot peak (or the final level of a monotone response), for a deviation signal starting
    at 0 (e.g. Δω) its largest excursion. With ``y0 = 0``, ``|y_k|`` and ``t_k`` are
    python-control step_info's ``Peak`` and ``PeakTime``.

    Parameters
    ----------
    t : Tensor, shape (T,)
    y : Tensor, shape (..., T)
    y0 : float or Tensor broadcastable to (...), optional
        Reference level (default: the first sample).

    Returns
    -------
    value : Tensor, shape (...)
        The signed sample value ``y_k``.
    time : Tensor, shape (...)
    """
    t, y = _check(t, y, check_finite=check_finite)
    start = _level(y0, y[..., 0], "y0")
    k = (y - start.unsqueeze(-1)).abs().argmax(-1)
    return _take(y, k), t[k]


def _first_crossing(t: Tensor, g: Tensor, interpolate: bool) -> Tensor:
    """First time g >= 0 (g (..., T)); linear interpolation between samples; NaN if never."""
    n = g.shape[-1]
    pos = torch.arange(n, device=g.device)
    hit = g >= 0
    i = torch.where(hit, pos, n).amin(-1)  # first index with g >= 0
    never = i >= n
    i = i.clamp(max=n - 1)
    at = t[i]
    if interpolate:
        j = (i - 1).clamp(min=0)
        g_prev, g_now = _take(g, j), _take(g, i)
        denom = torch.where(i > 0, g_now - g_prev, torch.ones_like(g_now))  # > 0 when i > 0
        frac = torch.where(i > 0, -g_prev / denom, torch.ones_like(g_now))
        at = t[j] + frac * (t[i] - t[j])
    return torch.where(never, torch.full_like(at, math.nan), at)


def rise_time(
    t: Any,
    y: Any,
    limits: tuple[float, float] = (0.1, 0.9),
    y0: Any = None,
    y_end: Any = None,
    tail: int = 1,
    interpolate: bool = True,
    check_finite: bool = True,
) -> Tensor:
    """Time from ``limits[0]`` to ``limits[1]`` of the way from ``y0`` to ``y_end``.

    The crossing of fraction ``f`` is the first time ``s (y - y0) >= f |y_end - y0|``;
    ``interpolate=False`` takes the first sample at or past it (python-control's step_info
    ``RiseTime`` for steps from 0), ``True`` interpolates linearly between samples.
    NaN where ``y_end == y0`` or a level is never reached.

    Parameters
    ----------
    t : Tensor, shape (T,)
    y : Tensor, shape (..., T)
    limits : (float, float)
        Fractions ``0 <= lo < hi <= 1``.
    y0, y_end : float or Tensor broadcastable to (...), optional
    tail : int
    interpolate : bool

    Returns
    -------
    Tensor, shape (...)
    """
    lo, hi = (float(v) for v in limits)
    if not 0.0 <= lo < hi <= 1.0:
        raise ValueError(f"limits must satisfy 0 <= lo < hi <= 1, got {limits!r}")
    t, y = _check(t, y, check_finite=check_finite)
    start, end = _levels(y, y0, y_end, tail)
    step = end - start
    travel = torch.sign(step).unsqueeze(-1) * (y - start.unsqueeze(-1))
    size = step.abs().unsqueeze(-1)
    t_lo = _first_crossing(t, travel - lo * size, interpolate)
    t_hi = _first_crossing(t, travel - hi * size, interpolate)
    out = t_hi - t_lo
    return torch.where(step != 0, out, torch.full_like(out, math.nan))


def _band_scale(e_abs: Tensor, start: Tensor, end: Tensor, reference: str) -> Tensor:
    step = (end - start).abs()
    excursion = e_abs.amax(-1)
    if reference == "step":
        return step
    if reference == "peak":
        return excursion
    return torch.where(step >= AUTO_STEP_RATIO * excursion, step, excursion)


def settling_time(
    t: Any,
    y: Any,
    band: float = 0.02,
    reference: str = "auto",
    y_end: Any = None,
    y0: Any = None,
    tail: int = 1,
    interpolate: bool = True,
    check_finite: bool = True,
) -> Tensor:
    """Last time the trace is outside the band ``|y - y_end| < band * scale``.

    ``scale`` is ``|y_end - y0|`` for ``reference="step"`` (the step size) and
    ``max_k |y_k - y_end|`` (the peak excursion) for ``reference="peak"``; ``"auto"`` picks
    "step" unless ``|y_end - y0| < AUTO_STEP_RATIO (0.1) * max|y - y_end|``. For a step whose
    overshoot is below 100 % the two scales coincide (the largest excursion from the final value
    is the initial one). Let ``k`` be the last sample with ``|y_k - y_end| >= band * scale``:
    ``interpolate=False`` returns ``t[k+1]``, the first sample of the final stay inside the band
    (python-control's step_info ``SettlingTime`` for a step from 0 with ``reference="step"``);
    ``interpolate=True`` (default) returns the band crossing interpolated linearly between
    ``t[k]`` and ``t[k+1]`` (error O(dt²) instead of O(dt)).

    Returns ``t[0]`` (0 for a record starting at 0) if the trace never leaves the band and NaN if
    it is still outside at the last sample (not settled within the record).

    Parameters
    ----------
    t : Tensor, shape (T,)
    y : Tensor, shape (..., T)
    band : float
        Relative half-width of the band (0.02 = 2 %).
    reference : {"auto", "step", "peak"}
    y_end, y0 : float or Tensor broadcastable to (...), optional
        Final and initial values (default: mean of the last ``tail`` samples, first sample).
    tail : int
    interpolate : bool
    check_finite : bool

    Returns
    -------
    Tensor, shape (...)
    """
    if reference not in REFERENCES:
        raise ValueError(f"reference must be one of {list(REFERENCES)}, got {reference!r}")
    band = float(band)
    if not (math.isfinite(band) and 0.0 < band < 1.0):
        raise ValueError(f"band must be in (0, 1), got {band!r}")
    t, y = _check(t, y, check_finite=check_finite)
    start, end = _levels(y, y0, y_end, tail)
    e_abs = (y - end.unsqueeze(-1)).abs()
    threshold = (band * _band_scale(e_abs, start, end, reference)).unsqueeze(-1)
    # g >= 0 outside the band; a zero scale (constant trace) counts any deviation as outside
    g = e_abs - threshold
    outside = torch.where(threshold > 0, g >= 0, e_abs > 0)
    n = y.shape[-1]
    pos = torch.arange(n, device=y.device)
    k = torch.where(outside, pos, -1).amax(-1)
    never = k < 0
    unsettled = k >= n - 1
    k = k.clamp(0, n - 2)
    after = t[k + 1]
    if interpolate:
        g_out, g_in = _take(g, k), _take(g, k + 1)  # g_out >= 0 > g_in on valid rows
        denom = g_out - g_in
        valid = denom > 0
        frac = torch.where(valid, g_out / torch.where(valid, denom, torch.ones_like(denom)), 1.0)
        after = t[k] + frac * (t[k + 1] - t[k])
    out = torch.where(never, t[0].expand_as(after), after)
    return torch.where(unsettled, torch.full_like(out, math.nan), out)


# --------------------------------------------------------------------------------------------
# error integrals (differentiable)
# --------------------------------------------------------------------------------------------


def _trapezoid(t: Tensor, f: Tensor) -> Tensor:
    dt = t[1:] - t[:-1]
    return 0.5 * ((f[..., 1:] + f[..., :-1]) * dt).sum(-1)


def itae(t: Any, e: Any, check_finite: bool = True) -> Tensor:
    """Integral of time-weighted absolute error, ``∫ t |e| dt`` (trapezoidal rule).

    ``t`` enters as given: pass the time since the disturbance. Differentiable in ``e`` and ``t``
    (the subgradient of ``|e|`` at 0 is 0).

    Parameters
    ----------
    t : Tensor, shape (T,)
    e : Tensor, shape (..., T)
        Error or deviation trace (e.g. Δω).
    check_finite : bool
        Raise ValueError on NaN/inf in ``e``; pass False inside an optimiser that treats
        non-finite objectives as worst (e.g. :func:`powersys.ga.minimize`).

    Returns
    -------
    Tensor, shape (...)
    """
    t, e = _check(t, e, "e", check_finite)
    return _trapezoid(t, t * e.abs())


def ise(t: Any, e: Any, check_finite: bool = True) -> Tensor:
    """Integral of squared error, ``∫ e² dt`` (trapezoidal rule). Shapes as :func:`itae`."""
    t, e = _check(t, e, "e", check_finite)
    return _trapezoid(t, e * e)


def itse(t: Any, e: Any, check_finite: bool = True) -> Tensor:
    """Integral of time-weighted squared error, ``∫ t e² dt`` (trapezoidal rule).

    Shapes as :func:`itae`.
    """
    t, e = _check(t, e, "e", check_finite)
    return _trapezoid(t, t * e * e)


# --------------------------------------------------------------------------------------------
# everything at once
# --------------------------------------------------------------------------------------------


def step_metrics(
    t: Any,
    y: Any,
    band: float = 0.02,
    reference: str = "auto",
    y0: Any = None,
    y_end: Any = None,
    tail: int = 1,
    interpolate: bool = True,
    rise_limits: tuple[float, float] = (0.1, 0.9),
    check_finite: bool = True,
) -> dict[str, Tensor]:
    """All metrics of traces ``y`` (..., T) in one dict of (...) tensors.

    Keys: ``initial_value``, ``final_value``, ``is_step`` (bool: ``|y_end - y0| >=
    AUTO_STEP_RATIO * max|y - y_end|``, the rule of ``reference="auto"``), ``overshoot`` (%) and
    ``rise_time`` (both NaN where ``is_step`` is False: a trace that ends where it started has
    no step to overshoot, and dividing by its tiny net change is python-control step_info's
    pitfall), ``peak_value``, ``peak_time``, ``settling_time`` and ``itae``, ``ise``, ``itse`` of
    the deviation from the final value, ``e = y - y_end``. Arguments as in
    :func:`settling_time`; ``rise_limits`` as ``limits`` of :func:`rise_time`.
    """
    t, y = _check(t, y, check_finite=check_finite)
    start, end = _levels(y, y0, y_end, tail)
    kw = {"check_finite": False}
    value, time = peak(t, y, y0=start, **kw)
    e = y - end.unsqueeze(-1)
    is_step = (end - start).abs() >= AUTO_STEP_RATIO * e.abs().amax(-1)
    nan = torch.full_like(start, math.nan)
    os_ = overshoot(t, y, y0=start, y_end=end, **kw)
    rt = rise_time(t, y, rise_limits, y0=start, y_end=end, interpolate=interpolate, **kw)
    return {
        "initial_value": start,
        "final_value": end,
        "is_step": is_step,
        "overshoot": torch.where(is_step, os_, nan),
        "peak_value": value,
        "peak_time": time,
        "rise_time": torch.where(is_step, rt, nan),
        "settling_time": settling_time(
            t, y, band, reference, y_end=end, y0=start, interpolate=interpolate, **kw
        ),
        "itae": itae(t, e, **kw),
        "ise": ise(t, e, **kw),
        "itse": itse(t, e, **kw),
    }
