"""Damping controllers as differentiable torch modules: lead-lag, CPSS, ANFIS and their sum.

Every controller maps its states ``z`` (..., n_states) and the measured :class:`Signals`
(``Δω``, ``dΔω/dt``) to ``(dz/dt, output)``, which is how :class:`powersys.plant.ClosedLoop`
runs them inside the nonlinear model. Parameters may carry a batch shape (e.g. a GA population
``(pop, 1)``), which broadcasts against the operating points.

* :class:`LeadLag` — ``K · sTw/(1+sTw) · (1+sT1)/(1+sT2) · (1+sT3)/(1+sT4)`` with output limits,
  time constants positive by construction (softplus of a raw parameter), usable as states in the
  simulation, as an ``(A, B, C, D)`` block and as a frequency response (Kundur 1994 §12.5).
* :class:`CPSS` — the lead-lag on the exciter input, tuned by the textbook phase-compensation
  method (:meth:`CPSS.design`).
* :class:`ANFISController` — a :class:`torchanfis.ANFIS` on ``(k_e Δω, k_de dΔω/dt)`` with an
  output gain and limits, offset so that it outputs exactly zero at rest.
* :class:`Parallel` — the sum of several controllers on the same input (the paper's figure 4).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from torchanfis import ANFIS

from .plant import ControllerFunction, Signals, _stack_broadcast, prepare_controller

__all__ = ["LeadLag", "CPSS", "ANFISController", "Parallel", "LEADLAG_PARAMETERS"]

LEADLAG_PARAMETERS = ("K", "Tw", "T1", "T2", "T3", "T4")
_MIN_TIME_CONSTANT = 1e-4  # [s]; softplus(raw) + this keeps every time constant positive


def _inverse_softplus(y: Tensor) -> Tensor:
    return y + torch.log(-torch.expm1(-y))


def limits_to_json(limits: tuple[float, float]) -> list[float | None] | None:
    """Output limits for JSON (which has no infinity): ``None`` for no limits, and ``None`` for
    a missing side of one-sided limits; :func:`_check_limits` reads both back."""
    if all(math.isinf(v) for v in limits):
        return None
    return [None if math.isinf(v) else v for v in limits]


def _active_limits(limits: tuple[float, float]) -> tuple[float, float] | None:
    """``limits``, or None where both sides are infinite (the clamp would be a no-op)."""
    return None if all(math.isinf(v) for v in limits) else limits


def _check_limits(limits) -> tuple[float, float]:
    if limits is None:
        return (-math.inf, math.inf)
    try:
        lo, hi = limits
        lo = -math.inf if lo is None else float(lo)
        hi = math.inf if hi is None else float(hi)
    except (TypeError, ValueError):
        raise ValueError(f"limits must be a pair (low, high) of numbers, got {limits!r}") from None
    if not lo < hi or math.isnan(lo) or math.isnan(hi):
        raise ValueError(f"limits must be (low, high) with low < high, got {limits!r}")
    return lo, hi


class LeadLag(nn.Module):
    """Washout plus two lead-lag stages with output limits.

    Parameters
    ----------
    K : float or Tensor, shape (...)
        Gain [pu output / pu speed]; any sign.
    Tw, T1, T2, T3, T4 : float or Tensor, shape (...)
        Washout and lead-lag time constants [s]; must be positive.
    limits : (float, float), optional
        Output limits (none by default).
    trainable : sequence of str
        Which of ``K, Tw, T1, T2, T3, T4`` are ``nn.Parameter``s; the rest are fixed buffers.
        Default: the paper's choice, ``K``, ``T1``, ``T3`` (``Tw``, ``T2``, ``T4`` fixed).
    signal : str
        The measured signal, ``"domega"`` (default) or ``"domega_dot"``.

    Notes
    -----
    States: the washout filter's, then one per lead-lag stage. With ``w = u - z1``::

        dz1/dt = (u - z1)/Tw,  dz2/dt = (w - z2)/T2,  l1 = z2 + (T1/T2)(w - z2),
        dz3/dt = (l1 - z3)/T4, l2 = z3 + (T3/T4)(l1 - z3),  y = clip(K l2, limits).

    Examples
    --------
    >>> ll = LeadLag(K=10.0, Tw=12.0, T1=0.5, T2=0.1, T3=0.5, T4=0.1)
    >>> A, B, C, D = ll.state_space()
    >>> A.shape, float(D)
    (torch.Size([3, 3]), 250.0)
    """

    state_names = ("washout", "stage1", "stage2")
    n_states = 3

    def __init__(self, K=1.0, Tw=12.0, T1=0.5, T2=0.1, T3=0.5, T4=0.1, *, limits=None,
                 trainable: Sequence[str] = ("K", "T1", "T3"), signal: str = "domega") -> None:
        super().__init__()
        unknown = set(trainable) - set(LEADLAG_PARAMETERS)
        if unknown:
            raise ValueError(f"trainable names unknown parameters {sorted(unknown)}; "
                             f"choose from {LEADLAG_PARAMETERS}")
        if signal not in Signals._fields:
            raise ValueError(f"signal must be one of {Signals._fields}, got {signal!r}")
        self.signal = signal
        self.limits = _check_limits(limits)
        self.trainable = tuple(trainable)
        values = dict(K=K, Tw=Tw, T1=T1, T2=T2, T3=T3, T4=T4)
        ref = next((v for v in values.values() if isinstance(v, Tensor)), None)
        dtype = ref.dtype if ref is not None and ref.is_floating_point() else torch.float64
        for name, value in values.items():
            # fixed values keep their autograd graph (a GA population being refined by gradient)
            t = torch.as_tensor(value, dtype=dtype).clone()
            if not torch.isfinite(t).all():
                raise ValueError(f"{name} must be finite, got {value!r}")
            if name != "K":
                if bool((t <= 0).any()):
                    raise ValueError(f"time constant {name} must be positive, got {value!r}")
                t = _inverse_softplus((t - _MIN_TIME_CONSTANT).clamp_min(1e-12))
                name = f"raw_{name}"
            if name.removeprefix("raw_") in self.trainable:
                setattr(self, name, nn.Parameter(t.detach()))
            else:
                self.register_buffer(name, t)

    def _time_constant(self, name: str) -> Tensor:
        return F.softplus(getattr(self, f"raw_{name}")) + _MIN_TIME_CONSTANT

    Tw = property(lambda self: self._time_constant("Tw"), doc="Washout time constant [s].")
    T1 = property(lambda self: self._time_constant("T1"), doc="First lead time constant [s].")
    T2 = property(lambda self: self._time_constant("T2"), doc="First lag time constant [s].")
    T3 = property(lambda self: self._time_constant("T3"), doc="Second lead time constant [s].")
    T4 = property(lambda self: self._time_constant("T4"), doc="Second lag time constant [s].")

    @property
    def batch_shape(self) -> torch.Size:
        return torch.broadcast_shapes(*(getattr(self, n).shape for n in LEADLAG_PARAMETERS))

    # -------------------------------------------------------------- realisations
    def forward(self, z: Tensor, signals: Signals) -> tuple[Tensor, Tensor]:
        """States ``z`` (..., 3) and signals -> ``(dz/dt (..., 3), output (...))``."""
        return self.prepare()(z, signals)

    def prepare(self) -> ControllerFunction:
        """:meth:`forward` with the coefficients (softplus of the raw time constants, ratios)
        computed once, for many evaluations at fixed parameters (the simulator's inner loop).

        The coefficients stay in the autograd graph, so gradients reach the parameters.
        """
        inv_Tw, inv_T2, inv_T4 = self.Tw.reciprocal(), self.T2.reciprocal(), self.T4.reciprocal()
        r1, r3, K = self.T1 * inv_T2, self.T3 * inv_T4, self.K
        signal, limits = self.signal, _active_limits(self.limits)

        def evaluate(z: Tensor, signals: Signals) -> tuple[Tensor, Tensor]:
            u = getattr(signals, signal)
            z1, z2, z3 = z.unbind(-1)
            w = u - z1
            e2 = w - z2
            l1 = torch.addcmul(z2, r1, e2)
            e3 = l1 - z3
            y = K * torch.addcmul(z3, r3, e3)
            dz = _stack_broadcast((w * inv_Tw, e2 * inv_T2, e3 * inv_T4))
            return dz, y if limits is None else y.clamp(*limits)

        return evaluate

    def state_space(self) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """Unlimited linear block ``(A, B, C, D)``.

        Returns
        -------
        A (..., 3, 3), B (..., 3, 1), C (..., 1, 3), D (..., 1, 1) : Tensor
        """
        shape = self.batch_shape
        Tw, T1, T2, T3, T4, K = (getattr(self, n).expand(shape) for n in
                                 ("Tw", "T1", "T2", "T3", "T4", "K"))
        a1, a2 = T1 / T2, T3 / T4
        zero = torch.zeros_like(Tw)
        # rows of (w, l1, l2) as linear maps of [z1, z2, z3, u]
        w = [-torch.ones_like(Tw), zero, zero, torch.ones_like(Tw)]
        l1 = [a1 * w[0], (1 - a1), zero, a1 * w[3]]
        l2 = [a2 * l1[0], a2 * l1[1], (1 - a2), a2 * l1[3]]
        dz1 = [-1 / Tw, zero, zero, 1 / Tw]
        dz2 = [w[0] / T2, -1 / T2, zero, w[3] / T2]
        dz3 = [l1[0] / T4, l1[1] / T4, (l1[2] - 1) / T4, l1[3] / T4]
        M = torch.stack([torch.stack(r, dim=-1) for r in (dz1, dz2, dz3)], dim=-2)
        A, B = M[..., :3], M[..., 3:]
        out = torch.stack([K * v for v in l2], dim=-1).unsqueeze(-2)
        return A, B, out[..., :3], out[..., 3:]

    def frequency_response(self, omega: Tensor) -> Tensor:
        """Complex gain at angular frequencies ``omega`` (n_w,) [rad/s] -> (..., n_w)."""
        s = 1j * torch.as_tensor(omega, dtype=torch.float64)
        p = {n: getattr(self, n).detach().to(torch.float64).unsqueeze(-1) for n in
             ("K", "Tw", "T1", "T2", "T3", "T4")}
        return (p["K"] * (s * p["Tw"]) / (1 + s * p["Tw"]) * (1 + s * p["T1"]) / (1 + s * p["T2"])
                * (1 + s * p["T3"]) / (1 + s * p["T4"]))

    # -------------------------------------------------------------- persistence
    def parameters_dict(self) -> dict[str, object]:
        """Plain values (lists for batched parameters) for JSON."""
        out = {n: getattr(self, n).detach().tolist() for n in LEADLAG_PARAMETERS}
        out.update(limits=limits_to_json(self.limits), trainable=list(self.trainable),
                   signal=self.signal)
        return out

    @classmethod
    def from_dict(cls, data: dict) -> LeadLag:
        """Inverse of :meth:`parameters_dict`."""
        kw = {n: torch.as_tensor(data[n], dtype=torch.float64) for n in LEADLAG_PARAMETERS}
        return cls(**kw, limits=data.get("limits"),
                   trainable=data.get("trainable", ("K", "T1", "T3")),
                   signal=data.get("signal", "domega"))


class CPSS(LeadLag):
    """Conventional PSS: a :class:`LeadLag` on the exciter input, phase-compensation tuned.

    Use :meth:`design` to tune it on a plant; construct directly for given settings.
    """

    @classmethod
    def design(cls, op, *, zeta_target: float = 0.15, Tw: float = 12.0, T2: float = 0.1,
               T4: float = 0.1, limits=(-0.1, 0.1)) -> CPSS:
        """Tune by the textbook phase-compensation method (Kundur 1994 §12.5; Larsen & Swann 1981).

        1. Compute ``GEP(s) = ΔP_e / Δu_pss`` with the rotor held still (Δδ = Δω = 0) from the
           autograd linearisation, at the electromechanical mode's frequency ``ω_n`` of the plant
           with the AVR alone.
        2. Split its phase lag equally between two lead-lag stages with the given ``T2 = T4``:
           ``atan(ω_n T1) - atan(ω_n T2) = lag / 2``.
        3. Start the gain from the damping-torque estimate ``D = K |GEP| |G_c|`` for the target
           ``ζ = D / (2 sqrt(K_s M ω_b))`` (``K_s``: synchronising coefficient), then set it by
           bisection on the closed-loop eigenvalues so the swing mode reaches ``zeta_target``
           (or, if it cannot, the gain of maximum damping up to 20x the estimate).

        Parameters
        ----------
        op : OperatingPoint
            A single (unbatched) operating point.
        zeta_target : float
            Target damping ratio of the electromechanical mode.
        Tw, T2, T4 : float
            Washout and lag time constants [s] (kept fixed).
        limits : (float, float)
            Output limits [pu].

        Returns
        -------
        CPSS
            With ``design_info`` holding ω_n, the phase lag and |GEP|.
        """
        from .linear import jacobian, linearize
        from .modal import modal_analysis
        from .plant import ClosedLoop

        if op.P.dim() != 0:
            raise ValueError("CPSS.design needs a single operating point (op.P must be 0-d)")
        lin = linearize(None, op)
        modes = modal_analysis(lin.A, lin.state_names)
        omega_n = float(modes.em_eigenvalue.imag.abs())
        loop = ClosedLoop(op, network_iterations=20)
        pe_row = jacobian(lambda x: loop.solve_network(x).electrical_power().unsqueeze(-1),
                          loop.initial_state())[..., 0, :]
        keep = [i for i in range(lin.A.shape[-1]) if i not in (0, 1)]
        A_r = lin.A[..., keep, :][..., :, keep]
        B_r = lin.B[..., keep, 0:1]
        C_r = pe_row[..., keep].unsqueeze(-2)
        eye = torch.eye(len(keep), dtype=torch.complex128)
        gep = (C_r.to(torch.complex128) @ torch.linalg.solve(
            1j * omega_n * eye - A_r.to(torch.complex128), B_r.to(torch.complex128)))[0, 0]
        lag = -math.atan2(float(gep.imag), float(gep.real))
        lag = lag % (2 * math.pi)
        if lag > math.pi:
            lag -= 2 * math.pi
        half = lag / 2
        if not -math.pi / 2 < half + math.atan(omega_n * T2) < math.pi / 2:
            raise ValueError(f"phase lag {math.degrees(lag):.1f} deg cannot be compensated by two "
                             f"lead-lag stages with T2 = {T2} s")
        T1 = math.tan(half + math.atan(omega_n * T2)) / omega_n
        T3 = math.tan(half + math.atan(omega_n * T4)) / omega_n
        if T1 <= 0 or T3 <= 0:
            raise ValueError("phase-compensation design gave a non-positive lead time constant")
        K_s = float(lin.A[..., 1, 0].neg() * op.case.generator.M)  # synchronising coefficient
        g = op.case.generator
        unit = cls(K=1.0, Tw=Tw, T1=T1, T2=T2, T3=T3, T4=T4)
        comp = abs(complex(unit.frequency_response(torch.tensor([omega_n]))[..., 0]))
        D_target = 2 * zeta_target * math.sqrt(max(K_s, 1e-9) * g.M * g.omega_b)
        K_torque = D_target / (abs(complex(gep)) * comp)
        K = _gain_for_damping(lin, unit, zeta_target, K_torque)
        pss = cls(K=K, Tw=Tw, T1=T1, T2=T2, T3=T3, T4=T4, limits=limits)
        pss.design_info = {"omega_n": omega_n, "phase_lag_deg": math.degrees(lag),
                           "gep_abs": abs(complex(gep)), "K_s": K_s, "zeta_target": zeta_target,
                           "K_damping_torque": K_torque}
        return pss


def _gain_for_damping(lin, unit: LeadLag, zeta_target: float, K_start: float) -> float:
    """Smallest gain in (0, 20 K_start] whose closed-loop swing mode reaches ``zeta_target``."""
    from .modal import modal_analysis
    from .objectives import closed_loop_matrix

    grid = torch.linspace(0.0, 20.0 * K_start, 201, dtype=torch.float64)[1:]
    trial = LeadLag(K=grid, Tw=unit.Tw.detach(), T1=unit.T1.detach(), T2=unit.T2.detach(),
                    T3=unit.T3.detach(), T4=unit.T4.detach(), trainable=())
    with torch.no_grad():
        A = closed_loop_matrix(lin, pss=trial)
        names = lin.state_names + tuple(f"pss.{n}" for n in LeadLag.state_names)
        zeta = modal_analysis(A, names).em_damping
    reached = torch.nonzero(zeta >= zeta_target)
    if len(reached) == 0:
        return float(grid[torch.argmax(zeta)])
    hi = float(grid[reached[0, 0]])
    lo = float(grid[reached[0, 0] - 1]) if reached[0, 0] > 0 else 0.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        trial = LeadLag(K=mid, Tw=unit.Tw.detach(), T1=unit.T1.detach(), T2=unit.T2.detach(),
                        T3=unit.T3.detach(), T4=unit.T4.detach(), trainable=())
        with torch.no_grad():
            z = modal_analysis(closed_loop_matrix(lin, pss=trial), names).em_damping
        lo, hi = (mid, hi) if float(z) < zeta_target else (lo, mid)
    return hi


class ANFISController(nn.Module):
    """First-order Sugeno ANFIS on the scaled speed deviation and its rate (no states).

    ``y = clip(k_u · (anfis(k_e Δω, k_de dΔω/dt) - anfis(0, 0)), limits)``: the offset makes the
    controller output exactly zero at rest, so it never moves the operating point.

    Parameters
    ----------
    k_e, k_de, k_u : float or Tensor, shape (...)
        Input and output scaling gains (tunable; batched for a GA population).
    n_mfs : int
        Gaussian MFs per input (paper: 5, so 25 rules).
    limits : (float, float), optional
        Output limits.
    anfis : torchanfis.ANFIS, optional
        A prebuilt network with 2 inputs and 1 output (default: 5 Gaussian MFs per input placed
        uniformly over [-1, 1], first order, zero consequents).
    trainable_gains : bool
        Gains as ``nn.Parameter`` (default) or as fixed tensors that keep their autograd graph.
    """

    state_names: tuple[str, ...] = ()
    n_states = 0

    def __init__(self, k_e=100.0, k_de=10.0, k_u=1.0, *, n_mfs: int = 5, limits=None,
                 anfis: ANFIS | None = None, trainable_gains: bool = True,
                 dtype: torch.dtype = torch.float64) -> None:
        super().__init__()
        if anfis is None:
            anfis = ANFIS(2, n_mfs, order=1, n_outputs=1, mf="gaussian",
                          input_ranges=[(-1.0, 1.0), (-1.0, 1.0)], dtype=dtype)
            with torch.no_grad():
                anfis.consequents.coefficients.zero_()
        if anfis.n_inputs != 2 or anfis.n_outputs != 1:
            raise ValueError("anfis must have 2 inputs (Δω, dΔω/dt) and 1 output")
        self.anfis = anfis
        self.limits = _check_limits(limits)
        for name, value in (("k_e", k_e), ("k_de", k_de), ("k_u", k_u)):
            t = torch.as_tensor(value, dtype=dtype).clone()
            if not torch.isfinite(t).all():
                raise ValueError(f"{name} must be finite, got {value!r}")
            if trainable_gains:
                setattr(self, name, nn.Parameter(t.detach()))
            else:  # keeps the autograd graph of a GA population being refined
                self.register_buffer(name, t)

    @property
    def batch_shape(self) -> torch.Size:
        return torch.broadcast_shapes(self.k_e.shape, self.k_de.shape, self.k_u.shape)

    def features(self, signals: Signals) -> Tensor:
        """Scaled ANFIS inputs (..., 2)."""
        a, b = torch.broadcast_tensors(self.k_e * signals.domega, self.k_de * signals.domega_dot)
        return torch.stack([a, b], dim=-1)

    def to_dict(self) -> dict:
        """Gains, limits and the ANFIS (config + state_dict as lists) for JSON."""
        return {
            "k_e": self.k_e.detach().tolist(), "k_de": self.k_de.detach().tolist(),
            "k_u": self.k_u.detach().tolist(), "limits": limits_to_json(self.limits),
            "anfis": {"config": self.anfis.config,
                      "state_dict": {k: v.detach().tolist()
                                     for k, v in self.anfis.state_dict().items()}},
        }

    @classmethod
    def from_dict(cls, data: dict) -> ANFISController:
        """Inverse of :meth:`to_dict` (same outputs to rounding of the JSON floats: none)."""
        config = dict(data["anfis"]["config"])
        anfis = ANFIS(**config)
        reference = anfis.state_dict()
        state = {k: torch.as_tensor(v, dtype=reference[k].dtype)
                 for k, v in data["anfis"]["state_dict"].items()}
        anfis.load_state_dict(state)
        return cls(k_e=data["k_e"], k_de=data["k_de"], k_u=data["k_u"], limits=data.get("limits"),
                   anfis=anfis, dtype=anfis.dtype)

    def forward(self, z: Tensor, signals: Signals) -> tuple[Tensor, Tensor]:
        """No states: returns an empty ``dz`` (..., 0) and the output (...)."""
        return self.prepare()(z, signals)

    def prepare(self) -> ControllerFunction:
        """:meth:`forward` with the ANFIS output at rest computed once (see
        :meth:`LeadLag.prepare`)."""
        anfis, k_u = self.anfis, self.k_u
        rest = anfis(torch.zeros(1, 2, dtype=anfis.dtype, device=k_u.device))
        limits = _active_limits(self.limits)

        def evaluate(z: Tensor, signals: Signals) -> tuple[Tensor, Tensor]:
            features = self.features(signals)
            out = anfis(features.reshape(-1, 2)) - rest
            y = k_u * out[:, 0].reshape(features.shape[:-1])
            y = y if limits is None else y.clamp(*limits)
            return z[..., :0].expand(*y.shape, 0), y

        return evaluate


class Parallel(nn.Module):
    """Sum of controllers acting on the same input (the paper's ANFIS + LL, its figure 4).

    Parameters
    ----------
    *controllers : Controller
        Each maps ``(z_i, signals)`` to ``(dz_i, y_i)``; the states are concatenated.
    limits : (float, float), optional
        Limits on the summed output.
    """

    def __init__(self, *controllers: nn.Module, limits=None) -> None:
        super().__init__()
        if not controllers:
            raise ValueError("Parallel needs at least one controller")
        self.parts = nn.ModuleList(controllers)
        self.limits = _check_limits(limits)
        self.state_names = tuple(f"{i}.{n}" for i, c in enumerate(controllers)
                                 for n in c.state_names)
        self.n_states = sum(c.n_states for c in controllers)

    def forward(self, z: Tensor, signals: Signals) -> tuple[Tensor, Tensor]:
        return self.prepare()(z, signals)

    def prepare(self) -> ControllerFunction:
        """:meth:`forward` with every part prepared (see :meth:`LeadLag.prepare`)."""
        parts = [(prepare_controller(c), c.n_states) for c in self.parts]
        limits = _active_limits(self.limits)

        def evaluate(z: Tensor, signals: Signals) -> tuple[Tensor, Tensor]:
            dzs, total, start = [], None, 0
            for fn, n in parts:
                dz, y = fn(z[..., start:start + n], signals)
                start += n
                if n:
                    dzs.append(dz)
                total = y if total is None else total + y
            batch = torch.broadcast_shapes(total.shape, *(d.shape[:-1] for d in dzs))
            dz = (torch.cat([d.expand(*batch, d.shape[-1]) for d in dzs], dim=-1) if dzs
                  else z[..., :0].expand(*batch, 0))
            return dz, total if limits is None else total.clamp(*limits)

        return evaluate
