"""Stochastic wind: longitudinal turbulence of IEC 61400-1 and Monte Carlo summaries.

The hub-height wind speed is ``V(t) = V_mean + u(t)`` with a zero-mean, stationary, Gaussian
longitudinal turbulence ``u`` of standard deviation ``σ = TI · V_mean`` and one-sided power
spectral density (IEC 61400-1 ed. 3 (2005) and ed. 4 (2019), §6.3 and the informative annex
"Kaimal spectral and exponential coherence model"; T. Burton et al., *Wind Energy Handbook*,
2nd ed., Wiley 2011, §2.6)::

    Kaimal:      S_u(f) = 4 σ² (L/V) / (1 + 6 f L/V)^(5/3),       L = 8.1 Λ_1
    von Kármán:  S_u(f) = 4 σ² (L/V) / (1 + 70.8 (f L/V)²)^(5/6), L = 3.5 Λ_1
    Λ_1 = 0.7 z_hub for z_hub <= 60 m, else 42 m                    (turbulence scale parameter)

so ``L_u = 340.2 m`` for the Kaimal spectrum above 60 m. The Kaimal spectrum holds exactly
``σ²`` over ``0 <= f < ∞``; the von Kármán form with its customary 70.8 holds ``0.99986 σ²``
(the exact constant would be 70.78). The von Kármán scale ``3.5 Λ_1`` (the isotropic model of
IEC 61400-1 ed. 2, 1999, whose ``Λ_1`` was smaller above 30 m; the ed. 3/4 ``Λ_1`` serves both
spectra here) makes the two spectra equal in the inertial subrange (``f^(-5/3)``: the matching
factor is 3.47 Λ_1). The normal turbulence model (NTM) of the standard gives the
standard deviation from the reference intensity of the turbine class: ``σ_1 = I_ref (0.75 V_hub
+ 5.6)`` (:func:`ntm_sigma`, :data:`TURBULENCE_CLASSES`).

Synthesis (:meth:`Turbulence.series`): a record of ``N`` samples at ``dt``, of length
``T = N dt``, is a sum of sinusoids on the frequency lines ``f_k = k Δf``, ``Δf = 1/T``,
``k = 1 .. K`` with ``K = ceil(N/2) - 1`` (every line strictly below the Nyquist frequency
``1/(2 dt)``)::

    u(t_n) = Σ_k σ_k (A_k cos(2π f_k t_n) + B_k sin(2π f_k t_n)),   σ_k² = ∫ S_u(f) df over
             the cell [f_k - Δf/2, f_k + Δf/2]

evaluated by one inverse real FFT (the spectral-representation method of M. Shinozuka and
G. Deodatis, Appl. Mech. Rev. 44(4), 1991; P. S. Veers, Sandia report SAND88-0152, 1988).
With ``random_amplitudes=True`` (default) ``A_k, B_k`` are independent standard normal, so
``u`` is a Gaussian process and each line's variance is ``σ_k²`` times an exponential variable
of mean 1; with ``False`` the amplitude is fixed (``A_k² + B_k² = 2``, a random phase only),
and every realisation holds the same variance. Either way the series holds, in expectation,
exactly the band ``[Δf/2, (K + 1/2) Δf]`` of the spectrum (:meth:`Turbulence.band_variance`;
the cells are integrated by 16-point Gauss-Legendre quadrature): the fluctuations slower than the
record (below ``Δf/2``) and those above ``(K + 1/2) Δf ≈ 1/(2 dt)`` are missing. The series is
periodic with period ``T``, has zero mean over the record, and a seed gives the same series
whatever the other seeds of the batch, on any device and in either float dtype (to rounding).

The random numbers come from Threefry-2x32-20 (J. K. Salmon et al., "Parallel random numbers:
as easy as 1, 2, 3", SC'11, 2011; the generator of JAX), a counter-based generator written
here in torch integer arithmetic (:func:`threefry2x32`): the key is the seed, the counter the
line index, so every batch of seeds is drawn in one vectorised call and a seed's numbers do not
depend on the batch, the device or the dtype (a ``torch.Generator`` has neither property).

For a simulation (:func:`powersys.simulate`) :meth:`Turbulence.disturbances` gives one
:class:`powersys.simulate.Disturbance` per seed whose ``wind_series`` is ``u`` (a deviation
[m/s] from the operating point's wind speed, which must be ``V_mean``); a list of S of them
is one simulate call with a trailing batch axis of length S. :func:`monte_carlo_summary`
reduces per-seed metrics to a median and a 5-95 % band.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np
import torch
from torch import Tensor

from .params import integer, real_in_range
from .simulate import Disturbance

__all__ = [
    "SPECTRA",
    "TURBULENCE_CLASSES",
    "turbulence_scale_parameter",
    "integral_scale",
    "ntm_sigma",
    "threefry2x32",
    "standard_normal_pairs",
    "SynthesisGrid",
    "Turbulence",
    "MonteCarloSummary",
    "monte_carlo_summary",
]

logger = logging.getLogger(__name__)

#: The spectra :class:`Turbulence` offers.
SPECTRA: tuple[str, str] = ("kaimal", "von_karman")
#: Reference turbulence intensity ``I_ref`` (at 15 m/s) of the IEC 61400-1 turbine classes
#: (ed. 3: A, B, C; ed. 4 adds A+).
TURBULENCE_CLASSES: dict[str, float] = {"A+": 0.18, "A": 0.16, "B": 0.14, "C": 0.12}
#: ``L = factor · Λ_1`` of each spectrum (IEC 61400-1 ed. 3/4 for Kaimal, ed. 2 for von Kármán).
_LENGTH_FACTOR = {"kaimal": 8.1, "von_karman": 3.5}
#: Gauss-Legendre nodes per frequency cell. The spectra's singularities lie at f <= 0 or off the
#: real axis, at least two half-widths from the centre of any cell (the first cell [Δf/2, 3Δf/2]
#: is the worst), where 16 nodes leave an error of order (2 + √3)^-32 ≈ 1e-18: machine precision
#: for any record.
_QUADRATURE_NODES = 16
_MASK32 = 0xFFFFFFFF
#: Threefry-2x32's rotation constants (two groups of four rounds) and key-schedule parity.
_ROTATIONS = ((13, 15, 26, 6), (17, 29, 16, 24))
_PARITY = 0x1BD11BDA
_FLOAT_DTYPES = (torch.float32, torch.float64)


def turbulence_scale_parameter(z_hub: float) -> float:
    """The longitudinal turbulence scale parameter ``Λ_1`` [m] of IEC 61400-1 ed. 3/4.

    ``Λ_1 = 0.7 z_hub`` for ``z_hub <= 60 m``, else 42 m.

    Parameters
    ----------
    z_hub : float
        Hub height [m], finite and positive.

    Raises
    ------
    ValueError
        ``z_hub`` not finite and positive (a ``ParameterTypeError`` if not a real number).

    Examples
    --------
    >>> turbulence_scale_parameter(40.0), turbulence_scale_parameter(90.0)
    (28.0, 42.0)
    """
    z = real_in_range(z_hub, "z_hub", 0.0, None, low_open=True)
    return 0.7 * z if z <= 60.0 else 42.0


def integral_scale(z_hub: float = 90.0, spectrum: str = "kaimal") -> float:
    """The integral length scale ``L`` [m] of a spectrum: ``8.1 Λ_1`` (Kaimal) or ``3.5 Λ_1``
    (von Kármán), with :func:`turbulence_scale_parameter`.

    Examples
    --------
    >>> round(integral_scale(90.0), 6), round(integral_scale(90.0, "von_karman"), 6)
    (340.2, 147.0)
    """
    return _LENGTH_FACTOR[_spectrum(spectrum)] * turbulence_scale_parameter(z_hub)


def ntm_sigma(v_hub: float, i_ref: float | str = "B") -> float:
    """Standard deviation [m/s] of the IEC 61400-1 normal turbulence model (NTM).

    ``σ_1 = I_ref (0.75 V_hub + 5.6)`` (IEC 61400-1 ed. 3, §6.3.1.3, the 90 % quantile of the
    turbulence standard deviation at a given mean speed).

    Parameters
    ----------
    v_hub : float
        Mean hub-height wind speed [m/s], finite and positive.
    i_ref : float or str
        Reference turbulence intensity in (0, 1], or a class name of
        :data:`TURBULENCE_CLASSES` (``"A+"``, ``"A"``, ``"B"``, ``"C"``).

    Raises
    ------
    ValueError
        ``v_hub`` not finite and positive, ``i_ref`` outside (0, 1] or an unknown class.

    Examples
    --------
    >>> round(ntm_sigma(15.0, "A"), 6)
    2.696
    """
    v = real_in_range(v_hub, "v_hub", 0.0, None, low_open=True)
    if isinstance(i_ref, str):
        if i_ref not in TURBULENCE_CLASSES:
            raise ValueError(f"i_ref must be a turbulence class of {tuple(TURBULENCE_CLASSES)} "
                             f"or a number in (0, 1], got {i_ref!r}")
        ref = TURBULENCE_CLASSES[i_ref]
    else:
        ref = real_in_range(i_ref, "i_ref", 0.0, 1.0, low_open=True)
    return ref * (0.75 * v + 5.6)


# ------------------------------------------------------------------------- random numbers
def _rotl32(x: Tensor, r: int) -> Tensor:
    return ((x << r) | (x >> (32 - r))) & _MASK32


def threefry2x32(key0: Tensor, key1: Tensor, ctr0: Tensor, ctr1: Tensor) -> tuple[Tensor, Tensor]:
    """Threefry-2x32 with 20 rounds (Salmon et al., SC'11) on 32-bit words held in int64.

    A bijection of the counter ``(ctr0, ctr1)`` for each key ``(key0, key1)``; the words are
    integers in ``[0, 2³²)`` stored in int64 tensors (every intermediate stays below 2⁶², so
    nothing overflows), broadcast together, on any device.

    Parameters
    ----------
    key0, key1, ctr0, ctr1 : Tensor of int64, broadcast together (...)

    Returns
    -------
    (x0, x1) : tuple of Tensor of int64, each (...)
        The two output words, in ``[0, 2³²)``.

    Examples
    --------
    Random123's known answer (key (0x13198a2e, 0x03707344), counter (0x243f6a88, 0x85a308d3)):

    >>> w = [torch.tensor(v) for v in (0x13198A2E, 0x03707344, 0x243F6A88, 0x85A308D3)]
    >>> [hex(int(x)) for x in threefry2x32(*w)]
    ['0xc4923a9c', '0x483df7a0']
    """
    ks = (key0, key1, key0 ^ key1 ^ _PARITY)
    x0 = (ctr0 + ks[0]) & _MASK32
    x1 = (ctr1 + ks[1]) & _MASK32
    for group in range(5):  # 5 x 4 rounds, each group followed by a key injection
        for r in _ROTATIONS[group % 2]:
            x0 = (x0 + x1) & _MASK32
            x1 = _rotl32(x1, r) ^ x0
        x0 = (x0 + ks[(group + 1) % 3]) & _MASK32
        x1 = (x1 + ks[(group + 2) % 3] + (group + 1)) & _MASK32
    return x0, x1


def standard_normal_pairs(seeds: Tensor, n: int, *, stream: int = 0,
                          dtype: torch.dtype = torch.float64) -> tuple[Tensor, Tensor]:
    """Two independent standard normal arrays ``(A, B)`` of shape ``(..., n)`` per seed.

    Counter ``k = 0 .. n-1`` (and ``stream``) under the key ``seed`` of :func:`threefry2x32`
    gives two uniform words, ``U = (w + 1/2) / 2³²`` in (0, 1), turned into a pair of normals
    by the Box-Muller transform, ``sqrt(-2 ln U_1) (cos 2π U_2, sin 2π U_2)``, with ``ln U_1``
    taken as ``log1p(-(1 - U_1))`` above 1/2 (``1 - U_1`` is exact there, so float32 loses no
    precision near ``U_1 = 1``). Element ``[..., k]`` depends only on its seed, ``k`` and
    ``stream``.

    Parameters
    ----------
    seeds : Tensor of int64, shape (...)
        Non-negative seeds (the key's two words are the seed's low and high 32 bits).
    n : int
        Numbers per seed.
    stream : int
        A second counter word in ``[0, 2³²)``: independent streams for the same seeds.
    dtype : torch.dtype
        float32 or float64.

    Returns
    -------
    (A, B) : tuple of Tensor, each (..., n), on the seeds' device
    """
    k = torch.arange(n, dtype=torch.int64, device=seeds.device)
    s = seeds.unsqueeze(-1)
    w0, w1 = threefry2x32(s & _MASK32, s >> 32, k, torch.full_like(k, stream))
    scale = 2.0 ** -32
    u1 = (w0.to(dtype) + 0.5) * scale
    u2 = (w1.to(dtype) + 0.5) * scale
    upper = w0 >= 2**31
    rest = ((2**32 - w0).to(dtype) - 0.5) * scale  # 1 - U_1, exact where U_1 >= 1/2
    log_u1 = torch.where(upper, torch.log1p(-rest), torch.log(u1))
    r = torch.sqrt(-2.0 * log_u1)
    phase = (2.0 * math.pi) * u2
    return r * torch.cos(phase), r * torch.sin(phase)


# ------------------------------------------------------------------------- the spectrum
class SynthesisGrid(NamedTuple):
    """The frequency lines of a record (see :meth:`Turbulence.grid`)."""

    #: samples of the record, ``N``
    n_samples: int
    #: sample spacing [s]
    dt: float
    #: line spacing ``Δf = 1 / (N dt)`` [Hz]
    df: float
    #: number of lines ``K = ceil(N/2) - 1`` (every line below the Nyquist frequency)
    n_lines: int

    @property
    def band(self) -> tuple[float, float]:
        """``(Δf/2, (K + 1/2) Δf)`` [Hz]: the part of the spectrum the series holds."""
        return 0.5 * self.df, (self.n_lines + 0.5) * self.df


@dataclass(frozen=True)
class Turbulence:
    """Longitudinal turbulence at hub height (IEC 61400-1; see the module docstring).

    Attributes
    ----------
    v_mean : float
        Mean wind speed ``V_mean`` [m/s], finite and positive.
    ti : float
        Turbulence intensity ``σ / V_mean``, in (0, 1] (IEC class B at 15 m/s: about 0.16;
        :meth:`iec_ntm` takes it from the normal turbulence model).
    z_hub : float
        Hub height [m] (fixes ``Λ_1`` and ``L``): finite and positive.
    spectrum : str
        ``"kaimal"`` (default) or ``"von_karman"``.
    length_scale : float or None
        Integral scale ``L`` [m] overriding the standard's (:func:`integral_scale`).

    Raises
    ------
    ValueError
        A field outside its range, naming it (a non-positive mean speed, ``ti <= 0`` or
        ``ti > 1``, a non-finite value, an unknown spectrum); ``ParameterTypeError`` (a
        ``TypeError`` and ``ValueError``) for a non-number.

    Examples
    --------
    >>> turb = Turbulence(v_mean=15.0, ti=0.12)
    >>> round(turb.sigma, 12), round(turb.integral_length, 6)
    (1.8, 340.2)
    >>> u = turb.series([1, 2, 3], duration=60.0, dt=0.1)
    >>> tuple(u.shape), u.dtype
    ((3, 600), torch.float64)
    """

    v_mean: float
    ti: float
    z_hub: float = 90.0
    spectrum: str = "kaimal"
    length_scale: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "v_mean", real_in_range(self.v_mean, "Turbulence.v_mean", 0.0,
                                                         None, low_open=True))
        object.__setattr__(self, "ti", real_in_range(self.ti, "Turbulence.ti", 0.0, 1.0,
                                                     low_open=True))
        object.__setattr__(self, "z_hub", real_in_range(self.z_hub, "Turbulence.z_hub", 0.0,
                                                        None, low_open=True))
        object.__setattr__(self, "spectrum", _spectrum(self.spectrum, "Turbulence.spectrum"))
        if self.length_scale is not None:
            object.__setattr__(self, "length_scale", real_in_range(
                self.length_scale, "Turbulence.length_scale", 0.0, None, low_open=True))

    @classmethod
    def iec_ntm(cls, v_hub: float, i_ref: float | str = "B", **kwargs) -> Turbulence:
        """The normal turbulence model of IEC 61400-1: ``ti = σ_1 / V_hub`` with
        :func:`ntm_sigma`; ``kwargs`` are the other fields.

        Examples
        --------
        >>> round(Turbulence.iec_ntm(15.0, "B").ti, 6)
        0.157267
        """
        return cls(v_mean=v_hub, ti=ntm_sigma(v_hub, i_ref) / float(v_hub), **kwargs)

    @property
    def sigma(self) -> float:
        """Standard deviation ``σ = ti · v_mean`` [m/s]."""
        return self.ti * self.v_mean

    @property
    def integral_length(self) -> float:
        """The integral scale ``L`` [m] in use (``length_scale`` or the standard's)."""
        if self.length_scale is not None:
            return self.length_scale
        return integral_scale(self.z_hub, self.spectrum)

    def psd(self, f: Tensor) -> Tensor:
        """One-sided power spectral density ``S_u(f)`` [(m/s)²/Hz] at frequencies ``f`` [Hz].

        Parameters
        ----------
        f : Tensor, shape (...)
            Non-negative frequencies (float32 or float64; the result has their dtype and
            device).

        Returns
        -------
        Tensor, shape (...)
        """
        a = self.integral_length / self.v_mean  # L / V [s]
        s0 = 4.0 * self.sigma**2 * a
        if self.spectrum == "kaimal":
            return s0 * torch.pow(1.0 + (6.0 * a) * f, -5.0 / 3.0)
        return s0 * torch.pow(1.0 + 70.8 * (a * f) ** 2, -5.0 / 6.0)

    def grid(self, duration: float, dt: float) -> SynthesisGrid:
        """The frequency lines of a record of ``duration`` [s] sampled at ``dt`` [s].

        Raises
        ------
        ValueError
            ``dt`` or ``duration`` not finite and positive, ``duration`` not a whole number of
            steps ``dt`` (within 1e-9 relative), or shorter than 4 steps (no line below the
            Nyquist frequency would remain).
        """
        dt = real_in_range(dt, "dt", 0.0, None, low_open=True)
        duration = real_in_range(duration, "duration", 0.0, None, low_open=True)
        ratio = duration / dt
        n = round(ratio)
        if abs(ratio - n) > 1e-9 * ratio:
            raise ValueError(f"duration must be a whole number of steps dt: duration={duration!r}"
                             f" s, dt={dt!r} s give {ratio:.12g} steps")
        if n < 4:
            raise ValueError(f"duration = {duration!r} s is too short: it holds {n} steps of "
                             f"dt = {dt!r} s, at least 4 are needed for one frequency line below "
                             "the Nyquist frequency (a record should span many L / V_mean = "
                             f"{self.integral_length / self.v_mean:.3g} s)")
        return SynthesisGrid(n_samples=n, dt=dt, df=1.0 / (n * dt), n_lines=(n + 1) // 2 - 1)

    def line_variances(self, duration: float, dt: float, *, dtype: torch.dtype = torch.float64,
                       device: torch.device | str | None = None) -> Tensor:
        """``σ_k²`` [(m/s)²], shape (K,): the spectrum integrated over each line's cell
        ``[f_k - Δf/2, f_k + Δf/2]`` by Gauss-Legendre quadrature (arguments as
        :meth:`grid`)."""
        g = self.grid(duration, dt)
        nodes, weights = (torch.as_tensor(a, dtype=_float_dtype(dtype), device=device)
                          for a in np.polynomial.legendre.leggauss(_QUADRATURE_NODES))
        centres = torch.arange(1, g.n_lines + 1, dtype=nodes.dtype, device=nodes.device) * g.df
        f = centres.unsqueeze(-1) + (0.5 * g.df) * nodes  # (K, nodes)
        return (self.psd(f) * weights).sum(-1) * (0.5 * g.df)

    def band_variance(self, duration: float, dt: float) -> float:
        """The variance [(m/s)²] a synthesised record holds in expectation (exactly, with
        ``random_amplitudes=False``): the spectrum integrated over the record's band
        ``[Δf/2, (K + 1/2) Δf]`` (:attr:`SynthesisGrid.band`); at most ``σ²``."""
        return float(self.line_variances(duration, dt).sum())

    def series(self, seeds: int | Sequence[int] | Tensor | np.ndarray, duration: float,
               dt: float, *, random_amplitudes: bool = True,
               dtype: torch.dtype = torch.float64,
               device: torch.device | str | None = None) -> Tensor:
        """Turbulence deviations ``u(t_n)`` [m/s] at ``t_n = n dt``, ``n = 0 .. N-1``.

        Parameters
        ----------
        seeds : int, sequence of int or integer Tensor/array of shape (...)
            One series per seed, each independent of the others in the batch; non-negative
            and below 2⁶³.
        duration, dt : float
            Record length ``T = N dt`` and step [s] (see :meth:`grid`); the series is
            periodic with period ``T``.
        random_amplitudes : bool
            Gaussian line amplitudes (default; a Gaussian process) or a fixed amplitude with a
            random phase (every realisation then holds exactly :meth:`band_variance`).
        dtype : torch.dtype
            float32 or float64.
        device : torch.device, str or None
            Where the series is made (default: the seeds' device, CPU for Python ints).

        Returns
        -------
        Tensor, shape (..., N)
            Zero-mean deviations from ``v_mean`` (``seeds``' shape, then time).

        Raises
        ------
        ValueError
            Bad ``duration``/``dt`` (see :meth:`grid`), a negative or too large seed, an
            empty batch; ``TypeError`` for seeds that are not integers, a dtype other than
            float32/float64 or a non-bool ``random_amplitudes``.
        """
        if not isinstance(random_amplitudes, bool):
            raise TypeError(f"random_amplitudes must be a bool, got "
                            f"{type(random_amplitudes).__name__}")
        dtype = _float_dtype(dtype)
        seed_t = _seeds(seeds, device)
        g = self.grid(duration, dt)
        var = self.line_variances(duration, dt, dtype=dtype, device=seed_t.device)
        a, b = standard_normal_pairs(seed_t, g.n_lines, dtype=dtype)
        if not random_amplitudes:  # the phase alone: A² + B² = 2
            norm = torch.sqrt(2.0 / (a * a + b * b))
            a, b = a * norm, b * norm
        # X_k = (N/2) σ_k (A_k - i B_k) on lines 1..K; irfft gives Σ σ_k (A cos + B sin)
        amp = torch.sqrt(var) * (0.5 * g.n_samples)
        spec = torch.zeros(*seed_t.shape, g.n_samples // 2 + 1,
                           dtype=torch.complex64 if dtype == torch.float32 else torch.complex128,
                           device=seed_t.device)
        spec[..., 1:g.n_lines + 1] = torch.complex(amp * a, -(amp * b))
        u = torch.fft.irfft(spec, n=g.n_samples, dim=-1)
        logger.debug("turbulence: %d series of %d samples (dt = %g s, %d lines, band %.4g-%.4g "
                     "Hz)", seed_t.numel(), g.n_samples, g.dt, g.n_lines, *g.band)
        return u

    def disturbances(self, seeds: int | Sequence[int] | Tensor | np.ndarray, duration: float,
                     dt: float, *, t_start: float = 0.0, base: Disturbance | None = None,
                     random_amplitudes: bool = True) -> list[Disturbance]:
        """One :class:`~powersys.simulate.Disturbance` per seed with the turbulence as its
        ``wind_series``, for a Monte Carlo run in one :func:`powersys.simulate` call.

        The series of :meth:`series` starts at ``t_start`` and covers ``[t_start, t_start +
        duration]`` (its first sample is repeated at the end: the periodic continuation);
        ``simulate`` interpolates it linearly between the samples (so the lines near the
        Nyquist frequency are attenuated, by up to ``2/π`` in amplitude: take ``dt`` well
        below the time scales of interest) and holds its last value afterwards. The operating
        point's wind speed must be ``v_mean``: the series is a deviation from it.

        Parameters
        ----------
        seeds : int, sequence of int or 1-D integer Tensor/array
            S seeds (an int: S = 1); the list has one disturbance per seed, in order.
        duration, dt : float
            As :meth:`series`.
        t_start : float
            Time [s] of the first sample, >= 0.
        base : Disturbance, optional
            Other parts (a fault, a P_m step, ...) every returned disturbance keeps; it must
            have no ``wind_series`` of its own.
        random_amplitudes : bool
            As :meth:`series`.

        Returns
        -------
        list of S Disturbance
            Named ``"<base.name or 'turbulence'> seed <s>"``; pass the list to ``simulate``
            (a trailing batch axis of length S, so operating points need a trailing axis of
            length 1: ``operating_point(..., P=P[:, None])``).

        Raises
        ------
        ValueError
            Seeds not one-dimensional, ``t_start`` negative or not finite, ``base`` with a
            ``wind_series``, and as :meth:`series`; ``TypeError`` for a ``base`` that is not a
            Disturbance.
        """
        t0 = real_in_range(t_start, "t_start", 0.0, None)
        if base is None:
            base = Disturbance()
        if not isinstance(base, Disturbance):
            raise TypeError(f"base must be a powersys.Disturbance, got {type(base).__name__}")
        if base.wind_series is not None:
            raise ValueError("base must have no wind_series: the turbulence is the series")
        seed_t = _seeds(seeds, "cpu")
        if seed_t.ndim == 0:
            seed_t = seed_t.reshape(1)
        if seed_t.ndim != 1:
            raise ValueError(f"seeds must be one-dimensional for disturbances (one per seed), "
                             f"got shape {tuple(seed_t.shape)}")
        u = self.series(seed_t, duration, dt, random_amplitudes=random_amplitudes)
        values = torch.cat([u, u[:, :1]], dim=-1).numpy()
        times = t0 + np.arange(values.shape[-1]) * self.grid(duration, dt).dt
        label = base.name or "turbulence"
        return [replace(base, wind_series=(times, row), name=f"{label} seed {s}")
                for s, row in zip(seed_t.tolist(), values, strict=True)]


def _spectrum(spectrum, name: str = "spectrum") -> str:
    if not isinstance(spectrum, str) or spectrum not in SPECTRA:
        raise ValueError(f"{name} must be one of {SPECTRA}, got {spectrum!r}")
    return spectrum


def _float_dtype(dtype) -> torch.dtype:
    if dtype not in _FLOAT_DTYPES:
        raise TypeError(f"dtype must be torch.float32 or torch.float64, got {dtype!r}")
    return dtype


def _seeds(seeds, device) -> Tensor:
    """``seeds`` as an int64 tensor (non-negative, on ``device`` or the seeds' own)."""
    if isinstance(seeds, Tensor):
        if seeds.dtype == torch.bool or seeds.is_floating_point() or seeds.is_complex():
            raise TypeError(f"seeds must be integers, got a tensor of dtype {seeds.dtype}")
        out = seeds.to(dtype=torch.int64, device=device if device is not None else seeds.device)
    else:
        if isinstance(seeds, (int, np.integer)) and not isinstance(seeds, (bool, np.bool_)):
            seeds = integer(seeds, "seeds", 0, 2**63 - 1)
        try:
            arr = np.asarray(seeds)
        except (TypeError, ValueError, OverflowError):
            raise TypeError(f"seeds must be an integer or a sequence of integers, got "
                            f"{seeds!r:.80}") from None
        if arr.size == 0:
            raise ValueError("seeds must hold at least one seed")
        if arr.dtype.kind not in "iu" or arr.dtype == np.bool_:
            raise TypeError(f"seeds must be an integer or a sequence of integers, got "
                            f"{seeds!r:.80}")
        if arr.dtype.kind == "u" and arr.size and int(arr.max()) > 2**63 - 1:
            raise ValueError("seeds must be below 2**63")
        out = torch.as_tensor(arr.astype(np.int64), device=device)
    if out.numel() == 0:
        raise ValueError("seeds must hold at least one seed")
    if bool((out < 0).any()):
        raise ValueError(f"seeds must be non-negative, got {out[out < 0][:5].tolist()}")
    return out


# ------------------------------------------------------------------------- Monte Carlo
@dataclass(frozen=True)
class MonteCarloSummary:
    """Median and a quantile band of per-seed values (see :func:`monte_carlo_summary`).

    Attributes
    ----------
    median, low, high : Tensor, shape (...)
        The median and the ``quantiles[0]`` and ``quantiles[1]`` quantiles over the seeds.
    n : Tensor of int64, shape (...)
        How many seeds gave a value (NaN entries are missing ones).
    quantiles : (float, float)
        The band's probabilities (default 5 % and 95 %).
    """

    median: Tensor
    low: Tensor
    high: Tensor
    n: Tensor
    quantiles: tuple[float, float] = (0.05, 0.95)

    def as_dict(self) -> dict[str, object]:
        """``{"median", "q05", "q95" (named by the quantiles), "n"}``: floats for a 0-d
        summary, nested lists otherwise."""
        lo, hi = (f"q{100 * q:02g}" for q in self.quantiles)
        return {"median": self.median.tolist(), lo: self.low.tolist(), hi: self.high.tolist(),
                "n": self.n.tolist()}

    def table(self, labels: Sequence[str] | None = None, precision: int = 4) -> str:
        """A plain-text table, one row per element (``labels`` in the flattened order).

        Raises
        ------
        ValueError
            ``labels`` of another length than the number of elements.
        """
        med, lo, hi, n = (t.reshape(-1).tolist() for t in (self.median, self.low, self.high,
                                                            self.n))
        if labels is None:
            labels = [str(i) for i in range(len(med))] if self.median.ndim else ["value"]
        labels = list(labels)
        if len(labels) != len(med):
            raise ValueError(f"labels must have {len(med)} entries, got {len(labels)}")
        q_lo, q_hi = (f"{100 * q:g} %" for q in self.quantiles)
        width = max(len(s) for s in labels + ["metric"])
        rows = [f"{'metric':<{width}}  {'median':>12}  {q_lo:>12}  {q_hi:>12}  {'n':>6}"]
        rows += [f"{lab:<{width}}  {m:>12.{precision}g}  {a:>12.{precision}g}  "
                 f"{b:>12.{precision}g}  {c:>6d}"
                 for lab, m, a, b, c in zip(labels, med, lo, hi, n, strict=True)]
        return "\n".join(rows)


def monte_carlo_summary(values: Tensor, dim: int = 0,
                        quantiles: tuple[float, float] = (0.05, 0.95)) -> MonteCarloSummary:
    """Median and quantile band of per-seed metric values along the seed axis ``dim``.

    Linear interpolation between order statistics (``torch.nanquantile``; NumPy's default,
    Hyndman & Fan type 7). NaN marks a missing value (e.g. a metric masked where the run
    diverged: ``values.masked_fill(result.diverged, float("nan"))``); it is left out and
    counted in ``n``.

    Parameters
    ----------
    values : Tensor, shape (..., n_seeds, ...)
        Floating point.
    dim : int
        The seed axis.
    quantiles : (float, float)
        Lower and upper probabilities, ``0 <= low < 0.5 < high <= 1``.

    Returns
    -------
    MonteCarloSummary
        Tensors with ``values``' shape less ``dim``.

    Raises
    ------
    ValueError
        Infinite values (mask them with NaN), an empty seed axis, bad ``quantiles``;
        ``TypeError`` for non-floating values; ``IndexError`` for a ``dim`` out of range.

    Examples
    --------
    >>> s = monte_carlo_summary(torch.arange(1.0, 102.0))
    >>> s.as_dict()
    {'median': 51.0, 'q05': 6.0, 'q95': 96.0, 'n': 101}
    """
    if not isinstance(values, Tensor) or not values.is_floating_point():
        raise TypeError("values must be a floating-point tensor, got "
                        f"{getattr(values, 'dtype', type(values).__name__)}")
    if values.ndim == 0 or values.shape[dim] == 0:
        raise ValueError(f"values must have a non-empty seed axis dim={dim}, got shape "
                         f"{tuple(values.shape)}")
    if bool(torch.isinf(values).any()):
        raise ValueError("values must be finite or NaN (missing); mask infinite entries "
                         "with NaN and report their count separately")
    try:
        lo_q, hi_q = (float(q) for q in quantiles)
    except (TypeError, ValueError):
        raise ValueError(f"quantiles must be two probabilities, got {quantiles!r}") from None
    if not 0.0 <= lo_q < 0.5 < hi_q <= 1.0:
        raise ValueError(f"quantiles must satisfy 0 <= low < 0.5 < high <= 1, got {quantiles!r}")
    q = torch.tensor([0.5, lo_q, hi_q], dtype=values.dtype, device=values.device)
    med, lo, hi = torch.nanquantile(values, q, dim=dim)
    n = (~torch.isnan(values)).sum(dim)
    return MonteCarloSummary(median=med, low=lo, high=hi, n=n, quantiles=(lo_q, hi_q))
