"""The common part of the vectorised device groups (machines, exciters, governors, FACTS).

A *group* holds all devices of one type in a system and evaluates them in one batched call:
its parameters are tensors ``(n_devices,)`` by field name of its parameter class, its states
``(..., n_devices)`` tensors by kind, its state names ``"<device>.<state>"`` kind-major
(ANDES's way of organising device models). :mod:`powersys.machines`, :mod:`powersys.governors`
and :mod:`powersys.facts` subclass :class:`DeviceGroup`; it imports no parameter module, so any
of them may be imported by :mod:`powersys.system`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import fields
from typing import ClassVar

import torch
from torch import Tensor

__all__ = ["DeviceGroup", "limited_rate"]


#: ``(0, -inf, inf)`` as 0-d tensors by dtype and device (:func:`limited_rate`)
_BOUNDS: dict[tuple[torch.dtype, torch.device], tuple[Tensor, Tensor, Tensor]] = {}


def limited_rate(x: Tensor, rate: Tensor, low: Tensor, high: Tensor) -> Tensor:
    """Non-windup limiter: zero the rate while ``x`` sits on a limit and is pushed outwards.

    One clamp of the rate to ``[0 at the lower limit else -inf, 0 at the upper else inf]``
    (bounds of the rate's dtype: a clamp of mixed dtypes would cast)."""
    if torch.compiler.is_compiling():
        zero, low_inf, high_inf = 0.0, -torch.inf, torch.inf
    else:
        key = (rate.dtype, rate.device)
        if key not in _BOUNDS:
            _BOUNDS[key] = tuple(torch.tensor(v, dtype=rate.dtype, device=rate.device)
                                 for v in (0.0, -torch.inf, torch.inf))
        zero, low_inf, high_inf = _BOUNDS[key]
    return rate.clamp(torch.where(x <= low, zero, low_inf), torch.where(x >= high, zero, high_inf))


class DeviceGroup:
    """The parameters of a group's devices as tensors ``(n_devices,)``, by field name.

    Parameters
    ----------
    names : sequence of str
        The devices' names (the prefixes of their state names).
    params : sequence
        Their parameter objects (instances of :attr:`param_class`); the float fields become
        tensors, the others (names, nested tuples) stay on :attr:`params`.
    dtype : torch.dtype
    device : torch.device or str, optional
    """

    param_class: ClassVar[type]
    #: the parameters that are the time constants of poles [s] (fastest_time_constant)
    time_constants: ClassVar[tuple[str, ...]] = ()
    #: the per-device state names, in the order of the state vector
    state_kinds: ClassVar[tuple[str, ...]] = ()
    #: states held within limits by a non-windup limiter: kind -> (lower, upper) parameter
    #: names (the simulator projects the state back onto them after every step)
    bounds: ClassVar[dict[str, tuple[str, str]]] = {}

    def __init__(self, names: Sequence[str], params: Sequence, *, dtype: torch.dtype,
                 device: torch.device | str | None = None) -> None:
        self.names = tuple(names)
        self.params = tuple(params)
        for f in fields(self.param_class):
            values = [getattr(p, f.name) for p in params]
            if all(isinstance(v, float) for v in values):
                setattr(self, f.name, torch.tensor(values, dtype=dtype, device=device))

    @property
    def n(self) -> int:
        """Number of devices in the group."""
        return len(self.names)

    @property
    def state_names(self) -> tuple[str, ...]:
        """``"<device>.<state>"`` for every state of the group, kind-major."""
        return tuple(f"{d}.{k}" for k in self.state_kinds for d in self.names)

    @property
    def n_states(self) -> int:
        """Number of states of the whole group."""
        return len(self.state_kinds) * self.n
