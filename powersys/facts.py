"""Vectorised FACTS devices of a multi-machine system: the TCSC on a branch.

The group follows the device-group protocol of :mod:`powersys.devices` (parameters as tensors
over the group's devices, states ``(..., n_devices)`` by kind).
"""

from __future__ import annotations

import torch
from torch import Tensor

from .devices import DeviceGroup, limited_rate
from .system import TCSCDevice

__all__ = ["TCSCGroup"]


class TCSCGroup(DeviceGroup):
    """``T_s dX/dt = X_0 + K_s u - X`` with non-windup limits; the branch reactance is
    ``x - clip(X, X_min, X_max)`` (:class:`powersys.system.TCSCDevice`)."""

    param_class = TCSCDevice
    bounds = {"X": ("X_min", "X_max")}
    #: the parameters that are the time constants of poles [s] (fastest_time_constant)
    time_constants = ("Ts",)
    state_kinds = ("X",)

    def init(self) -> dict[str, Tensor]:
        """The equilibrium states (``X = X_0``), each (n,)."""
        return {"X": self.X0}

    def output(self, s: dict[str, Tensor]) -> Tensor:
        """The series reactance in force (..., n) [pu]."""
        return torch.minimum(torch.maximum(s["X"], self.X_min), self.X_max)

    def rates(self, s: dict[str, Tensor], u: Tensor | None) -> dict[str, Tensor]:
        """``dX/dt`` for the control input ``u`` (..., n) (None: none)."""
        target = self.X0 if u is None else self.X0 + self.Ks * u
        rate = (target - s["X"]) / self.Ts
        return {"X": limited_rate(s["X"], rate, self.X_min, self.X_max)}
