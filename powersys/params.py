"""Validated parameter sets of the study (per unit on the generator base unless stated).

Every number of the study case lives here, once, with its unit and source. The defaults are the
study case of ``shared/design/model.md`` section 3: Kundur's machine and network (Kundur 1994,
Example 12.3) in the one-axis model, a static exciter, a TCSC in the line and a 0.3 pu
variable-speed wind farm at the high-voltage bus ``m``.

All dataclasses are frozen and validated on construction: a non-positive time constant or
reactance, an inverted limit pair or a wind speed outside [0, 40] m/s raises ``ValueError``
naming the field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Any

__all__ = [
    "Generator",
    "Exciter",
    "Network",
    "TCSC",
    "WindFarm",
    "StudyCase",
    "check_wind_speed",
]

MAX_WIND_SPEED = 40.0  # m/s; beyond this a "wind speed" is a typo, not weather


def _require_positive(obj: Any, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ValueError(
                f"{type(obj).__name__}.{name} must be a finite positive number, got {value!r}"
            )


def _require_nonnegative(obj: Any, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
            raise ValueError(
                f"{type(obj).__name__}.{name} must be a finite non-negative number, got {value!r}"
            )


def _require_order(obj: Any, low: str, high: str) -> None:
    lo, hi = getattr(obj, low), getattr(obj, high)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ValueError(
            f"{type(obj).__name__}: {low} ({lo!r}) must be finite and below {high} ({hi!r})"
        )


def check_wind_speed(wind_speed: float, name: str = "wind_speed") -> float:
    """Return ``wind_speed`` as a float, or raise ``ValueError`` if outside [0, 40] m/s."""
    value = float(wind_speed)
    if not (math.isfinite(value) and 0.0 <= value <= MAX_WIND_SPEED):
        raise ValueError(f"{name} must be in [0, {MAX_WIND_SPEED:g}] m/s, got {wind_speed!r}")
    return value


@dataclass(frozen=True)
class Generator:
    """Synchronous machine, one-axis (flux-decay) model, Ra = 0, no saturation.

    Data: Kundur (1994) Example 12.3 (555 MVA, 24 kV, 60 Hz unit), per unit on its rating.
    """

    Xd: float = 1.81  #: d-axis synchronous reactance [pu]
    Xq: float = 1.76  #: q-axis synchronous reactance [pu]
    Xd_p: float = 0.3  #: d-axis transient reactance X'd [pu]
    Td0_p: float = 8.0  #: d-axis open-circuit transient time constant T'd0 [s]
    H: float = 3.5  #: inertia constant [s] (M = 2H)
    D: float = 0.0  #: damping coefficient [pu torque / pu speed]
    f0: float = 60.0  #: nominal frequency [Hz]

    def __post_init__(self) -> None:
        _require_positive(self, "Xd", "Xq", "Xd_p", "Td0_p", "H", "f0")
        _require_nonnegative(self, "D")
        if not self.Xd_p < self.Xd:
            raise ValueError(f"Generator.Xd_p ({self.Xd_p}) must be below Xd ({self.Xd})")

    @property
    def omega_b(self) -> float:
        """Base angular frequency 2 pi f0 [rad/s]."""
        return 2.0 * math.pi * self.f0

    @property
    def M(self) -> float:
        """Mechanical starting time 2H [s]."""
        return 2.0 * self.H


@dataclass(frozen=True)
class Exciter:
    """Static (thyristor) exciter with a single lag and ceiling limits (Kundur Fig. 12.13)."""

    KA: float = 200.0  #: exciter gain [pu/pu]
    TA: float = 0.02  #: exciter time constant [s]
    Efd_min: float = -6.0  #: lower field-voltage ceiling [pu]
    Efd_max: float = 6.0  #: upper field-voltage ceiling [pu]

    def __post_init__(self) -> None:
        _require_positive(self, "KA", "TA")
        _require_order(self, "Efd_min", "Efd_max")


@dataclass(frozen=True)
class Network:
    """Step-up transformer, line and infinite bus (Kundur Example 12.3, one circuit in service)."""

    XT: float = 0.15  #: transformer reactance, terminal t to bus m [pu]
    XL: float = 0.5  #: line reactance, bus m to the infinite bus [pu]
    Vb: float = 0.995  #: infinite-bus voltage magnitude [pu]
    B_shunt: float = 0.0  #: optional shunt-capacitor susceptance at bus m [pu]
    X_fault: float = 1e-3  #: fault reactance of a three-phase fault at bus m [pu]

    def __post_init__(self) -> None:
        _require_positive(self, "XT", "XL", "Vb", "X_fault")
        _require_nonnegative(self, "B_shunt")


@dataclass(frozen=True)
class TCSC:
    """Thyristor-controlled series capacitor as a first-order reactance lag (Padiyar ch. 11).

    ``X`` > 0 is capacitive compensation: the line reactance becomes ``XL - X``.
    """

    X0: float = 0.15  #: steady-state compensation (30 % of XL) [pu]
    Ts: float = 0.05  #: firing-control time constant [s]
    Ks: float = 1.0  #: gain from the control signal u_tcsc to the reactance [pu/pu]
    X_min: float = 0.0  #: lower reactance limit [pu]
    X_max: float = 0.3  #: upper reactance limit [pu]

    def __post_init__(self) -> None:
        _require_positive(self, "Ts", "Ks")
        _require_nonnegative(self, "X0", "X_min")
        _require_order(self, "X_min", "X_max")
        if not self.X_min <= self.X0 <= self.X_max:
            raise ValueError(
                f"TCSC.X0 ({self.X0}) must lie within [X_min, X_max] = [{self.X_min}, {self.X_max}]"
            )


@dataclass(frozen=True)
class WindFarm:
    """Aggregated variable-speed (doubly-fed, type-3) wind farm at bus m.

    Per-unit normalisation of the design page: ``P_aero = (v / v_rated)^3 Cp(lam, beta) / Cp_max``
    in pu of the farm rating, ``lam = lam_opt * v_sync * omega_r / v``; the rotor runs at
    synchronous speed (1 pu) at ``v_sync`` = 12 m/s. Cp from Slootweg et al. (2003).
    """

    S_rated: float = 0.3  #: farm rating on the system base [pu]
    H_w: float = 3.0  #: turbine-generator inertia constant [s]
    T_conv: float = 0.05  #: converter power-control lag [s]
    v_cut_in: float = 4.0  #: cut-in wind speed [m/s]
    v_rated: float = 15.0  #: rated wind speed [m/s]
    v_cut_out: float = 24.0  #: cut-out wind speed [m/s]
    v_sync: float = 12.0  #: wind speed at which MPPT runs the rotor at 1 pu [m/s]
    omega_min: float = 0.7  #: lower rotor-speed limit [pu]
    omega_max: float = 1.3  #: upper rotor-speed limit [pu]
    beta_max: float = 30.0  #: maximum pitch angle [deg]
    T_pitch: float = 0.25  #: pitch-servo time constant [s]
    pitch_rate: float = 10.0  #: pitch rate limit [deg/s]
    Kp_pitch: float = 150.0  #: pitch PI proportional gain on the speed error [deg/pu]
    Ki_pitch: float = 25.0  #: pitch PI integral gain [deg/(pu s)]
    T_antiwindup: float = 1.0  #: back-calculation time constant of the pitch PI [s]
    power_factor_q: float = 0.0  #: reactive output as a fraction of active output (0: unity pf)
    cp_model: str = "slootweg"  #: ``"slootweg"`` (design default) or ``"matlab"``

    def __post_init__(self) -> None:
        _require_positive(
            self, "S_rated", "H_w", "T_conv", "v_cut_in", "v_rated", "v_cut_out", "v_sync",
            "omega_min", "omega_max", "beta_max", "T_pitch", "pitch_rate", "T_antiwindup",
        )
        _require_nonnegative(self, "Kp_pitch", "Ki_pitch")
        if not math.isfinite(self.power_factor_q):
            raise ValueError(f"WindFarm.power_factor_q must be finite, got {self.power_factor_q!r}")
        if not self.v_cut_in < self.v_rated < self.v_cut_out <= MAX_WIND_SPEED:
            raise ValueError(
                "WindFarm speeds must satisfy v_cut_in < v_rated < v_cut_out <= 40 m/s, got "
                f"{self.v_cut_in}, {self.v_rated}, {self.v_cut_out}"
            )
        _require_order(self, "omega_min", "omega_max")
        if self.cp_model not in ("slootweg", "matlab"):
            raise ValueError(
                f"WindFarm.cp_model must be 'slootweg' or 'matlab', got {self.cp_model!r}"
            )

    @property
    def omega_rated(self) -> float:
        """Rotor speed at rated wind under MPPT, ``v_rated / v_sync`` [pu]."""
        return self.v_rated / self.v_sync


@dataclass(frozen=True)
class StudyCase:
    """The whole study system: generator, exciter, network, TCSC and (optionally) a wind farm.

    ``wind=None`` removes the farm; the operating point's ``wind_speed`` selects the regime.

    Examples
    --------
    >>> case = StudyCase()
    >>> case.network.XL
    0.5
    >>> StudyCase(tcsc=TCSC(X0=0.1)).tcsc.X0
    0.1
    """

    generator: Generator = field(default_factory=Generator)
    exciter: Exciter = field(default_factory=Exciter)
    network: Network = field(default_factory=Network)
    tcsc: TCSC = field(default_factory=TCSC)
    wind: WindFarm | None = field(default_factory=WindFarm)

    def __post_init__(self) -> None:
        expected = {"generator": Generator, "exciter": Exciter, "network": Network, "tcsc": TCSC}
        for name, cls in expected.items():
            if not isinstance(getattr(self, name), cls):
                raise TypeError(f"StudyCase.{name} must be a {cls.__name__}")
        if self.wind is not None and not isinstance(self.wind, WindFarm):
            raise TypeError("StudyCase.wind must be a WindFarm or None")
        if not self.tcsc.X_max < self.network.XL:
            raise ValueError(
                f"TCSC.X_max ({self.tcsc.X_max}) must stay below Network.XL ({self.network.XL}): "
                "the compensated line reactance XL - X must remain positive"
            )

    def without_wind(self) -> StudyCase:
        """The same case with the wind farm removed."""
        return replace(self, wind=None)

    def to_dict(self) -> dict[str, Any]:
        """Nested plain-dict view (for JSON reports)."""
        out: dict[str, Any] = {}
        for f in fields(self):
            part = getattr(self, f.name)
            out[f.name] = (None if part is None
                           else {g.name: getattr(part, g.name) for g in fields(part)})
        return out
