"""Time-domain simulation of a multi-machine system: events and a batched fixed-step RK4.

Events (docs/network.md section 5) act at instants on the integration grid:

* :class:`BusFault` — a shunt ``r + j x`` at a bus from ``t_on`` to ``t_off`` (a three-phase
  fault; ``x`` small: bolted);
* :class:`BranchTrip` — a line or transformer taken out of (or put back into) service;
* :class:`LoadStep` — a load's ``P`` and ``Q`` scaled (every ZIP share alike);
* :class:`TorqueStep` — a change of a machine's mechanical torque [pu, machine base];
* :class:`VoltageReferenceStep` — a change of a machine's exciter voltage reference [pu];
* :class:`WindChange` — a farm's wind-speed deviation over time: a step, a ``(1 - cos)`` gust
  or a piecewise-linear series (the SMIB study's wind disturbances).

Between events the network is fixed; every RK4 stage solves the network equations with
:attr:`GridModel.step_iterations` Newton iterations from the last solution, and at each event the
network is re-solved to convergence (voltages jump there). Everything is batched over the
operating points and differentiable.
"""

from __future__ import annotations

import logging
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import torch
from torch import Tensor

from .grid import GridModel, GridOperatingPoint
from .params import _boolean, real_in_range
from .system import _name

__all__ = ["BusFault", "BranchTrip", "LoadStep", "TorqueStep", "VoltageReferenceStep",
           "WindChange", "TransientResult", "simulate_system"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class BusFault:
    """A shunt ``r + j x`` [pu, system base] at ``bus`` from ``t_on`` to ``t_off`` [s]."""

    bus: str
    t_on: float
    t_off: float
    r: float = 0.0
    x: float = 1e-4

    def __post_init__(self) -> None:
        _name(self.bus, "BusFault.bus")
        real_in_range(self.t_on, "BusFault.t_on", 0.0)
        real_in_range(self.t_off, "BusFault.t_off", self.t_on, low_open=True)
        real_in_range(self.r, "BusFault.r", 0.0)
        real_in_range(self.x, "BusFault.x", 0.0)
        if self.r == 0.0 and self.x == 0.0:
            raise ValueError("BusFault: r + j x must not be zero (give x=1e-4 for a bolted fault)")


@dataclass(frozen=True)
class BranchTrip:
    """Branch ``branch`` switched to ``in_service`` at ``t`` [s] (False: tripped)."""

    branch: str
    t: float
    in_service: bool = False

    def __post_init__(self) -> None:
        _name(self.branch, "BranchTrip.branch")
        real_in_range(self.t, "BranchTrip.t", 0.0)
        _boolean(self.in_service, "BranchTrip.in_service")


@dataclass(frozen=True)
class LoadStep:
    """Load ``load`` scaled by ``scale`` (its P and Q, every share) from ``t`` [s] on."""

    load: str
    t: float
    scale: float

    def __post_init__(self) -> None:
        _name(self.load, "LoadStep.load")
        real_in_range(self.t, "LoadStep.t", 0.0)
        real_in_range(self.scale, "LoadStep.scale", 0.0)


@dataclass(frozen=True)
class _GeneratorStep:
    """A step of ``delta`` at ``t`` [s] in one of ``generator``'s inputs (validated, the
    messages naming the event's class)."""

    generator: str
    t: float
    delta: float

    def __post_init__(self) -> None:
        kind = type(self).__name__
        _name(self.generator, f"{kind}.generator")
        real_in_range(self.t, f"{kind}.t", 0.0)
        real_in_range(self.delta, f"{kind}.delta")


@dataclass(frozen=True)
class TorqueStep(_GeneratorStep):
    """Mechanical torque of ``generator`` changed by ``delta`` [pu, machine base] at ``t``."""


@dataclass(frozen=True)
class VoltageReferenceStep(_GeneratorStep):
    """The voltage reference of ``generator``'s exciter changed by ``delta`` [pu] at ``t`` [s].

    It enters where a PSS's output does: added to the exciter's voltage error ``V_ref - V_t``
    (:meth:`GridModel.rates`' ``u_exc``), so the generator must have an exciter.
    """


@dataclass(frozen=True, eq=False)
class WindChange:
    """The wind-speed deviation of farm ``farm`` [m/s] as a function of time.

    Build it with :meth:`step`, :meth:`gust` or :meth:`series`; deviations add up where a farm
    has several. The farm's wind-dependent factors are evaluated at every RK4 stage's time, as
    the SMIB simulator does.
    """

    farm: str
    kind: str
    t0: float = 0.0
    amplitude: float = 0.0
    duration: float = 1.0
    times: tuple[float, ...] = ()
    values: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        _name(self.farm, "WindChange.farm")

    @classmethod
    def step(cls, farm: str, t: float, dv: float) -> WindChange:
        """A step of ``dv`` [m/s] at ``t`` [s] (``t`` on the integration grid)."""
        return cls(farm, "step", real_in_range(t, "WindChange.step t", 0.0),
                   real_in_range(dv, "WindChange.step dv"))

    @classmethod
    def gust(cls, farm: str, t0: float, amplitude: float, duration: float) -> WindChange:
        """``amplitude/2 (1 - cos(2π (t - t0)/duration))`` for ``t0 <= t <= t0 + duration``."""
        return cls(farm, "gust", real_in_range(t0, "WindChange.gust t0", 0.0),
                   real_in_range(amplitude, "WindChange.gust amplitude"),
                   real_in_range(duration, "WindChange.gust duration", 0.0, low_open=True))

    @classmethod
    def series(cls, farm: str, times, values) -> WindChange:
        """The linear interpolation of ``(times, values)`` (copied now, so a later change of
        the arrays does not change the run), 0 before the first time, the last value after."""
        t = [real_in_range(v, "WindChange.series times", 0.0) for v in times]
        d = [real_in_range(v, "WindChange.series values") for v in values]
        if len(t) < 2 or len(t) != len(d) or any(b <= a for a, b in zip(t, t[1:], strict=False)):
            raise ValueError("WindChange.series needs two or more strictly increasing times, "
                             "one value each")
        if d[0] != 0.0:
            raise ValueError(f"WindChange.series must start at a deviation of 0 (the run starts "
                             f"at the equilibrium), got {d[0]!r} at t = {t[0]!r} s")
        return cls(farm, "series", times=tuple(t), values=tuple(d))

    def at(self, t: float) -> float:
        """The deviation [m/s] at time ``t`` [s]."""
        if self.kind == "step":
            return self.amplitude if t >= self.t0 else 0.0
        if self.kind == "gust":
            x = min(max((t - self.t0) / self.duration, 0.0), 1.0)
            return 0.5 * self.amplitude * (1.0 - math.cos(2.0 * math.pi * x))
        if t <= self.times[0]:
            return 0.0
        if t >= self.times[-1]:
            return self.values[-1]
        k = next(i for i, tk in enumerate(self.times) if tk > t)
        t0, t1, v0, v1 = self.times[k - 1], self.times[k], self.values[k - 1], self.values[k]
        return v0 + (v1 - v0) * (t - t0) / (t1 - t0)


Event = BusFault | BranchTrip | LoadStep | TorqueStep | VoltageReferenceStep | WindChange


@dataclass(frozen=True, eq=False)
class TransientResult:
    """A simulated trajectory; ``t`` (n_t,), tensors (..., n_t, ...).

    Attributes
    ----------
    t : Tensor, shape (n_t,)
    x : Tensor, shape (..., n_t, n_states)
    v : Tensor, shape (..., n_t, n_bus, 2)
        Bus voltages (real, imaginary) [pu].
    Pe : Tensor, shape (..., n_t, n_gen)
        Electrical power of each machine [pu, machine base].
    state_names, generator_names, bus_names : tuple of str
    reference : str or None
        The reference machine of the model (its angle is no state: constant ``delta_ref``).
    delta_ref : Tensor, shape (...)
        The reference machine's angle [rad].
    diverged : Tensor, bool, shape (...)
        True where the states left the finite range, a speed deviated by more than
        ``speed_limit``, or the network had no solution after an event (a voltage collapse);
        those elements are frozen at their last state before it from then on.
    """

    t: Tensor
    x: Tensor
    v: Tensor
    Pe: Tensor
    state_names: tuple[str, ...]
    generator_names: tuple[str, ...]
    bus_names: tuple[str, ...]
    reference: str | None
    delta_ref: Tensor
    diverged: Tensor

    def __getitem__(self, name: str) -> Tensor:
        """The trajectory of state ``name``, shape (..., n_t) (the reference machine's angle
        too: constant)."""
        if name == f"{self.reference}.delta":
            return self.delta_ref[..., None].expand(self.x.shape[:-1])
        try:
            return self.x[..., self.state_names.index(name)]
        except ValueError:
            raise KeyError(f"no state {name!r}") from None

    def angles_deg(self, reference: str | None = None) -> Tensor:
        """Rotor angles [deg] (..., n_t, n_gen), relative to ``reference``'s when given (in
        the model's frame: the reference machine's own angle is constant)."""
        delta = torch.rad2deg(torch.stack([self[f"{g}.delta"] for g in self.generator_names],
                                          -1))
        if reference is not None:
            delta = delta - delta[..., [self.generator_names.index(reference)]]
        return delta

    def voltage(self, bus: str) -> Tensor:
        """Voltage magnitude at ``bus`` (..., n_t)."""
        return torch.linalg.vector_norm(self.v[..., self.bus_names.index(bus), :], dim=-1)


def _on_grid(t: float, dt: float, what: str) -> int:
    k = round(t / dt)
    if abs(k * dt - t) > 1e-9 * max(1.0, abs(t)):
        raise ValueError(f"{what} = {t!r} s is not on the integration grid (a multiple of "
                         f"dt = {dt!r} s)")
    return k


def _check_start(x0: Tensor, op: GridOperatingPoint) -> None:
    """``ValueError`` / ``TypeError`` naming ``x0`` unless it is a finite tensor (...,
    n_states) of the operating point's dtype and device whose batch shape is the operating
    point's (or broadcasts to it)."""
    n = op.x0.shape[-1]
    if not isinstance(x0, Tensor) or x0.shape[-1:] != (n,):
        raise ValueError(f"x0 must be a tensor (..., {n}), got "
                         f"{getattr(x0, 'shape', type(x0).__name__)}")
    if x0.dtype != op.x0.dtype or x0.device != op.x0.device:
        raise TypeError(f"x0 must be a {op.x0.dtype} tensor on {op.x0.device} (the operating "
                        f"point's), got {x0.dtype} on {x0.device}")
    if not bool(torch.isfinite(x0.detach()).all()):
        raise ValueError("x0 must be finite (no NaN or inf)")
    try:
        batch = torch.broadcast_shapes(x0.shape[:-1], op.x0.shape[:-1])
    except RuntimeError:
        batch = None
    if batch != x0.shape[:-1]:
        raise ValueError(f"x0's batch shape {tuple(x0.shape[:-1])} must be the operating "
                         f"point's {tuple(op.x0.shape[:-1])} or one it broadcasts to")


def simulate_system(op: GridOperatingPoint, events: Sequence[Event] = (), *, t_end: float = 10.0,
                    dt: float = 0.001, record_every: int = 1, speed_limit: float = 0.2,
                    x0: Tensor | None = None, compile: bool = False) -> TransientResult:
    """Integrate the system from its equilibrium through ``events`` (batched RK4).

    Parameters
    ----------
    op : GridOperatingPoint
        The equilibrium (any batch shape) the run starts from.
    events : sequence of BusFault, BranchTrip, LoadStep, TorqueStep, VoltageReferenceStep,
        WindChange
        Their instants must lie on the grid ``k dt`` (a wind step's too).
    t_end, dt : float
        Horizon and step [s].
    record_every : int
        Record every ``record_every``-th step (and the start).
    speed_limit : float
        A speed deviation beyond it [pu] flags the element as diverged.
    x0 : Tensor, shape (..., n_states), optional
        Start here instead of at the equilibrium (the network is solved for it first).
    compile : bool
        Run the RK4 step through ``torch.compile`` (one graph for the run's model, operating
        point, step and set of ``BusFault`` buses, which with the model's own active buses
        are the ones its network solve keeps, the others eliminated before the run; the
        network's state between events, trips included, and the wind deviations are its
        inputs). The first call compiles (cold cache, CPU on this project's 2-core machine:
        about 15 s for the study SMIB, 45 s with its farm, 47 s for the two-area system);
        the step is then 3.5 times as fast as eager on the SMIB and 2.7 times on the two-area
        system (docs/benchmarks_sim.md). Same results to rounding (the network is solved by
        block elimination inside the compiled step, by LAPACK eagerly).

    Returns
    -------
    TransientResult

    Raises
    ------
    ValueError
        Non-positive ``t_end``/``dt``/``speed_limit``, an event off the grid or after
        ``t_end``, a device or bus name the system does not have, an ``x0`` that is not finite
        or whose batch shape is not the operating point's (or one it broadcasts to).
    TypeError
        ``op`` not an operating point, ``events`` not a sequence of events, ``compile`` not a
        bool, an ``x0`` of another dtype or device than the operating point's.

    Warns
    -----
    RuntimeWarning
        When ``dt`` exceeds 2.5 times the fastest device time constant
        (:meth:`GridModel.fastest_time_constant`), where the explicit step likely goes unstable.
    """
    if not isinstance(op, GridOperatingPoint):
        raise TypeError(f"op must be a GridOperatingPoint, got {type(op).__name__}")
    model = op.model
    dt = real_in_range(dt, "dt", 0.0, None, low_open=True)
    t_end = real_in_range(t_end, "t_end", dt)
    n_steps = _on_grid(t_end, dt, "t_end")
    if isinstance(record_every, bool) or not isinstance(record_every, int) or record_every < 1:
        raise ValueError(f"record_every must be a positive int, got {record_every!r}")
    speed_limit = real_in_range(speed_limit, "speed_limit", 0.0, None, low_open=True)
    _boolean(compile, "compile")
    if isinstance(events, (str, bytes)) or not isinstance(events, Sequence):
        raise TypeError(f"events must be a sequence of BusFault, BranchTrip, LoadStep, "
                        f"TorqueStep, VoltageReferenceStep or WindChange, got "
                        f"{type(events).__name__}")
    if x0 is not None:
        _check_start(x0, op)
    schedule = _schedule(model, events, dt, n_steps)
    model.prepare_loops()  # the controllers' parameters as they are now
    tau, where = model.fastest_time_constant()
    if dt > 2.5 * tau:
        warnings.warn(f"simulate_system: dt = {dt:g} s is more than 2.5 times the fastest time "
                      f"constant ({where} = {tau:g} s); the explicit RK4 step is then likely "
                      "unstable (it is stable for dt < 2.78 T on a mode -1/T)", RuntimeWarning,
                      stacklevel=2)
    x = op.x0 if x0 is None else x0
    # the run's batch: the states' broadcast with the loops' controller parameters (a GA's
    # population against the operating points), as the state equations give it
    with torch.no_grad():
        dx, _ = model.rates(x.detach(), op, v_guess=op.V0, iterations=1)
    batch = torch.broadcast_shapes(x.shape[:-1], dx.shape[:-1])
    x = x.expand(*batch, x.shape[-1]).clone()
    v = op.V0.expand(*batch, *op.V0.shape[-2:]).clone()
    diverged = torch.zeros(batch, dtype=torch.bool, device=x.device)
    omega = model.indices([f"{g}.omega" for g in model.generator_names])
    records: list[tuple[Tensor, Tensor, Tensor]] = []
    times: list[float] = []
    setting = _Setting(model, op)
    kwargs = setting.kwargs(compile)
    # a compiled step's network: the buses its fault input can be non-zero at made active,
    # the others eliminated (built here, and after every trip, not inside the graph)
    fault_buses = tuple(sorted({e.bus for e in events if isinstance(e, BusFault)},
                               key=model.system.bus_index))
    if compile:
        model.prepare_compiled_step(kwargs["status"], fault_buses)
    winds = [e for e in events if isinstance(e, WindChange)]
    farm_names = [f.name for f in model.system.farms]

    def wind_at(t: float) -> Tensor | None:
        if not winds:
            return None
        dv = [0.0] * len(farm_names)
        for w in winds:
            dv[farm_names.index(w.farm)] += w.at(t)
        return torch.tensor(dv, dtype=op.x0.dtype, device=op.x0.device)

    for k in range(n_steps + 1):
        changed = k == 0 and x0 is not None
        for event in schedule.get(k, ()):
            setting.apply(event)
            changed = True
        if changed:
            kwargs = setting.kwargs(compile)
            if compile:
                model.prepare_compiled_step(kwargs["status"], fault_buses)
            _, aux0 = model.rates(x, op, v_guess=v, iterations=None, wind_dv=wind_at(k * dt),
                                  network_failure="flag", **kwargs)
            v = aux0["v"].detach() if not x.requires_grad else aux0["v"]
            lost = ~aux0["network_converged"].expand(batch) & ~diverged
            if bool(lost.any()):
                logger.warning("simulate_system: the network of %d element(s) has no solution "
                               "at t = %.4f s (a voltage collapse); they are flagged diverged",
                               int(lost.sum()), k * dt)
                diverged = diverged | lost
        record = k % record_every == 0 or k == n_steps
        if k == n_steps:
            _, aux = model.rates(x, op, v_guess=v, iterations=model.step_iterations,
                                 wind_dv=wind_at(k * dt), **kwargs)
            records.append((x, aux["v"], aux["Pe"]))
            times.append(k * dt)
            break
        x_last, v_last = x, v
        dvs = (wind_at(k * dt), wind_at((k + 0.5) * dt), wind_at((k + 1) * dt))
        if compile:
            x, v, (v_k, Pe_k) = _compiled_step(model, op, dt, fault_buses)(
                x, v, kwargs["status"], kwargs["fault"], kwargs["load_scale"],
                kwargs["torque_offset"], kwargs["u_exc"], *dvs)
        else:
            x, v, (v_k, Pe_k) = _rk4(model, op, x, v, dt, kwargs, dvs)
        if record:  # the first stage's network and powers are those at the step's start
            records.append((x_last, v_k, Pe_k))
            times.append(k * dt)
        bad = ~torch.isfinite(x).all(-1) | ((x[..., omega] - 1.0).abs() > speed_limit).any(-1)
        new = bad & ~diverged
        if bool(new.any()):
            logger.warning("simulate_system: %d element(s) diverged at t = %.4f s",
                           int(new.sum()), (k + 1) * dt)
            diverged = diverged | bad
        if bool(diverged.any()):
            # a diverged element is frozen at its last finite state (the others go on)
            x = torch.where(diverged[..., None], x_last, x)
            v = torch.where(diverged[..., None, None], v_last, v)
    xs, vs, pes = zip(*records, strict=True)
    return TransientResult(torch.tensor(times, dtype=x.dtype, device=x.device),
                           torch.stack(xs, -2), torch.stack(vs, -3), torch.stack(pes, -2),
                           model.state_names, model.generator_names, model.system.bus_names,
                           model.reference, op.delta_ref.expand(batch), diverged)


def _compiled_step(model: GridModel, op: GridOperatingPoint, dt: float,
                   fault_buses: tuple[str, ...]):
    """The RK4 step of ``model`` at ``op`` through ``torch.compile`` (cached on the model, one
    per operating point, step and set of buses that can be faulted: the reduced network the
    graph solves, :meth:`GridModel.prepare_compiled_step`)."""
    cache = model.__dict__.setdefault("_compiled_steps", {})
    key = (id(op), dt, fault_buses)
    if key not in cache:
        def step(x, v, status, fault, load_scale, torque_offset, u_exc, d0, d1, d2):
            kwargs = {"status": status, "fault": fault, "load_scale": load_scale,
                      "torque_offset": torque_offset, "u_exc": u_exc}
            return _rk4(model, op, x, v, dt, kwargs, (d0, d1, d2))

        cache.clear()  # one run's graph at a time: an old operating point's is not reused
        cache[key] = torch.compile(step, dynamic=False)
    return cache[key]


def _rk4(model: GridModel, op, x, v, dt, kwargs, dvs):
    """One RK4 step, projected onto :meth:`GridModel.state_bounds`: the new state, the new
    network solution and the first stage's ``(bus voltages, electrical powers)`` (those at the
    step's start, which the simulator records)."""
    it = model.step_iterations
    d0, d1, d2 = dvs
    k1, a1 = model.rates(x, op, v_guess=v, iterations=it, wind_dv=d0, **kwargs)
    k2, a2 = model.rates(x + 0.5 * dt * k1, op, v_guess=a1["v"], iterations=it, wind_dv=d1,
                         **kwargs)
    k3, a3 = model.rates(x + 0.5 * dt * k2, op, v_guess=a2["v"], iterations=it, wind_dv=d1,
                         **kwargs)
    k4, a4 = model.rates(x + dt * k3, op, v_guess=a3["v"], iterations=it, wind_dv=d2, **kwargs)
    lo, hi = model.bounds
    x_new = x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return torch.minimum(torch.maximum(x_new, lo), hi), a4["v"], (a1["v"], a1["Pe"])


def _schedule(model: GridModel, events, dt: float, n_steps: int) -> dict[int, list]:
    """Events by the step index at which they act (validated against the system)."""
    system = model.system
    out: dict[int, list] = {}
    for event in events:
        if isinstance(event, BusFault):
            system.bus_index(event.bus)
            k_on = _on_grid(event.t_on, dt, "BusFault.t_on")
            k_off = _on_grid(event.t_off, dt, "BusFault.t_off")
            out.setdefault(k_on, []).append(("fault_on", event))
            out.setdefault(k_off, []).append(("fault_off", event))
            ks = (k_on, k_off)
        elif isinstance(event, BranchTrip):
            system.branch(event.branch)
            ks = (_on_grid(event.t, dt, "BranchTrip.t"),)
            out.setdefault(ks[0], []).append(("trip", event))
        elif isinstance(event, LoadStep):
            if event.load not in {ld.name for ld in system.loads}:
                raise KeyError(f"system {system.name!r} has no load {event.load!r}")
            ks = (_on_grid(event.t, dt, "LoadStep.t"),)
            out.setdefault(ks[0], []).append(("load", event))
        elif isinstance(event, TorqueStep):
            system.generator(event.generator)
            ks = (_on_grid(event.t, dt, "TorqueStep.t"),)
            out.setdefault(ks[0], []).append(("torque", event))
        elif isinstance(event, VoltageReferenceStep):
            system.generator(event.generator)
            if event.generator not in model.exciter_names:
                raise ValueError(f"VoltageReferenceStep: generator {event.generator!r} of "
                                 f"system {system.name!r} has no exciter")
            ks = (_on_grid(event.t, dt, "VoltageReferenceStep.t"),)
            out.setdefault(ks[0], []).append(("vref", event))
        elif isinstance(event, WindChange):
            if event.farm not in {f.name for f in system.farms}:
                raise KeyError(f"system {system.name!r} has no farm {event.farm!r}")
            ks = (_on_grid(event.t0, dt, "WindChange.step t") if event.kind == "step" else 0,)
        else:
            raise TypeError(f"events must be BusFault, BranchTrip, LoadStep, TorqueStep, "
                            f"VoltageReferenceStep or WindChange, got {event!r}")
        if max(ks) > n_steps:
            raise ValueError(f"{event!r} acts after t_end")
    return out


class _Setting:
    """The network and inputs in force: branch status, fault shunts, load scales, torques,
    the exciters' reference changes."""

    def __init__(self, model: GridModel, op: GridOperatingPoint) -> None:
        self.model, self.op = model, op
        self.status = model.br_status.clone()
        # the fault shunts as (g, b) per bus: real, so a compiled step has no complex input
        self.fault = torch.zeros(model.n_bus, 2, dtype=model.dtype, device=model.device)
        self.load_scale = torch.ones(len(model.system.loads), dtype=model.dtype,
                                     device=model.device)
        self.torque = torch.zeros(model.n_gen, dtype=model.dtype, device=model.device)
        self.vref = torch.zeros(len(model.exciter_names), dtype=model.dtype,
                                device=model.device)
        self.load_names = [ld.name for ld in model.system.loads]
        self.faults = 0  # bus faults on
        self.load_stepped = self.torque_stepped = self.vref_stepped = False

    def apply(self, item) -> None:
        kind, event = item
        model = self.model
        if kind in ("fault_on", "fault_off"):
            i = model.system.bus_index(event.bus)
            y = 1.0 / complex(event.r, event.x)
            sign = 1.0 if kind == "fault_on" else -1.0
            self.fault = self.fault.clone()
            self.fault[i, 0] += sign * y.real
            self.fault[i, 1] += sign * y.imag
            self.faults += 1 if kind == "fault_on" else -1
        elif kind == "trip":
            self.status = self.status.clone()
            self.status[model.branch_names.index(event.branch)] = float(event.in_service)
        elif kind == "load":
            self.load_scale = self.load_scale.clone()
            self.load_scale[self.load_names.index(event.load)] = event.scale
            self.load_stepped = True
        elif kind == "vref":
            self.vref = self.vref.clone()
            self.vref[model.exciter_names.index(event.generator)] += event.delta
            self.vref_stepped = True
        else:
            self.torque = self.torque.clone()
            self.torque[model.generator_names.index(event.generator)] += event.delta
            self.torque_stepped = True

    def kwargs(self, tensors: bool = False) -> dict:
        """The inputs of :meth:`GridModel.rates`; with ``tensors`` False those at their
        defaults (no fault, unit load scales, no torque or reference change) as None, which
        the rates then skip (a compiled step takes tensors throughout: one graph for the whole
        run)."""
        if tensors:
            return {"status": self.status, "fault": self.fault, "load_scale": self.load_scale,
                    "torque_offset": self.torque, "u_exc": self.vref}
        return {"status": self.status, "fault": self.fault if self.faults else None,
                "load_scale": self.load_scale if self.load_stepped else None,
                "torque_offset": self.torque if self.torque_stepped else None,
                "u_exc": self.vref if self.vref_stepped else None}
