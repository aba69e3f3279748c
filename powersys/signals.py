"""Named measurements, measurement delays and the loops that connect controllers to a system.

A :class:`Loop` connects a controller of :mod:`powersys.controllers` (any object with the
controller protocol: ``n_states``, ``state_names``, ``prepare()``, ``linear_block()``) from a
measured *signal* to a *port* of the system (docs/network.md section 5):

* signals — :class:`Speed` (a machine's speed deviation), :class:`SpeedDifference` (the speed
  of one machine minus another's: a remote, wide-area signal), :class:`LinePower` (a branch's
  active power), :class:`LineCurrent` (its current magnitude), :class:`AngleDifference` (the
  voltage-angle difference of two buses); each as its deviation from the equilibrium, and each
  optionally delayed by ``delay`` seconds through a second-order Padé approximant;
* ports — ``"<generator>.exciter"`` (the controller's output adds to that machine's exciter
  input, the place of a PSS) and ``"<TCSC>"`` (the control input of a TCSC device).

The controllers see the signal as ``Signals(domega=value, domega_dot=rate)`` (the SMIB's
measurement pair, :class:`powersys.plant.Signals`). The rate is exact for speed signals (it is
the machines' own dω/dt). A network signal has no rate without differentiating the network, so a
controller that reads the rate (an ANFIS controller, a linear feedback with a rate gain) cannot be
connected to one: :class:`powersys.grid.GridModel` refuses it.

A delay is the (2, 2) Padé approximant ``e^{-s τ} ≈ (1 - s τ/2 + (s τ)²/12) / (1 + s τ/2 +
(s τ)²/12)`` (what ``control.pade(τ, 2)`` gives): an all-pass (gain exactly 1) whose phase lag
``2 atan((ω τ/2) / (1 - (ω τ)²/12))`` is within 0.035 rad of the true ``ω τ`` up to
``ω τ = 2`` (0.55 Hz at 200 ms: ``ω τ`` = 0.69). Its states start at the equilibrium (zero
deviation).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

import torch
from torch import Tensor

from .params import real_in_range

__all__ = ["Signal", "Speed", "SpeedDifference", "LinePower", "LineCurrent", "AngleDifference",
           "Loop", "pade_rates", "reads_rate"]


@dataclass(frozen=True)
class Signal:
    """Base of the measured signals: a name and an optional measurement delay [s]."""

    has_rate: ClassVar[bool] = False
    delay: float = field(default=0.0, kw_only=True)

    def __post_init__(self) -> None:
        real_in_range(self.delay, f"{type(self).__name__}.delay", 0.0)

    @property
    def label(self) -> str:
        """A short text for state names and tables."""
        raise NotImplementedError

    def evaluate(self, meas: Any) -> tuple[Tensor, Tensor | None]:
        """``(value, rate)`` (each (...)) from the model's measurements (rate None if unknown)."""
        raise NotImplementedError


@dataclass(frozen=True)
class Speed(Signal):
    """The speed deviation ``ω - 1`` of ``generator`` [pu]."""

    generator: str
    has_rate: ClassVar[bool] = True

    @property
    def label(self) -> str:
        return f"{self.generator}.omega"

    def evaluate(self, meas):
        k = meas.generator(self.generator)
        return meas.omega[..., k] - 1.0, meas.omega_dot[..., k]


@dataclass(frozen=True)
class SpeedDifference(Signal):
    """``ω_a - ω_b`` of two generators [pu] (e.g. one machine of each area: a wide-area
    signal, usually with a communication ``delay``)."""

    a: str
    b: str
    has_rate: ClassVar[bool] = True

    @property
    def label(self) -> str:
        return f"{self.a}.omega-{self.b}.omega"

    def evaluate(self, meas):
        i, j = meas.generator(self.a), meas.generator(self.b)
        return (meas.omega[..., i] - meas.omega[..., j],
                meas.omega_dot[..., i] - meas.omega_dot[..., j])


@dataclass(frozen=True)
class _BranchSignal(Signal):
    """A quantity of ``branch`` at its ``end`` (``"from"`` or ``"to"``)."""

    branch: str
    end: str = "from"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.end not in ("from", "to"):
            raise ValueError(f"{type(self).__name__}.end must be 'from' or 'to', got "
                             f"{self.end!r}")


@dataclass(frozen=True)
class LinePower(_BranchSignal):
    """The active power entering ``branch`` at its ``end`` (``"from"`` or ``"to"``) [pu]."""

    @property
    def label(self) -> str:
        return f"{self.branch}.P_{self.end}"

    def evaluate(self, meas):
        V, current = meas.branch_end(self.branch, self.end)
        return V[..., 0] * current[..., 0] + V[..., 1] * current[..., 1], None


@dataclass(frozen=True)
class LineCurrent(_BranchSignal):
    """The current magnitude entering ``branch`` at its ``end`` [pu]."""

    @property
    def label(self) -> str:
        return f"{self.branch}.I_{self.end}"

    def evaluate(self, meas):
        _, current = meas.branch_end(self.branch, self.end)
        return torch.linalg.vector_norm(current, dim=-1), None


@dataclass(frozen=True)
class AngleDifference(Signal):
    """The voltage-angle difference ``θ_a - θ_b`` of two buses [rad]."""

    a: str
    b: str

    @property
    def label(self) -> str:
        return f"{self.a}.theta-{self.b}.theta"

    def evaluate(self, meas):
        va, vb = meas.bus_voltage(self.a), meas.bus_voltage(self.b)
        # angle of va conj(vb), continuous through ±π of either bus
        re = va[..., 0] * vb[..., 0] + va[..., 1] * vb[..., 1]
        im = va[..., 1] * vb[..., 0] - va[..., 0] * vb[..., 1]
        return torch.atan2(im, re), None


@dataclass(frozen=True, eq=False)
class Loop:
    """A controller from a signal to a port.

    Parameters
    ----------
    controller : controller
        Any object with the controller protocol of :mod:`powersys.controllers` (its parameters
        may carry a batch shape: the GA's individuals).
    signal : Signal
    port : str
        ``"<generator>.exciter"`` or the name of a TCSC device.
    name : str, optional
        Prefix of the loop's states (default: ``"<port>.ctrl"``).
    """

    controller: Any
    signal: Signal
    port: str
    name: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.signal, Signal):
            raise TypeError(f"Loop.signal must be a powersys.signals.Signal, got "
                            f"{self.signal!r}")
        if not isinstance(self.port, str) or not self.port:
            raise TypeError(f"Loop.port must be a non-empty str, got {self.port!r}")
        for member in ("n_states", "state_names", "linear_block"):
            if not hasattr(self.controller, member):
                raise TypeError(f"Loop.controller must follow the controller protocol (it has "
                                f"no {member!r}), got {type(self.controller).__name__}")
        if not self.name:
            object.__setattr__(self, "name", f"{self.port}.ctrl")

    @property
    def n_delay(self) -> int:
        """States of the measurement delay (2 for a Padé approximant, 0 without delay)."""
        return 2 if self.signal.delay > 0 else 0

    @property
    def state_names(self) -> tuple[str, ...]:
        """The loop's states: the delay's, then the controller's."""
        delay = ("delay1", "delay2")[:self.n_delay]
        return tuple(f"{self.name}.{s}" for s in (*delay, *self.controller.state_names))

    def reads_rate(self) -> bool:
        """Whether the controller uses the rate of its signal (:func:`reads_rate`)."""
        return reads_rate(self.controller)


def reads_rate(controller: Any) -> bool:
    """Whether ``controller`` reads ``Signals.domega_dot``: a sum of controllers (``parts``) if
    any part does; a lead-lag on ``signal="domega_dot"``; a controller with a rate input
    (ANFIS, linear feedback) when it takes the exact derivative (``rate_time_constant=None``)
    rather than filtering the signal itself; any other controller when its linear block has a
    non-zero rate column."""
    parts = getattr(controller, "parts", None)
    if parts is not None:
        return any(reads_rate(c) for c in parts)
    if getattr(controller, "signal", "domega") == "domega_dot":
        return True
    if hasattr(controller, "_rate_time_constant"):  # ANFISController, LinearFeedback
        return controller._rate_time_constant is None
    _, Bc, _, Dc = controller.linear_block(torch.float64)
    return bool((Bc[..., 1] != 0).any()) or bool((Dc[..., 1] != 0).any())


def pade_rates(z1: Tensor, z2: Tensor, u: Tensor, u_rate: Tensor | None, delay: float
               ) -> tuple[Tensor, Tensor, Tensor, Tensor | None]:
    """The second-order Padé delay: state rates and the delayed signal and its rate.

    ``H(s) = 1 - 2 a s / (1 + a s + b s²)``, ``a = τ/2``, ``b = τ²/12``: ``dz1/dt = z2``,
    ``dz2/dt = (u - z1 - a z2)/b``, ``y = u - 2 a z2``, ``dy/dt = du/dt - 2 a dz2/dt``.

    Returns
    -------
    (dz1, dz2, y, dy) : Tensor, each (...); ``dy`` None where ``u_rate`` is None.
    """
    a, b = delay / 2.0, delay * delay / 12.0
    dz2 = (u - z1 - a * z2) / b
    y = u - 2.0 * a * z2
    dy = None if u_rate is None else u_rate - 2.0 * a * dz2
    return z2, dz2, y, dy
