"""Batched, differentiable fixed-step RK4 simulation of the closed loop with disturbances.

The classical fourth-order Runge-Kutta rule (not torchdiffeq's 3/8 variant) integrates
:class:`powersys.plant.ClosedLoop` for the whole batch at once. Switching disturbances (a P_m
step, a fault switched on and off) are piecewise constant and must fall on step boundaries; they
are sampled at each step's midpoint, so every RK4 stage of a step sees the same network and the
method keeps its fourth order between switching instants. Smooth disturbances (wind gusts, wind
time series) are sampled at the stage times.

Loss of synchronism or divergence (non-finite states, ``|δ - δ0| > delta_limit``,
``|ω - 1| > omega_limit``, an SCIG farm's ``|slip| > SCIGFarm.slip_limit``, a network solution
that did not converge) is flagged per batch element, with the time and the first cause
(``SimulationResult.first_violation``); a flagged element is frozen at its last good state so it
can never poison the others with NaN, and the caller decides what to do with it. An SCIG farm
can be given its undervoltage / overspeed protection (``farm_trip``, :class:`SCIGTrip`), a
per-element latched state of the loop: no Python branch on the data.
"""

from __future__ import annotations

import contextlib
import logging
import math
import numbers
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields, replace

import numpy as np
import torch
from torch import Tensor

from .params import SCIGFarm, finite_real
from .plant import ClosedLoop
from .scig import SCIGTrip

__all__ = ["Disturbance", "FARM_TRIP_CAUSES", "NETWORK_VIOLATION", "SimulationResult", "simulate",
           "standard_disturbances"]

logger = logging.getLogger(__name__)

#: Flag a network solution whose residual at the start of its last Newton step exceeds this [pu]
#: (the error after that step is of the order of its square).
_NETWORK_TOL = 1e-3
#: Algebraic signals recorded on the time grid, besides the states.
_TRACES = ("Pe", "Vt", "Vm", "u_pss", "u_tcsc", "domega_dot", "P_farm", "Q_farm")
#: ``t_end`` must be a whole number of steps: ``|t_end / dt - round(t_end / dt)|`` at most this
#: times ``t_end / dt`` (float rounding of decimal inputs is ~1e-16; anything larger is a
#: horizon the fixed-step integrator cannot reach).
_STEP_RTOL = 1e-9
#: RK4 steps per call of the compiled chunk (``simulate(compile=True)``). A compiled call has a
#: fixed cost (guards, the wrapper, ~60 buffer allocations per step) next to ~100 us of
#: arithmetic per step for a GA batch of 162 systems, so steps share calls; but the first
#: (cold-cache) compilation grows faster than the chunk (measured for the constant-power farm,
#: 162 systems: 1, 2, 4 steps per call -> 0.185, 0.149, 0.119 s per 2 s simulated and about
#: 46, 79, 188 s of cold compilation; docs/benchmarks_sim.md). Two is the compromise.
_COMPILED_CHUNK = 2
#: Default of :func:`simulate`'s ``max_memory_gb`` [GiB]. A keyword argument rather than a
#: module constant alone: a caller with a big machine raises it for one call without global
#: state, and ``None`` turns the check off. 4 GiB is about 7 times the largest run in this
#: repository (benchmarks/sim_bench.py's 16 200 systems over 0.5 s, ~0.6 GiB; the experiments'
#: evaluation runs take ~0.01 GiB) and below a laptop's memory, so only a horizon or a batch
#: that is wrong by orders of magnitude trips it.
DEFAULT_MAX_MEMORY_GB = 4.0
#: ``SimulationResult.farm_trip`` codes: 0 no trip, 1 undervoltage, 2 overspeed.
FARM_TRIP_CAUSES: tuple[str, str, str] = ("", "undervoltage", "overspeed")
#: :meth:`SimulationResult.violation_names`' name of a network solution that did not converge.
NETWORK_VIOLATION = "network"


@dataclass(frozen=True)
class Disturbance:
    """A disturbance schedule (any combination of the parts below; all default to none).

    Attributes
    ----------
    pm_step : float
        Mechanical-power step [pu] at ``pm_time``.
    pm_step_frac : float
        Mechanical-power step as a fraction of the equilibrium ``P_m`` (0.1 = +10 %).
    pm_time : float
        Time of the P_m step [s].
    fault_time : float or None
        Start of a three-phase fault at bus m [s] (reactance ``Network.X_fault``).
    fault_duration : float
        Fault duration before clearing, without a line trip [s].
    wind_step : float
        Wind-speed step [m/s] at ``wind_time``.
    wind_time : float
    gust_amplitude : float
        Peak of a (1 - cos) wind gust [m/s] starting at ``gust_time`` and lasting ``gust_duration``.
    gust_time, gust_duration : float
    wind_series : (array, array) or None
        Times [s] and wind-speed deviations [m/s], linearly interpolated and held after the
        last time; before the first time the series does not act (deviation 0), so a series
        that starts at 1.5 s with 2 m/s steps to 2 m/s there. Copied on construction (stored
        as two tuples of floats): changing the arrays afterwards does not change the
        disturbance. Tensors must not require grad (the series is interpolated by numpy,
        outside autograd).
    name : str
        Label used in reports.

    Raises
    ------
    ValueError
        A non-finite value, a non-positive duration, or an event time (``pm_time``,
        ``fault_time``, ``wind_time``, ``gust_time``, the times of ``wind_series``) before
        ``t = 0``, where the simulation starts (such an event would silently never happen).
    """

    pm_step: float = 0.0
    pm_step_frac: float = 0.0
    pm_time: float = 1.0
    fault_time: float | None = None
    fault_duration: float = 0.1
    wind_step: float = 0.0
    wind_time: float = 1.0
    gust_amplitude: float = 0.0
    gust_time: float = 1.0
    gust_duration: float = 4.0
    wind_series: tuple | None = None
    name: str = ""

    def __post_init__(self) -> None:
        for f in ("pm_step", "pm_step_frac", "pm_time", "fault_duration", "wind_step",
                  "wind_time", "gust_amplitude", "gust_time", "gust_duration"):
            object.__setattr__(self, f, finite_real(getattr(self, f), f"Disturbance.{f}"))
        if self.fault_time is not None:
            object.__setattr__(self, "fault_time",
                               finite_real(self.fault_time, "Disturbance.fault_time"))
        if not isinstance(self.name, str):
            raise TypeError(f"Disturbance.name must be a str, got {type(self.name).__name__}")
        # the simulation starts at t = 0: an event before it would silently never happen
        for f in ("pm_time", "fault_time", "wind_time", "gust_time"):
            if getattr(self, f) is not None and getattr(self, f) < 0:
                raise ValueError(f"Disturbance.{f} must be >= 0 (the simulation starts at "
                                 f"t = 0), got {getattr(self, f)!r}")
        if self.fault_duration <= 0 or self.gust_duration <= 0:
            raise ValueError("Disturbance.fault_duration and gust_duration must be positive")
        if self.wind_series is not None:
            times, values = self._wind_series_arrays()
            if times.ndim != 1 or times.shape != values.shape or np.any(np.diff(times) <= 0):
                raise ValueError("Disturbance.wind_series must be (times, values) of equal "
                                 "1-D length with strictly increasing times")
            if times.size == 0:
                raise ValueError("Disturbance.wind_series must be non-empty")
            if not (np.isfinite(times).all() and np.isfinite(values).all()):
                bad = np.flatnonzero(~np.isfinite(values + times))[:5].tolist()
                raise ValueError("Disturbance.wind_series must be finite: fill NaN or missing "
                                 "samples (gaps) before simulating, got non-finite entries at "
                                 f"indices {bad}")
            if times[0] < 0:
                raise ValueError(f"Disturbance.wind_series times must be >= 0 (the simulation "
                                 f"starts at t = 0), got a first time of {times[0]!r}")
            # a copy: the caller's arrays may change after this (a NaN written into them later
            # must not reach a run)
            object.__setattr__(self, "wind_series", (tuple(times.tolist()),
                                                     tuple(values.tolist())))

    def _wind_series_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """``wind_series`` as two float arrays (``ValueError`` naming it if it is not a pair of
        sequences of real numbers)."""
        series = self.wind_series
        if isinstance(series, (tuple, list)) and any(
                isinstance(a, Tensor) and a.requires_grad for a in series):
            raise ValueError("Disturbance.wind_series must not require grad: the series is "
                             "interpolated by numpy, outside autograd; pass .detach()-ed "
                             "tensors (or arrays)")
        try:
            times, values = (np.array(a, dtype=float) for a in series)
        except (TypeError, ValueError, RuntimeError):
            raise ValueError("Disturbance.wind_series must be a pair (times, values) of "
                             "equal-length 1-D sequences of real numbers, got "
                             f"{self.wind_series!r:.80}") from None
        return times, values

    # piecewise-constant parts, evaluated at step midpoints
    def fault_on(self, t: Tensor) -> Tensor:
        """1 while the fault is applied, else 0 (n_t,)."""
        if self.fault_time is None:
            return torch.zeros_like(t)
        end = self.fault_time + self.fault_duration
        return ((t >= self.fault_time) & (t < end)).to(t.dtype)

    # smooth parts, evaluated at stage times
    def wind_deviation(self, t: Tensor) -> Tensor:
        """Wind-speed deviation [m/s] at times ``t`` (n_t,)."""
        dv = self.wind_step * (t >= self.wind_time).to(t.dtype)
        if self.gust_amplitude:
            s = ((t - self.gust_time) / self.gust_duration).clamp(0.0, 1.0)
            dv = dv + 0.5 * self.gust_amplitude * (1.0 - torch.cos(2.0 * math.pi * s))
        if self.wind_series is not None:
            times, values = self._wind_series_arrays()
            tt = t.detach().cpu().numpy()
            series = np.where(tt >= times[0], np.interp(tt, times, values), 0.0)
            dv = dv + torch.as_tensor(series, dtype=t.dtype, device=t.device)
        return dv

    @property
    def switching_times(self) -> tuple[float, ...]:
        times = []
        if self.pm_step or self.pm_step_frac:
            times.append(self.pm_time)
        if self.fault_time is not None:
            times += [self.fault_time, self.fault_time + self.fault_duration]
        if self.wind_step:
            times.append(self.wind_time)
        return tuple(times)

    @property
    def has_fault(self) -> bool:
        return self.fault_time is not None

    @property
    def onset(self) -> float | None:
        """Earliest time [s] at which any part of the disturbance acts; None if there is none.

        The candidates are ``pm_time`` (if ``pm_step`` or ``pm_step_frac`` is non-zero),
        ``fault_time`` (if a fault is set), ``wind_time`` (if ``wind_step`` is non-zero),
        ``gust_time`` (if ``gust_amplitude`` is non-zero) and the first time of
        ``wind_series``. Time-domain metrics are measured from it
        (``powersys.metrics``' ``t0``; ``docs/ga_metrics.md``).
        """
        times = []
        if self.pm_step or self.pm_step_frac:
            times.append(self.pm_time)
        if self.fault_time is not None:
            times.append(self.fault_time)
        if self.wind_step:
            times.append(self.wind_time)
        if self.gust_amplitude:
            times.append(self.gust_time)
        if self.wind_series is not None:
            times.append(self.wind_series[0][0])
        return min(times) if times else None


class _NamedDisturbances(dict):
    """A ``dict`` of named disturbances whose missing keys raise a ``KeyError`` that lists the
    valid names (instead of a bare ``KeyError: 'typo'``)."""

    def __missing__(self, key):
        names = ", ".join(repr(k) for k in self)
        raise KeyError(f"unknown disturbance {key!r}; the standard disturbances are {names}")


def standard_disturbances(t0: float = 1.0) -> dict[str, Disturbance]:
    """The study's three disturbances (docs/model.md §8), starting at ``t0`` [s].

    ``pm_step``: +10 % of P_m; ``fault``: three-phase fault at bus m for 100 ms, cleared without a
    line trip; ``wind_gust``: a 1 - cos gust of +2 m/s over 4 s.

    Returns
    -------
    dict
        Name -> Disturbance, in that order (a ``dict`` subclass).

    Raises
    ------
    KeyError
        On looking up a name that is not one of them; the message lists the valid names.
    """
    return _NamedDisturbances({
        "pm_step": Disturbance(pm_step_frac=0.1, pm_time=t0, name="pm_step"),
        "fault": Disturbance(fault_time=t0, fault_duration=0.1, name="fault"),
        "wind_gust": Disturbance(gust_amplitude=2.0, gust_time=t0, gust_duration=4.0,
                                 name="wind_gust"),
    })


@dataclass
class SimulationResult:
    """Traces on the time grid.

    Attributes
    ----------
    t : Tensor, shape (n_t,)
    x : Tensor, shape (..., n_t, n_states)
    state_names : tuple of str
    Pe, Vt, Vm : Tensor, shape (..., n_t)
        Generator electrical power, terminal and bus-m voltage magnitudes [pu].
    u_pss, u_tcsc : Tensor, shape (..., n_t)
        Controller outputs.
    domega_dot : Tensor, shape (..., n_t)
        Rotor acceleration dω/dt [pu/s] (the controllers' second measurement).
    P_farm, Q_farm : Tensor, shape (..., n_t)
        Active and reactive power delivered by the farm at bus m [pu, system base] (0 without).
    diverged : Tensor of bool, shape (...)
        Loss of synchronism / divergence flag; such elements are frozen after ``t_diverged``.
    t_diverged : Tensor, shape (...)
        Time of the flag (``inf`` where none).
    wind_out_of_range : Tensor of bool, shape (...), or None
        Where the wind speed (operating point plus disturbance) left the farm's
        ``[v_cut_in, v_cut_out]`` at some time, so that the farm switched off (a warning is
        logged); None without a farm.
    first_violation : Tensor of int64, shape (...), or None
        What raised the flag: the index (into ``state_names``) of the state that left its
        limit or became non-finite (``delta``, ``omega``, ``wind.slip``, ...),
        ``len(state_names)`` for a network solution that did not converge while every state
        was within its limit, -1 where nothing was flagged; :meth:`violation_names` gives the
        names. Of several states beyond their limits in the same step, the one furthest
        beyond relative to its limit (a non-finite one: infinitely far). Set by
        :func:`simulate`.
    t_farm_trip : Tensor, shape (...), or None
        When the SCIG farm's protection tripped it (``inf`` where it did not); None unless
        ``simulate`` had a ``farm_trip``.
    farm_trip : Tensor of int64, shape (...), or None
        Why: an index into :data:`FARM_TRIP_CAUSES` (0 none, 1 undervoltage, 2 overspeed);
        :meth:`farm_trip_names`. None unless ``simulate`` had a ``farm_trip``.
    """

    t: Tensor
    x: Tensor
    state_names: tuple[str, ...]
    Pe: Tensor
    Vt: Tensor
    Vm: Tensor
    u_pss: Tensor
    u_tcsc: Tensor
    domega_dot: Tensor
    diverged: Tensor
    t_diverged: Tensor
    P_farm: Tensor | None = None
    Q_farm: Tensor | None = None
    wind_out_of_range: Tensor | None = None
    first_violation: Tensor | None = None
    t_farm_trip: Tensor | None = None
    farm_trip: Tensor | None = None

    def violation_names(self) -> np.ndarray | str:
        """``first_violation`` by name: an array of str of the batch shape (a str for a 0-d
        batch) holding a state name, ``"network"`` (:data:`NETWORK_VIOLATION`) or ``""`` where
        nothing was flagged.

        Raises
        ------
        ValueError
            The result has no ``first_violation`` (it was not made by :func:`simulate`).
        """
        if self.first_violation is None:
            raise ValueError("this SimulationResult has no first_violation")
        names = np.array([*self.state_names, NETWORK_VIOLATION, ""], dtype=object)
        return names[self.first_violation.cpu().numpy()]

    def farm_trip_names(self) -> np.ndarray | str:
        """``farm_trip`` by name (:data:`FARM_TRIP_CAUSES`): an array of str of the batch shape
        (a str for a 0-d batch), ``""`` where the farm did not trip.

        Raises
        ------
        ValueError
            The run had no ``farm_trip``.
        """
        if self.farm_trip is None:
            raise ValueError("this SimulationResult has no farm trip (simulate without "
                             "farm_trip)")
        return np.array(FARM_TRIP_CAUSES, dtype=object)[self.farm_trip.cpu().numpy()]

    def __getitem__(self, name: str) -> Tensor:
        """Trace (..., n_t) of a state by name, or of ``Pe``/``Vt``/``Vm``/``u_pss``/``u_tcsc``."""
        if name in self.state_names:
            return self.x[..., self.state_names.index(name)]
        if name in _TRACES:
            return getattr(self, name)
        raise KeyError(f"unknown trace {name!r}; states are {self.state_names}")

    @property
    def domega(self) -> Tensor:
        """Speed deviation ω - 1 [pu], shape (..., n_t)."""
        return self["omega"] - 1.0

    @property
    def delta_deg(self) -> Tensor:
        """Rotor angle [deg], shape (..., n_t)."""
        return torch.rad2deg(self["delta"])


def _signals(disturbances: Sequence[Disturbance], fn, t: Tensor) -> Tensor:
    """Stack one signal of every disturbance: (n_t,) for one, (S, n_t) for S disturbances."""
    sig = [fn(d, t) for d in disturbances]
    return sig[0] if len(sig) == 1 else torch.stack(sig, dim=0)


def simulate(system: ClosedLoop, disturbance: Disturbance | Sequence[Disturbance] | None = None,
             t_end: float = 10.0, dt: float = 0.005, *, x0: Tensor | None = None,
             record_every: int = 1, delta_limit: float = math.pi, omega_limit: float = 0.1,
             compile: bool = False, warn_diverged: bool = True,
             max_memory_gb: float | None = DEFAULT_MAX_MEMORY_GB,
             farm_trip: SCIGTrip | None = None) -> SimulationResult:
    """Integrate the closed loop with classical RK4 from ``x0`` (default: its equilibrium).

    Parameters
    ----------
    system : ClosedLoop
        Plant + controllers; its batch shape is ``(...)``.
    disturbance : Disturbance or sequence of S Disturbances, optional
        With a sequence, signals get a trailing batch axis of length S that must broadcast with
        the system's batch shape (e.g. operating points shaped ``(n_op, 1)`` give ``(n_op, S)``).
        S disturbances with different ``wind_series`` (e.g. the turbulence of S seeds,
        :meth:`powersys.turbulence.Turbulence.disturbances`) are one vectorised run: element
        ``[..., i]`` equals the run of disturbance ``i`` alone.
        Every part that acts (see ``Disturbance.onset``) must start before the end of the run:
        ``pm_time`` (with a non-zero ``pm_step`` or ``pm_step_frac``) and ``fault_time`` before
        the last step's midpoint ``t_end - dt/2``, where these piecewise-constant parts are
        sampled; ``wind_time`` (non-zero ``wind_step``), ``gust_time`` (non-zero
        ``gust_amplitude``) and the first time of ``wind_series`` before ``t_end``.
    t_end, dt : float
        Horizon and step [s]: finite and positive real numbers (int, float, NumPy scalars and
        0-d real tensors are accepted, ``bool`` and strings are not), ``t_end > dt``, and
        ``t_end`` a whole number of steps (``t_end / dt`` within a relative ``1e-9`` of an
        integer ``n_steps``), so that the run ends at ``t_end``; ``t[-1]`` is ``n_steps * dt``.
        A float32 or float16 scalar is read as the shortest decimal that prints as it
        (``np.float32(0.01)`` -> 0.01; its binary value is ~1e-8 off).
        Switching times should be multiples of ``dt`` (a warning otherwise).
    x0 : Tensor, shape (..., n_states), optional
        Initial state (default ``system.initial_state()``): a finite tensor with the dtype and
        device of ``system.initial_state()``, ``n_states`` entries on the last axis and a batch
        shape that broadcasts with the system's.
    record_every : int
        Keep every k-th step in the traces: the records are at ``t = 0, k dt, 2 k dt, ...,
        t_end``, so ``k`` must be an integer >= 1 that divides ``n_steps`` (then ``t``, ``x``
        and the signals all have ``n_steps / k + 1`` samples and equal the every-step run
        subsampled with ``[..., ::k]``). Python ints, NumPy integers and 0-d integer tensors are
        accepted; floats are refused even when integral (``2.0``), since a computed ratio such
        as ``0.1 / dt`` may be ``9.999999999999998``: round it explicitly.
    delta_limit : float
        Loss of synchronism when ``|δ - δ0|`` exceeds this [rad] (default π); finite, positive.
    omega_limit : float
        Divergence when ``|ω - 1|`` exceeds this [pu]; finite, positive.
    compile : bool
        ``torch.compile`` the time loop: chunks of consecutive RK4 steps (two per call) run as
        one compiled graph on the unbound states (:meth:`RightHandSide.rates`), with the same
        results as the eager loop to rounding (tests/test_simulate_compiled.py) and the same
        divergence flags; steps where the network switches (a fault applied or cleared) and a
        tail shorter than a chunk run eagerly. About 7x faster than eager for a GA batch of
        162 systems, after a one-off compilation of 1-2 minutes on a cold inductor cache and
        about 6 s on a warm one (docs/benchmarks_sim.md). Each new batch shape, dtype or set of
        disturbance kinds compiles anew; with autograd the backward is compiled too (equal
        gradients, but a cold compile of several minutes: refine eagerly).
    warn_diverged : bool
        Log a warning when elements diverge (optimisers evaluating random candidates turn it
        off; the flags in the result are always set).
    max_memory_gb : float or None
        Refuse a run whose estimated peak memory exceeds this many GiB (default
        ``DEFAULT_MAX_MEMORY_GB`` = 4): the recorded traces (``n_steps / record_every + 1``
        records x batch elements x (n_states + 8 signals) x itemsize, counted twice since the
        per-record list and the stacked result coexist) plus the per-step disturbance schedules
        (``n_steps`` x (batch of P_m + a few disturbance rows) x itemsize). The check runs before
        anything of size ``n_steps`` is allocated. ``None`` turns it off.
    farm_trip : SCIGTrip, optional
        The SCIG farm's undervoltage / overspeed protection (:class:`powersys.scig.SCIGTrip`);
        off by default (no trip, the results unchanged to the bit). When a stage trips, the
        farm is disconnected from the next step on (its admittance and capacitor removed,
        ``P_farm = Q_farm = 0``, its states frozen: the farm model's own switch-off, reached by
        presenting the tripped farm with zero wind speed); ``t_farm_trip`` and ``farm_trip``
        of the result record when and why. Needs a case with an :class:`SCIGFarm`.

    Returns
    -------
    SimulationResult

    Raises
    ------
    TypeError
        ``system`` not a :class:`ClosedLoop`; ``disturbance`` not a Disturbance, ``None`` or a
        non-empty sequence of Disturbances (a string or a dict of them included); ``t_end``,
        ``dt``, ``delta_limit``, ``omega_limit`` or ``max_memory_gb`` not a real number (a
        ``bool``, a string, a tensor with more than one element, ...); ``record_every`` not an
        integer (a float, a ``bool``, a string, ...); ``compile`` or ``warn_diverged`` not a
        ``bool``; ``x0`` not a tensor or not of the system's dtype; ``farm_trip`` not an
        ``SCIGTrip``.
    ValueError
        ``t_end``, ``dt``, ``delta_limit``, ``omega_limit`` or ``max_memory_gb`` not finite and
        positive; ``t_end <= dt``; ``t_end`` not a multiple of ``dt`` (the message gives the
        nearest valid values); ``record_every < 1`` or not a divisor of ``n_steps``; a
        disturbance part that starts at or after the end of the run (the message names the
        ``Disturbance`` field); ``x0`` of the wrong shape, on another device or not finite;
        S disturbances that do not broadcast with the system's batch shape; an estimated peak
        memory above ``max_memory_gb`` (the message gives the GiB); ``farm_trip`` for a case
        without an SCIG farm.
    """
    if not isinstance(system, ClosedLoop):
        raise TypeError(f"system must be a powersys.ClosedLoop, got {type(system).__name__}")
    _check_system_tensors(system)
    dt = _positive_real("dt", dt)
    t_end = _positive_real("t_end", t_end)
    n_steps = _steps(t_end, dt)
    record_every = _record_every(record_every, n_steps, t_end, dt)
    delta_limit = _positive_real("delta_limit", delta_limit)
    omega_limit = _positive_real("omega_limit", omega_limit)
    compile = _flag("compile", compile)
    warn_diverged = _flag("warn_diverged", warn_diverged)
    if max_memory_gb is not None:
        max_memory_gb = _positive_real("max_memory_gb", max_memory_gb)
    if farm_trip is not None:
        if not isinstance(farm_trip, SCIGTrip):
            raise TypeError(f"farm_trip must be a powersys.scig.SCIGTrip or None, got "
                            f"{_describe(farm_trip)}")
        if not isinstance(system.case.wind, SCIGFarm):
            raise ValueError(f"farm_trip needs a case with an SCIG farm (StudyCase(wind="
                             f"SCIGFarm())), got wind={type(system.case.wind).__name__}")
    disturbances = _disturbance_list(disturbance)
    for i, d in enumerate(disturbances):
        _check_onsets(d, i, t_end, dt)
        for ts in d.switching_times:
            if abs(ts / dt - round(ts / dt)) > 1e-6:
                warnings.warn(f"switching time {ts} s of disturbance {d.name!r} is not a "
                              f"multiple of dt = {dt} s; RK4 loses accuracy there", stacklevel=2)

    x = _initial_state(system, x0).clone()
    args = (system, disturbances, x, n_steps, dt, record_every, delta_limit, omega_limit,
            compile, warn_diverged, max_memory_gb, farm_trip)
    if torch.is_grad_enabled():
        return _integrate(*args)
    # without autograd, inference mode saves the per-operation bookkeeping (about 15 % here);
    # the results are cloned out of it so that they are ordinary tensors for the caller
    with torch.inference_mode():
        result = _integrate(*args)
    return replace(result, **{f.name: getattr(result, f.name).clone() for f in fields(result)
                              if isinstance(getattr(result, f.name), Tensor)})


# ---------------------------------------------------------------------------- argument checks
#: dtypes the simulator integrates in: half precision resolves the speed only to 1e-3 pu (its
#: spacing at 1.0), coarser than the speed deviations it is meant to show
_SYSTEM_DTYPES = (torch.float32, torch.float64)


def _check_system_tensors(system: ClosedLoop) -> None:
    """The loop's tensors must be float32 or float64 on a device that computes values.

    Raises
    ------
    TypeError
        ``system`` (``system.initial_state()``) has another dtype: float16 / bfloat16 (too
        coarse to resolve a speed deviation of 1e-4 pu), an integer or a complex dtype.
    ValueError
        Its tensors are on the ``meta`` device (shapes only, no values).
    """
    x = system.initial_state()
    if x.dtype not in _SYSTEM_DTYPES:
        why = ("half precision resolves the rotor speed only to about 1e-3 pu, coarser than "
               "the speed deviations of a swing" if x.dtype in (torch.float16, torch.bfloat16)
               else "the model's states are real numbers")
        raise TypeError(f"system has dtype {x.dtype}; it must be torch.float32 or torch.float64 "
                        f"({why}): convert it with system.to(torch.float64)")
    if x.device.type == "meta":
        raise ValueError("system is on the 'meta' device, which holds shapes but no values; move "
                         "it to a computing device (system.to('cpu'))")


def _describe(value) -> str:
    """``type value`` for error messages (a tensor by its shape and dtype)."""
    if isinstance(value, Tensor):
        return f"a tensor of shape {tuple(value.shape)} and dtype {value.dtype}"
    text = repr(value)
    return f"{type(value).__name__} {text if len(text) <= 60 else text[:57] + '...'}"


def _positive_real(name: str, value) -> float:
    """``value`` as a finite positive float: a real scalar (int, float, NumPy scalar, 0-d real
    tensor or array); TypeError for anything else (bool, str, complex, ...), ValueError when
    not finite and positive."""
    if isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be a real number, got the bool {value!r}")
    if isinstance(value, (Tensor, np.ndarray)):
        if isinstance(value, Tensor):
            kind_ok = not (value.dtype == torch.bool or value.is_complex())
        else:
            kind_ok = value.dtype.kind in "iuf"
        if value.ndim != 0 or not kind_ok:
            raise TypeError(f"{name} must be a real number or a 0-d real tensor, got "
                            f"{_describe(value)}")
        v = _widen(value.item() if isinstance(value, Tensor) else value[()], value.dtype)
    elif isinstance(value, numbers.Real):
        v = _widen(value, getattr(value, "dtype", None))
    else:
        raise TypeError(f"{name} must be a real number (int, float, NumPy scalar or 0-d "
                        f"tensor), got {_describe(value)}")
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be finite and positive, got {value!r}")
    return v


def _widen(value, dtype) -> float:
    """A real scalar as a float; a float32/float16 one (NumPy or torch) as the shortest decimal
    that prints as it (``np.float32(0.01)`` -> 0.01, not 0.009999999776...): its binary value
    is ~1e-8 off the decimal the caller meant, which no multiple-of-dt check could pass."""
    narrow = {torch.float32: np.float32, torch.float16: np.float16, torch.bfloat16: np.float32,
              np.dtype(np.float32): np.float32, np.dtype(np.float16): np.float16}.get(dtype)
    return float(str(narrow(value))) if narrow is not None else float(value)


def _flag(name: str, value) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be a bool (True or False), got {_describe(value)}")
    return bool(value)


def _steps(t_end: float, dt: float) -> int:
    """The number of steps, ``t_end / dt`` rounded, after checking that it is one."""
    if not t_end > dt:
        raise ValueError(f"t_end must be greater than dt (at least two steps), got "
                         f"t_end={t_end!r}, dt={dt!r}")
    ratio = t_end / dt
    if not math.isfinite(ratio):
        raise ValueError(f"t_end / dt overflows (t_end={t_end!r}, dt={dt!r}): no finite number "
                         "of steps reaches t_end")
    n = round(ratio)
    if abs(ratio - n) > _STEP_RTOL * ratio or n < 2:
        near = sorted({k for k in (math.floor(ratio), math.ceil(ratio)) if k >= 2})
        options = " or ".join(f"{k * dt:.12g}" for k in near)
        raise ValueError(
            f"t_end must be a multiple of dt: t_end={t_end!r} s and dt={dt!r} s give t_end / dt "
            f"= {ratio:.12g}, not a whole number of steps, so the run could not end at t_end "
            f"(it would end at {max(n, 1) * dt:.12g} s); use t_end = {options} s, or a dt that "
            "divides t_end")
    return n


def _record_every(value, n_steps: int, t_end: float, dt: float) -> int:
    """``record_every`` as an int >= 1 that divides ``n_steps``."""
    if isinstance(value, (bool, np.bool_)) or (isinstance(value, Tensor)
                                               and value.dtype == torch.bool):
        raise TypeError(f"record_every must be an integer >= 1, got the bool {value!r}")
    if isinstance(value, (Tensor, np.ndarray)):
        integral = (not (value.is_floating_point() or value.is_complex())
                    if isinstance(value, Tensor) else value.dtype.kind in "iu")
        if value.ndim != 0 or not integral:
            raise TypeError(f"record_every must be an integer >= 1 (an int, a NumPy integer or "
                            f"a 0-d integer tensor), got {_describe(value)}")
        k = int(value.item())
    elif isinstance(value, numbers.Integral):
        k = int(value)
    else:
        hint = (" (floats are refused even when integral: pass int(round(...)))"
                if isinstance(value, numbers.Real) else "")
        raise TypeError(f"record_every must be an integer >= 1 (an int, a NumPy integer or a "
                        f"0-d integer tensor), got {_describe(value)}{hint}")
    if k < 1:
        raise ValueError(f"record_every must be >= 1, got {value!r}")
    if n_steps % k:
        top = min(k - 1, n_steps)  # the nearest divisors, within 1e5 of record_every
        below = next((d for d in range(top, max(top - 100_000, 0), -1) if n_steps % d == 0),
                     None)
        above = next((d for d in range(k + 1, min(k + 100_000, n_steps) + 1)
                      if n_steps % d == 0), None)
        near = " or ".join(str(d) for d in (below, above) if d is not None)
        horizons = " or ".join(f"{m * k * dt:.12g}" for m in
                               sorted({max(n_steps // k, 1), n_steps // k + 1}))
        raise ValueError(
            f"record_every must divide the number of steps n_steps = t_end / dt = {n_steps} "
            f"(t_end={t_end!r} s, dt={dt!r} s) so that the last record falls on t_end, got "
            f"record_every={k}; use record_every = {near}, or t_end = {horizons} s")
    return k


def _disturbance_list(disturbance) -> list[Disturbance]:
    expected = "disturbance must be a Disturbance, None or a non-empty sequence of Disturbances"
    if disturbance is None:
        return [Disturbance()]
    if isinstance(disturbance, Disturbance):
        return [disturbance]
    if isinstance(disturbance, (str, bytes)):
        raise TypeError(f"{expected}, got the string {disturbance!r} (a named one is "
                        f"standard_disturbances()[{disturbance!r}])")
    if isinstance(disturbance, Mapping):
        raise TypeError(f"{expected}, got a mapping of {len(disturbance)} names (pass its "
                        "values: list(standard_disturbances().values()))")
    try:
        items = list(disturbance)
    except TypeError:
        raise TypeError(f"{expected}, got {_describe(disturbance)}") from None
    if not items:
        raise TypeError(f"{expected}, got an empty {type(disturbance).__name__}")
    for i, d in enumerate(items):
        if not isinstance(d, Disturbance):
            raise TypeError(f"{expected}; disturbance[{i}] is {_describe(d)}")
    return items


def _check_onsets(d: Disturbance, i: int, t_end: float, dt: float) -> None:
    """Every active part of ``d`` must start while the run can still see it (the candidates of
    ``Disturbance.onset``): a switching part before the last midpoint, a smooth one before
    ``t_end``."""
    label = f"disturbance {i}" + (f" ({d.name!r})" if d.name else "")
    last_mid = t_end - 0.5 * dt
    parts = []  # (field, time, what, latest time it can start and still act)
    if d.pm_step or d.pm_step_frac:
        parts.append(("pm_time", d.pm_time, "P_m step", last_mid))
    if d.fault_time is not None:
        parts.append(("fault_time", d.fault_time, "fault", last_mid))
    if d.wind_step:
        parts.append(("wind_time", d.wind_time, "wind step", t_end))
    if d.gust_amplitude:
        parts.append(("gust_time", d.gust_time, "wind gust", t_end))
    if d.wind_series is not None:
        parts.append(("wind_series", d.wind_series[0][0], "wind series", t_end))
    for field, time, what, latest in parts:
        if time >= latest:
            where = (f"at or after the last step's midpoint t_end - dt/2 = {last_mid:.12g} s, "
                     "where the switching parts are last sampled" if latest < t_end
                     else "at or after t_end")
            name = "the first time of Disturbance.wind_series" if field == "wind_series" \
                else f"Disturbance.{field}"
            raise ValueError(
                f"{name} = {time!r} s of {label} is {where} (t_end={t_end!r} s, dt={dt!r} s): "
                f"the {what} would never act; lengthen t_end or move the event earlier")


def _initial_state(system: ClosedLoop, x0) -> Tensor:
    """``x0`` checked against ``system.initial_state()`` (which it defaults to)."""
    ref = system.initial_state()
    if x0 is None:
        return ref
    shape = f"(..., {system.n_states})"
    if not isinstance(x0, Tensor):
        raise TypeError(f"x0 must be a torch.Tensor of shape {shape} like "
                        f"system.initial_state(), got {_describe(x0)}")
    if x0.ndim == 0 or x0.shape[-1] != system.n_states:
        raise ValueError(f"x0 must have shape {shape} with the {system.n_states} states "
                         f"{system.state_names} on the last axis, got shape {tuple(x0.shape)}")
    if x0.dtype != ref.dtype:
        raise TypeError(f"x0 must have the system's dtype {ref.dtype} (that of "
                        f"system.initial_state()), got {x0.dtype}; convert it with "
                        f"x0.to({ref.dtype})")
    try:
        torch.broadcast_shapes(x0.shape[:-1], ref.shape[:-1])
    except RuntimeError:
        raise ValueError(f"x0's batch shape {tuple(x0.shape[:-1])} does not broadcast with the "
                         f"system's {tuple(ref.shape[:-1])} (system.initial_state() has shape "
                         f"{tuple(ref.shape)})") from None
    if x0.device != ref.device:
        raise ValueError(f"x0 must be on the system's device {ref.device}, got {x0.device}")
    if not torch.isfinite(x0).all():
        raise ValueError("x0 must be finite")
    return x0


def _memory_bytes(n_steps: int, record_every: int, batch: int, n_states: int, n_pm: int,
                  n_dist: int, fault: bool, wind: bool, itemsize: int) -> int:
    """Estimated peak memory [bytes] of :func:`_integrate` (see ``max_memory_gb``)."""
    n_rec = n_steps // record_every + 1
    # the per-record lists and the stacked traces coexist at the end
    traces = 2 * n_rec * batch * (n_states + len(_TRACES)) * itemsize
    # t_half (2 n + 1), t_next (n), P_m (n_pm x n) and its two step rows (n_dist x n each)
    per_step = 3 * n_steps + 1 + n_pm * n_steps + 2 * n_dist * n_steps
    if fault:
        per_step += 2 * n_dist * n_steps  # the fault schedule and its host copy
    if wind:
        per_step += n_dist * (2 * n_steps + 1)  # the wind deviation at the stage times
    return traces + per_step * itemsize + 8 * n_steps  # + the Python list of switching flags


def _integrate(system: ClosedLoop, disturbances: list[Disturbance], x: Tensor, n_steps: int,
               dt: float, record_every: int, delta_limit: float, omega_limit: float,
               compile: bool, warn_diverged: bool,
               max_memory_gb: float | None = None,
               farm_trip: SCIGTrip | None = None) -> SimulationResult:
    """The RK4 loop of :func:`simulate` (arguments validated there; ``record_every`` divides
    ``n_steps``)."""
    dtype, device = x.dtype, x.device
    # broadcast everything to the full batch shape once
    Pm = system.Pm.to(dtype)
    if len(disturbances) > 1:
        try:
            torch.broadcast_shapes(Pm.shape, (len(disturbances),))
        except RuntimeError:
            raise ValueError(
                f"{len(disturbances)} disturbances add a trailing batch axis of that length, "
                f"which does not broadcast with the system's batch shape {tuple(Pm.shape)}; "
                "give the operating points a trailing axis of length 1 (e.g. P[:, None])"
            ) from None

    def pm_signal(t: Tensor) -> Tensor:
        """P_m = Pm + pm_abs + pm_frac * Pm at the midpoints ``t``, (..., n_t)."""
        pm_abs = _signals(disturbances, lambda d, t: (t >= d.pm_time).to(t.dtype) * d.pm_step, t)
        pm_frac = _signals(disturbances,
                           lambda d, t: (t >= d.pm_time).to(t.dtype) * d.pm_step_frac, t)
        return torch.addcmul(Pm.unsqueeze(-1) + pm_abs, Pm.unsqueeze(-1), pm_frac)

    force_newton = any(d.has_fault for d in disturbances)
    trip = None if farm_trip is None else _FarmTrip(farm_trip, system, dt, dtype)
    # a farm that can trip needs the per-call wind-speed factors: the trip acts through them
    uses_wind = system.has_wind and (trip is not None or any(
        d.wind_step or d.gust_amplitude or d.wind_series is not None for d in disturbances))
    newton = system.needs_newton or force_newton
    rhs = system.right_hand_side(newton=newton, wind_varies=uses_wind)
    if max_memory_gb is not None:
        # the full batch shape (controllers' parameters included) from one evaluation at the
        # first sample, before anything of length n_steps exists
        t0 = torch.zeros(1, dtype=dtype, device=device)
        t1 = t0 + dt / 2
        fault0 = _signals(disturbances, Disturbance.fault_on, t1)[..., 0] if force_newton \
            else None
        dv0 = _signals(disturbances, Disturbance.wind_deviation, t0)[..., 0] if uses_wind \
            else None
        with torch.no_grad():
            probe, _ = rhs(x, pm_signal(t1)[..., 0], fault0, dv0)
        n_batch = math.prod(probe.shape[:-1])
        n_pm = math.prod(torch.broadcast_shapes(
            Pm.shape, (len(disturbances),) if len(disturbances) > 1 else ()))
        need = _memory_bytes(n_steps, record_every, n_batch, x.shape[-1], n_pm,
                             len(disturbances), force_newton, uses_wind,
                             x.element_size()) / 2**30
        if need > max_memory_gb:
            raise ValueError(
                f"simulate would need about {need:.3g} GiB of memory (above max_memory_gb = "
                f"{max_memory_gb:g}) for t_end = {n_steps * dt:.12g} s at dt = {dt:g} s "
                f"({n_steps} steps) with record_every = {record_every} "
                f"({n_steps // record_every + 1} records) and {n_batch} batch elements of "
                f"{x.shape[-1]} states; shorten t_end, raise dt or record_every, or pass a "
                "larger max_memory_gb (None turns the check off)")
    t_half = torch.arange(2 * n_steps + 1, dtype=dtype, device=device) * (dt / 2)
    t_mid = t_half[1::2]
    pm = pm_signal(t_mid)  # (..., n_steps)
    fault = _signals(disturbances, Disturbance.fault_on, t_mid) if force_newton else None
    dv = _signals(disturbances, Disturbance.wind_deviation, t_half) if uses_wind else None
    out_of_range = _wind_out_of_range(system, dv, warn_diverged)

    def fault_at(k: int):
        return None if fault is None else fault[..., k]

    def dv_at(k: int):
        return None if dv is None else dv[..., k]

    dx, aux = rhs(x, pm[..., 0], fault_at(0), dv_at(0))
    batch = dx.shape[:-1]
    x = x.expand(*batch, x.shape[-1]).clone()
    lo, hi = system.state_bounds(x)
    # divergence: |x - x_ref| beyond the limits (δ, ω) or not finite (any state)
    x_ref = torch.zeros_like(x)
    delta, omega = system.state_index["delta"], system.state_index["omega"]
    x_ref[..., delta] = system.delta0.to(dtype)
    x_ref[..., omega] = 1.0
    limit = torch.full_like(lo, torch.finfo(dtype).max)
    limit[delta], limit[omega] = delta_limit, omega_limit
    for i, (ref, lim) in system.divergence_limits().items():
        x_ref[..., i], limit[i] = ref, lim

    def rk4_step(x, pm_k, fault_k, dv0, dv1, dv2, guess):
        k1, a1 = rhs(x, pm_k, fault_k, dv0, guess)
        k2, a2 = rhs(torch.add(x, k1, alpha=0.5 * dt), pm_k, fault_k, dv1, a1.get("sigma"))
        k3, a3 = rhs(torch.add(x, k2, alpha=0.5 * dt), pm_k, fault_k, dv1, a2.get("sigma"))
        k4, a4 = rhs(torch.add(x, k3, alpha=dt), pm_k, fault_k, dv2, a3.get("sigma"))
        x_new = torch.add(x, torch.add(k1 + k4, k2 + k3, alpha=2.0), alpha=dt / 6.0)
        x_new = x_new.clamp(lo, hi)  # the projection of ClosedLoop.project
        residual = None
        if newton:
            residual = torch.maximum(torch.maximum(a1["residual"], a2["residual"]),
                                     torch.maximum(a3["residual"], a4["residual"]))
        return x_new, a1, a4.get("sigma"), residual

    def advance(x, diverged, t_div, first, t_next, pm_k, fault_k, dv0, dv1, dv2, guess,
                tripped):
        """One eager RK4 step plus the per-element divergence flags, their first cause, the
        freezing and the farm's protection (no host sync; ``_unbound_chunk`` is the same step
        on the unbound states, for compiling)."""
        if trip is not None:
            dv0, dv1, dv2 = (trip.wind(d, tripped) for d in (dv0, dv1, dv2))
        x_new, a1, guess_new, residual = rk4_step(x, pm_k, fault_k, dv0, dv1, dv2, guess)
        dev = (x_new - x_ref).abs()
        within = dev <= limit  # NaN compares False
        ok = within.all(-1)
        if residual is not None:
            ok = ok & (residual < _NETWORK_TOL)
        bad = ~ok
        new = bad & ~diverged
        t_div = torch.where(new, t_next, t_div)
        first = torch.where(new, _first_cause(dev, limit, within), first)
        diverged = diverged | bad
        x_next = torch.where(diverged.unsqueeze(-1), x, x_new)
        if guess is not None:
            guess_new = torch.where(diverged, guess, guess_new)
        if trip is not None:
            tripped = trip.update(tripped, a1["Vm"], x[..., trip.i_slip], diverged, t_next)
        # only the traced signals leave the step
        return x_next, diverged, t_div, first, {k: a1[k] for k in _TRACES}, guess_new, tripped

    diverged = torch.zeros(batch, dtype=torch.bool, device=device)
    t_div = torch.full(batch, math.inf, dtype=dtype, device=device)
    first = torch.full(batch, -1, dtype=torch.int64, device=device)
    tripped = None if trip is None else trip.start(batch, device)
    # contiguous: a stride-0 warm start would make torch.compile specialise the first step apart
    guess = aux["sigma"].expand(batch).contiguous() if newton else None
    # steps at which the network switches get a cold start of the bus-m Newton iteration
    switching = [False] * n_steps
    if fault is not None:
        fault_cpu = fault.reshape(-1, n_steps).cpu()
        switching = [False] + (fault_cpu[:, 1:] != fault_cpu[:, :-1]).any(0).tolist()
    t_next = (torch.arange(1, n_steps + 1, dtype=dtype, device=device) * dt).unsqueeze(-1)
    records = _Records(record_every)
    chunk = _COMPILED_CHUNK if compile else 1

    compiled = None
    if compile:
        compiled = torch.compile(
            _unbound_chunk(rhs, chunk, dt, lo, hi, x_ref, limit, newton, batch, trip),
            dynamic=False, fullgraph=True)
        # the schedules step-major, so that a chunk's slice has strides that do not depend on
        # the number of steps: (..., n_steps) sliced along its last axis would carry the stride
        # n_steps, and every new t_end would fail the compiled code's stride guards (a cold
        # recompilation per horizon)
        pm_steps, fault_steps, dv_steps = (
            None if s is None else s.movedim(-1, 0).contiguous() for s in (pm, fault, dv))

        def chunk_of(steps: Tensor | None, start: int, stop: int) -> Tensor | None:
            return None if steps is None else steps[start:stop].movedim(0, -1)
    k, checked = 0, False
    while k < n_steps:
        whole = compiled is not None and k + chunk <= n_steps and not any(
            switching[k:k + chunk])
        if whole:
            # after the first call (full guards: it compiles or picks this run's graph), the
            # calls of this loop only differ in tensor values and storage offsets
            with _guards_checked_once(first=not checked):
                x, diverged, t_div, first, xs_c, auxs_c, guess_new, tripped = compiled(
                    x, diverged, t_div, first, t_next[k:k + chunk],
                    chunk_of(pm_steps, k, k + chunk), chunk_of(fault_steps, k, k + chunk),
                    chunk_of(dv_steps, 2 * k, 2 * (k + chunk) + 1), guess, tripped)
            checked = True
            records.add_chunk(k, xs_c, auxs_c)
            k += chunk
        else:  # one eager step (a switching step, or the tail of a compiled run)
            x_before = x
            x, diverged, t_div, first, a1, guess_new, tripped = advance(
                x, diverged, t_div, first, t_next[k], pm[..., k], fault_at(k), dv_at(2 * k),
                dv_at(2 * k + 1), dv_at(2 * k + 2), None if switching[k] else guess, tripped)
            records.add_step(k, x_before, a1, batch)
            k += 1
        if guess is not None:
            guess = guess_new
    # the last record, at t_end (record_every divides n_steps): its signals with the last
    # step's P_m and fault; t below has the same n_steps / record_every + 1 samples
    dv_end = dv_at(2 * n_steps)
    if trip is not None:
        dv_end = trip.wind(dv_end, tripped)
    _, a_end = rhs(x, pm[..., -1], fault_at(n_steps - 1), dv_end, guess)
    records.add_step(n_steps, x, a_end, batch)
    n_div = int(diverged.sum())
    if n_div and warn_diverged:
        labels = [*system.state_names, NETWORK_VIOLATION]
        counts = torch.bincount(first[diverged], minlength=len(labels)).tolist()
        causes = ", ".join(f"{name} {c}" for name, c in zip(labels, counts, strict=True) if c)
        logger.warning("simulate: %d of %d batch elements lost synchronism or diverged (first "
                       "violation: %s)", n_div, diverged.numel(), causes)
    if trip is not None and bool(tripped[1].any()):
        logger.info("simulate: the SCIG farm tripped in %d of %d batch elements",
                    int(tripped[1].sum()), tripped[1].numel())
    t = torch.arange(0, n_steps + 1, record_every, dtype=dtype, device=device) * dt
    xs, traces = records.stacked()
    return SimulationResult(t=t, x=xs, state_names=system.state_names, diverged=diverged,
                            t_diverged=t_div, wind_out_of_range=out_of_range,
                            first_violation=first,
                            t_farm_trip=None if trip is None else tripped[2],
                            farm_trip=None if trip is None else tripped[3], **traces)


def _first_cause(dev: Tensor, limit: Tensor, within: Tensor) -> Tensor:
    """``SimulationResult.first_violation`` of a step (...): the state furthest beyond its limit
    relative to it (NaN counts as infinitely far, ties go to the first state), or ``n_states``
    (the network) where every state is within its limit.

    ``dev`` = ``|x - x_ref|`` and ``within`` = ``dev <= limit``, each (..., n_states); ``limit``
    (n_states,).
    """
    excess = torch.where(within, torch.zeros_like(dev), dev / limit).nan_to_num(nan=math.inf)
    return torch.where(within.all(-1), dev.shape[-1], excess.argmax(-1))


class _FarmTrip:
    """:class:`SCIGTrip` as a per-element state of the time loop, carried as a tuple
    ``(counts (..., n_stages) int64, tripped (...) bool, t_trip (...), cause (...) int64)``:
    ``counts`` are the consecutive steps each stage's condition has held; a tripped farm sees
    the wind-speed change ``-v0`` (wind speed 0, below cut-in), so the farm model disconnects
    it (``y = 0``, ``P = Q = 0``, states frozen). Tensor operations only, also under
    ``torch.compile``."""

    def __init__(self, trip: SCIGTrip, system: ClosedLoop, dt: float, dtype: torch.dtype):
        device = system.wind_speed.device
        delays = [delay for _, delay in trip.undervoltage]
        self.n_uv = len(delays)
        self.v_min = torch.tensor([v for v, _ in trip.undervoltage], dtype=dtype, device=device)
        self.slip_min = None if trip.overspeed_slip is None else -trip.overspeed_slip
        if self.slip_min is not None:
            delays.append(trip.overspeed_delay)
        # a condition that held for m steps has lasted m dt: trip once m dt >= delay (m >= 1)
        self.need = torch.tensor([max(1, math.ceil(d / dt - 1e-9)) for d in delays],
                                 dtype=torch.int64, device=device)
        self.i_slip = system.state_index["wind.slip"]
        self.v_off = -system.wind_speed.to(dtype)

    def start(self, batch, device) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """The untripped state for the batch shape ``batch``."""
        return (torch.zeros(*batch, self.need.shape[0], dtype=torch.int64, device=device),
                torch.zeros(batch, dtype=torch.bool, device=device),
                torch.full(batch, math.inf, dtype=self.v_off.dtype, device=device),
                torch.zeros(batch, dtype=torch.int64, device=device))

    def wind(self, dv: Tensor, state) -> Tensor:
        """The wind-speed change the farm sees: ``dv``, or ``-v0`` where it has tripped."""
        return torch.where(state[1], self.v_off, dv)

    def update(self, state, Vm: Tensor, slip: Tensor, diverged: Tensor, t_next: Tensor):
        """The state after a step that started at bus voltage ``Vm`` and slip ``slip`` (...)."""
        counts, tripped, t_trip, cause = state
        conditions = []
        if self.n_uv:
            conditions.append(Vm.unsqueeze(-1) < self.v_min)
        if self.slip_min is not None:
            conditions.append((slip < self.slip_min).unsqueeze(-1))
        condition = torch.cat(conditions, dim=-1) if len(conditions) > 1 else conditions[0]
        counts = torch.where(condition, counts + 1, 0)
        fired = counts >= self.need
        fire = fired.any(-1) & ~tripped & ~diverged
        why = torch.where(fired[..., :self.n_uv].any(-1), 1, 2)  # undervoltage first
        return (counts, tripped | fire, torch.where(fire, t_next, t_trip),
                torch.where(fire, why, cause))


def _unbound_chunk(rhs, chunk: int, dt: float, lo: Tensor, hi: Tensor, x_ref: Tensor,
                   limit: Tensor, newton: bool, batch, trip: _FarmTrip | None = None):
    """``chunk`` RK4 steps of ``advance`` written on the unbound states, for ``torch.compile``.

    The same arithmetic as the eager step, but every state is its own tensor from the chunk's
    start to its end (:meth:`RightHandSide.rates`): without the per-stage stack and unbind of
    the state vector the compiler fuses the stages into a few loops instead of materialising
    a concatenated buffer (and its aliases) per stage.

    Returns a function ``(x, diverged, t_div, first, t_c (chunk, 1), pm_c (..., chunk),
    fault_c, dv_c (..., 2 chunk + 1), guess, tripped) -> (x, diverged, t_div, first, states
    before each step (a tuple of n_states tensors (chunk, ...)), signals {name: (chunk, ...)},
    guess, tripped)`` (``tripped``: the state of ``trip``, None without).
    """
    n = lo.shape[0]
    bounds = [(None if math.isinf(a) else a, None if math.isinf(b) else b)
              for a, b in zip(lo.tolist(), hi.tolist(), strict=True)]
    limits = limit.tolist()
    refs = x_ref.unbind(-1)

    def rk4(s, pm_k, fault_k, dv0, dv1, dv2, guess):
        def stage(base, k, h):
            return [torch.add(b, r, alpha=h) for b, r in zip(base, k, strict=True)]

        k1, a1 = rhs.rates(s, pm_k, fault_k, dv0, guess)
        k2, a2 = rhs.rates(stage(s, k1, 0.5 * dt), pm_k, fault_k, dv1, a1.get("sigma"))
        k3, a3 = rhs.rates(stage(s, k2, 0.5 * dt), pm_k, fault_k, dv1, a2.get("sigma"))
        k4, a4 = rhs.rates(stage(s, k3, dt), pm_k, fault_k, dv2, a3.get("sigma"))
        s_new = []
        for i in range(n):
            v = torch.add(s[i], torch.add(k1[i] + k4[i], k2[i] + k3[i], alpha=2.0),
                          alpha=dt / 6.0)
            low, high = bounds[i]
            s_new.append(v if low is None and high is None else v.clamp(low, high))
        residual = None
        if newton:
            residual = torch.maximum(torch.maximum(a1["residual"], a2["residual"]),
                                     torch.maximum(a3["residual"], a4["residual"]))
        return s_new, a1, a4.get("sigma"), residual

    def run(x, diverged, t_div, first, t_c, pm_c, fault_c, dv_c, guess, tripped):
        s = x.unbind(-1)
        history, signals = [], []
        for j in range(chunk):
            history.append(s)
            dvs = (None,) * 3 if dv_c is None else (dv_c[..., 2 * j], dv_c[..., 2 * j + 1],
                                                    dv_c[..., 2 * j + 2])
            if trip is not None:
                dvs = tuple(trip.wind(d, tripped) for d in dvs)
            s_new, a1, guess_new, residual = rk4(
                s, pm_c[..., j], None if fault_c is None else fault_c[..., j], *dvs, guess)
            ok, devs, withins = None, [], []
            for i in range(n):
                dev_i = (s_new[i] - refs[i]).abs()
                ok_i = dev_i <= limits[i]  # NaN compares False
                ok = ok_i if ok is None else ok & ok_i
                devs.append(dev_i)
                withins.append(ok_i)
            if residual is not None:
                ok = ok & (residual < _NETWORK_TOL)
            bad = ~ok
            new = bad & ~diverged
            t_div = torch.where(new, t_c[j], t_div)
            first = torch.where(new, _first_cause(torch.stack(devs, -1), limit,
                                                  torch.stack(withins, -1)), first)
            diverged = diverged | bad
            if trip is not None:
                tripped = trip.update(tripped, a1["Vm"], s[trip.i_slip], diverged, t_c[j])
            s = tuple(torch.where(diverged, a, b) for a, b in zip(s, s_new, strict=True))
            if guess is not None:
                guess_new = torch.where(diverged, guess, guess_new)
            guess = guess_new
            signals.append(a1)
        states = tuple(torch.stack([torch.broadcast_to(h[i], batch) for h in history])
                       for i in range(n))
        traces = {key: torch.stack([torch.broadcast_to(a[key], batch) for a in signals])
                  for key in _TRACES}
        return torch.stack(s, dim=-1), diverged, t_div, first, states, traces, guess, tripped

    return run


def _guards_checked_once(first: bool):
    """No context for the first call of a compiled chunk in a run; for the later ones,
    ``torch.compiler.set_stance(skip_guard_eval_unsafe=True)`` (only the guards that tell the
    cached graphs apart run). Safe here because the first call ran every guard and the later
    calls pass the same closure and tensors of the same shapes, strides and dtypes; skipped
    where the caller has set a stance of its own."""
    stance = getattr(torch._dynamo.eval_frame, "_stance", None)
    if first or stance is None or stance.stance != "default" or stance.skip_guard_eval_unsafe:
        return contextlib.nullcontext()
    return torch.compiler.set_stance("default", skip_guard_eval_unsafe=True)


class _Records:
    """The states and signals kept on the record grid (every ``record_every``-th step), from
    single steps (the state vector) and from compiled chunks of steps (the states one by one)
    alike; assembled once at the end, so that a chunk costs no stack of its own."""

    def __init__(self, record_every: int) -> None:
        self.every = record_every
        # each a state vector block (m, ..., n_states) or a tuple of n_states blocks (m, ...)
        self.xs: list[Tensor | tuple[Tensor, ...]] = []
        self.aux: dict[str, list[Tensor]] = {key: [] for key in _TRACES}  # each (m, ...)

    def add_step(self, k: int, x: Tensor, aux: Mapping[str, Tensor], batch) -> None:
        """The state before step ``k`` and the signals of its first stage (if ``k`` is on the
        record grid)."""
        if k % self.every == 0:
            self.xs.append(x.unsqueeze(0))
            for key in _TRACES:
                self.aux[key].append(torch.broadcast_to(aux[key], batch).unsqueeze(0))

    def add_chunk(self, k0: int, states: tuple[Tensor, ...], aux: Mapping[str, Tensor]) -> None:
        """Steps ``k0, k0 + 1, ...`` stacked on the leading axis of each state and signal."""
        start = -k0 % self.every
        if start < states[0].shape[0]:
            self.xs.append(tuple(v[start::self.every] for v in states))
            for key in _TRACES:
                self.aux[key].append(aux[key][start::self.every])

    def stacked(self) -> tuple[Tensor, dict[str, Tensor]]:
        """``x`` (..., n_rec, n_states) and the signals (..., n_rec)."""
        if all(isinstance(block, Tensor) for block in self.xs):
            xs = torch.cat(self.xs)
        else:  # state by state: one cat per state over the blocks, then one stack
            n = next(len(b) for b in self.xs if isinstance(b, tuple))
            columns = [b.unbind(-1) if isinstance(b, Tensor) else b for b in self.xs]
            xs = torch.stack([torch.cat([c[i] for c in columns]) for i in range(n)], dim=-1)
        return xs.movedim(0, -2), {key: torch.cat(parts).movedim(0, -1)
                                   for key, parts in self.aux.items()}


def _wind_out_of_range(system: ClosedLoop, dv: Tensor | None, warn: bool) -> Tensor | None:
    """Per-element flag (...) of a wind speed that leaves the farm's range during the run."""
    farm = system.case.wind
    if farm is None:
        return None
    v = system.wind_speed.unsqueeze(-1) if dv is None else system.wind_speed.unsqueeze(-1) + dv
    flag = ((v < farm.v_cut_in) | (v > farm.v_cut_out)).any(-1)
    if warn and bool(flag.any()):
        logger.warning("simulate: the wind speed leaves [v_cut_in, v_cut_out] = [%g, %g] m/s "
                       "for %d of %d batch elements; the farm is off there "
                       "(SimulationResult.wind_out_of_range)", farm.v_cut_in, farm.v_cut_out,
                       int(flag.sum()), flag.numel())
    return flag
