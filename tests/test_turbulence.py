"""Stochastic wind (powersys.turbulence) against independent references.

References: the closed form of the Kaimal spectrum's integral and scipy.integrate.quad over the
synthesised band (the IEC 61400-1 spectra written out again here in NumPy), the sample variance
and the averaged periodogram (numpy.fft) over many seeds with tolerances from the number of
samples (the variance of each frequency line is known: ``σ_k²`` times an exponential variable of
mean 1), Random123's known answers of Threefry-2x32-20, scipy's Kolmogorov-Smirnov test, NumPy's
percentiles, and per-seed simulations for the batched one.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import integrate, special, stats

from powersys import ClosedLoop, Disturbance, SCIGFarm, StudyCase, operating_point, simulate
from powersys.turbulence import (
    TURBULENCE_CLASSES,
    MonteCarloSummary,
    Turbulence,
    integral_scale,
    monte_carlo_summary,
    ntm_sigma,
    standard_normal_pairs,
    threefry2x32,
    turbulence_scale_parameter,
)

TURB = Turbulence(v_mean=15.0, ti=0.14)  # hub 90 m: L = 340.2 m


def kaimal_np(f, v, sigma, L):
    """IEC 61400-1's Kaimal spectrum S_u(f) = 4 σ² (L/V) / (1 + 6 f L/V)^(5/3)."""
    a = L / v
    return 4.0 * sigma**2 * a / (1.0 + 6.0 * a * np.asarray(f, float)) ** (5.0 / 3.0)


def von_karman_np(f, v, sigma, L):
    a = L / v
    return 4.0 * sigma**2 * a / (1.0 + 70.8 * (a * np.asarray(f, float)) ** 2) ** (5.0 / 6.0)


def kaimal_cells(turb, duration, dt):
    """σ_k² of the lines k = 1..K in closed form: σ² [(1 + 6a f_lo)^(-2/3) - (1 + 6a f_hi)^(-2/3)]
    over the cell [f_k - Δf/2, f_k + Δf/2], a = L / V."""
    n = round(duration / dt)
    df = 1.0 / (n * dt)
    k = np.arange(1, (n + 1) // 2)
    a = turb.integral_length / turb.v_mean
    cdf = lambda f: (1.0 + 6.0 * a * f) ** (-2.0 / 3.0)  # noqa: E731
    return turb.sigma**2 * (cdf((k - 0.5) * df) - cdf((k + 0.5) * df)), df, n


def quad_band(fun, lo, hi):
    """∫ fun over [lo, hi] by adaptive quadrature on log-spaced pieces (to ~1e-12)."""
    edges = np.geomspace(lo, hi, 60)
    return sum(integrate.quad(fun, a, b, epsabs=0.0, epsrel=1e-12, limit=200)[0]
               for a, b in zip(edges[:-1], edges[1:], strict=True))


# ---------------------------------------------------------------------------------------------
# the standard's parameters and spectra
# ---------------------------------------------------------------------------------------------


def test_iec_parameters():
    assert turbulence_scale_parameter(40.0) == pytest.approx(28.0)
    assert turbulence_scale_parameter(60.0) == pytest.approx(42.0)
    assert turbulence_scale_parameter(120.0) == 42.0
    assert integral_scale(90.0) == pytest.approx(340.2, rel=1e-14)
    assert integral_scale(30.0) == pytest.approx(8.1 * 21.0, rel=1e-14)
    assert integral_scale(90.0, "von_karman") == pytest.approx(147.0, rel=1e-14)
    assert TURBULENCE_CLASSES == {"A+": 0.18, "A": 0.16, "B": 0.14, "C": 0.12}
    assert ntm_sigma(10.0, "C") == pytest.approx(0.12 * (7.5 + 5.6), rel=1e-14)
    assert ntm_sigma(10.0, 0.12) == ntm_sigma(10.0, "C")
    ntm = Turbulence.iec_ntm(12.0, "A", z_hub=50.0)
    assert ntm.sigma == pytest.approx(0.16 * (9.0 + 5.6), rel=1e-14)
    assert ntm.integral_length == pytest.approx(8.1 * 35.0, rel=1e-14)
    assert TURB.sigma == pytest.approx(2.1, rel=1e-14)
    assert Turbulence(15.0, 0.1, length_scale=200.0).integral_length == 200.0


@settings(max_examples=25, deadline=None)
@given(v=st.floats(3.0, 30.0), ti=st.floats(0.02, 0.5), z=st.floats(10.0, 150.0))
def test_the_spectra_are_the_iec_forms_and_hold_the_variance(v, ti, z):
    kaimal = Turbulence(v, ti, z_hub=z)
    vk = Turbulence(v, ti, z_hub=z, spectrum="von_karman")
    f = np.geomspace(1e-4, 10.0, 50)
    ft = torch.tensor(f, dtype=torch.float64)
    sigma = ti * v
    np.testing.assert_allclose(kaimal.psd(ft).numpy(),
                               kaimal_np(f, v, sigma, kaimal.integral_length), rtol=1e-12)
    np.testing.assert_allclose(vk.psd(ft).numpy(),
                               von_karman_np(f, v, sigma, vk.integral_length), rtol=1e-12)
    # ∫_0^∞ S df: σ² for Kaimal; for the von Kármán form with its 70.8
    # (4 / sqrt(70.8)) ∫_0^∞ (1 + x²)^(-5/6) dx σ² = (4 / sqrt(70.8)) sqrt(π) Γ(1/3) / (2 Γ(5/6)) σ²
    fun = lambda g: float(kaimal.psd(torch.tensor(g, dtype=torch.float64)))  # noqa: E731
    total = integrate.quad(fun, 0.0, np.inf, epsrel=1e-10, limit=500)[0]
    assert total == pytest.approx(sigma**2, rel=1e-7)
    fun = lambda g: float(vk.psd(torch.tensor(g, dtype=torch.float64)))  # noqa: E731
    total = integrate.quad(fun, 0.0, np.inf, epsrel=1e-10, limit=500)[0]
    held = 4.0 / math.sqrt(70.8) * math.sqrt(math.pi) * special.gamma(1 / 3) / (
        2.0 * special.gamma(5 / 6))
    assert held == pytest.approx(0.99986, abs=1e-5)
    assert total == pytest.approx(held * sigma**2, rel=1e-7)


@pytest.mark.parametrize("spectrum", ["kaimal", "von_karman"])
@pytest.mark.parametrize("duration, dt", [(600.0, 0.1), (60.0, 0.05), (3.0, 0.5), (2.2, 0.2)])
def test_band_variance_is_the_spectrum_over_the_band(spectrum, duration, dt):
    turb = Turbulence(12.0, 0.15, spectrum=spectrum)
    g = turb.grid(duration, dt)
    n = round(duration / dt)
    assert g.n_samples == n and g.df == pytest.approx(1.0 / duration, rel=1e-12)
    assert g.n_lines == math.ceil(n / 2) - 1 and g.n_lines * g.df < 0.5 / dt
    ref = kaimal_np if spectrum == "kaimal" else von_karman_np
    band = quad_band(lambda f: float(ref(f, 12.0, 1.8, turb.integral_length)), *g.band)
    assert turb.band_variance(duration, dt) == pytest.approx(band, rel=1e-10)
    assert turb.band_variance(duration, dt) < turb.sigma**2
    if spectrum == "kaimal":
        cells, _, _ = kaimal_cells(turb, duration, dt)
        np.testing.assert_allclose(turb.line_variances(duration, dt).numpy(), cells,
                                   rtol=1e-10)


# ---------------------------------------------------------------------------------------------
# random numbers
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("key, counter, expected", [
    ((0, 0), (0, 0), (0x6B200159, 0x99BA4EFE)),
    ((0xFFFFFFFF, 0xFFFFFFFF), (0xFFFFFFFF, 0xFFFFFFFF), (0x1CB996FC, 0xBB002BE7)),
    ((0x13198A2E, 0x03707344), (0x243F6A88, 0x85A308D3), (0xC4923A9C, 0x483DF7A0)),
])
def test_threefry_gives_random123s_known_answers(key, counter, expected):
    words = [torch.tensor([v]) for v in (*key, *counter)]
    assert tuple(int(x) for x in threefry2x32(*words)) == expected


def test_normals_are_standard_and_independent():
    a, b = standard_normal_pairs(torch.arange(20), 5000)
    x = torch.cat([a.reshape(-1), b.reshape(-1)]).numpy()
    assert stats.kstest(x, "norm").pvalue > 1e-3
    n = a.numel()
    bound = 4.0 / math.sqrt(n)  # 4 standard errors of a correlation of independent normals
    assert abs(float((a * b).mean())) < bound
    assert abs(float((a[:-1] * a[1:]).mean())) < bound  # neighbouring seeds
    assert abs(float((a[:, :-1] * a[:, 1:]).mean())) < bound  # neighbouring lines
    # the same numbers in float32, to its rounding
    a32, _ = standard_normal_pairs(torch.arange(20), 5000, dtype=torch.float32)
    torch.testing.assert_close(a32.double(), a, rtol=1e-5, atol=1e-5)
    other, _ = standard_normal_pairs(torch.arange(20), 5000, stream=1)
    assert abs(float((other * a).mean())) < bound


# ---------------------------------------------------------------------------------------------
# the synthesised series: variance, spectrum, mean
# ---------------------------------------------------------------------------------------------

N_SEEDS = 400


@pytest.fixture(scope="module")
def many():
    duration, dt = 600.0, 0.1
    return TURB.series(torch.arange(N_SEEDS), duration, dt).numpy(), duration, dt


def test_sample_variance_over_seeds_is_the_band_integral(many):
    u, duration, dt = many
    cells, df, n = kaimal_cells(TURB, duration, dt)
    band = quad_band(lambda f: float(kaimal_np(f, 15.0, 2.1, 340.2)), 0.5 * df,
                     (len(cells) + 0.5) * df)
    var = u.var(axis=-1)  # per seed, over the record: Σ_k σ_k² E_k with E_k ~ Exp(1)
    # the mean of N_SEEDS such sums: standard error sqrt(Σ σ_k⁴ / N_SEEDS)
    se = math.sqrt((cells**2).sum() / N_SEEDS)
    assert abs(var.mean() - band) < 4.0 * se
    assert 4.0 * se < 0.06 * band  # a test that could fail: the band is 8 % below σ²
    assert band < 0.93 * TURB.sigma**2
    # the spread of the per-seed variance is that of the model too (its variance Σ σ_k⁴)
    assert var.std() == pytest.approx(math.sqrt((cells**2).sum()), rel=0.25)


def test_averaged_periodogram_follows_the_spectrum_in_bands(many):
    u, duration, dt = many
    cells, df, n = kaimal_cells(TURB, duration, dt)
    spectrum = np.fft.rfft(u, axis=-1)
    periodogram = 2.0 * np.abs(spectrum) ** 2 * dt / n  # one-sided PSD estimate [(m/s)²/Hz]
    assert np.abs(spectrum[:, 0]).max() < 1e-9 * n and np.abs(spectrum[:, n // 2]).max() < 1e-9 * n
    edges = np.unique(np.geomspace(1, len(cells) + 1, 12).astype(int))
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        lines = np.arange(lo, hi)
        estimate = periodogram[:, lines].mean()
        # the band's spectrum: its integral over the lines' cells per unit frequency
        ref = quad_band(lambda f: float(kaimal_np(f, 15.0, 2.1, 340.2)), (lo - 0.5) * df,
                        (hi - 0.5) * df) / (len(lines) * df)
        se = math.sqrt((cells[lines - 1] ** 2).sum() / N_SEEDS) / (len(lines) * df)
        assert abs(estimate - ref) < 4.5 * se, (lo, hi, estimate, ref, se)


def test_the_mean_is_v_mean(many):
    u, duration, dt = many
    band = TURB.band_variance(duration, dt)
    # no line at f = 0: every record has mean 0 to rounding
    assert np.abs(u.mean(axis=-1)).max() < 1e-12 * TURB.sigma
    # and the ensemble mean at each time is 0 within its standard error sqrt(band / N_SEEDS)
    assert np.abs(u.mean(axis=0)).max() < 5.0 * math.sqrt(band / N_SEEDS)
    d = TURB.disturbances([3], 60.0, 0.1)[0]
    v = TURB.v_mean + np.array(d.wind_series[1][:-1])
    assert v.mean() == pytest.approx(TURB.v_mean, abs=1e-12)


def test_random_phases_hold_the_band_variance_in_every_realisation():
    u = TURB.series([5, 6, 7], 120.0, 0.2, random_amplitudes=False)
    band = TURB.band_variance(120.0, 0.2)
    np.testing.assert_allclose(u.var(-1, unbiased=False).numpy(), band, rtol=1e-10)
    gaussian = TURB.series([5, 6, 7], 120.0, 0.2)
    assert float((gaussian.var(-1, unbiased=False) / band - 1.0).abs().max()) > 1e-3


# ---------------------------------------------------------------------------------------------
# reproducibility, batching, dtypes
# ---------------------------------------------------------------------------------------------


@settings(max_examples=20, deadline=None)
@given(seeds=st.lists(st.integers(0, 2**63 - 1), min_size=1, max_size=5, unique=True),
       data=st.data())
def test_a_seed_gives_its_series_whatever_the_batch(seeds, data):
    i = data.draw(st.integers(0, len(seeds) - 1))
    batch = TURB.series(seeds, 20.0, 0.1)
    assert batch.shape == (len(seeds), 200)
    alone = TURB.series(seeds[i], 20.0, 0.1)
    assert alone.shape == (200,)
    assert torch.equal(batch[i], alone)
    assert torch.equal(TURB.series(seeds, 20.0, 0.1), batch)  # and on every call


def test_different_seeds_differ_and_batches_keep_their_shape():
    u = TURB.series(torch.tensor([[1, 2], [3, 4]]), 60.0, 0.1)
    assert u.shape == (2, 2, 600)
    flat = u.reshape(4, 600)
    for i in range(4):
        for j in range(i):
            assert float((flat[i] - flat[j]).abs().max()) > 0.5 * TURB.sigma
    torch.testing.assert_close(TURB.series(np.array([4]), 60.0, 0.1)[0], u[1, 1], rtol=0, atol=0)


def test_float32_follows_float64_and_the_seeds_device():
    u64 = TURB.series([1, 2], 600.0, 0.1)
    u32 = TURB.series([1, 2], 600.0, 0.1, dtype=torch.float32)
    assert u32.dtype == torch.float32 and u64.dtype == torch.float64
    torch.testing.assert_close(u32.double(), u64, rtol=0, atol=2e-5 * TURB.sigma)
    seeds = torch.tensor([1, 2], device="cpu")
    assert TURB.series(seeds, 600.0, 0.1).device == seeds.device
    assert TURB.psd(torch.tensor([0.1], dtype=torch.float32)).dtype == torch.float32


# ---------------------------------------------------------------------------------------------
# simulation: disturbances, one batched call = per-seed calls
# ---------------------------------------------------------------------------------------------


def test_disturbances_carry_the_series_and_keep_the_base():
    base = Disturbance(fault_time=2.0, fault_duration=0.1, name="fault")
    ds = TURB.disturbances([7, 8], 30.0, 0.1, t_start=1.0, base=base)
    u = TURB.series([7, 8], 30.0, 0.1).numpy()
    assert [d.name for d in ds] == ["fault seed 7", "fault seed 8"]
    for d, row in zip(ds, u, strict=True):
        times, values = (np.array(a) for a in d.wind_series)
        np.testing.assert_allclose(times, 1.0 + 0.1 * np.arange(301), rtol=0, atol=1e-12)
        assert np.array_equal(values[:-1], row) and values[-1] == row[0]  # periodic end
        assert d.fault_time == 2.0 and d.fault_duration == 0.1
        t = torch.tensor(times[:5], dtype=torch.float64)
        assert np.array_equal(d.wind_deviation(t).numpy(), row[:5])
    assert TURB.disturbances(3, 30.0, 0.1)[0].name == "turbulence seed 3"


@pytest.mark.parametrize("case", [StudyCase(), StudyCase(wind=SCIGFarm())],
                         ids=["type3", "scig"])
def test_one_batched_simulate_equals_the_per_seed_runs(case):
    turb = Turbulence(v_mean=12.0, ti=0.15)
    seeds = [11, 12, 13]
    ds = turb.disturbances(seeds, 3.0, 0.05)
    loop = ClosedLoop(operating_point(case, P=torch.tensor([0.5, 0.7])[:, None], Vt=1.0,
                                      wind_speed=12.0))
    batched = simulate(loop, ds, t_end=3.0, dt=0.01)
    assert batched.x.shape[:3] == (2, 3, 301) and not batched.diverged.any()
    for i, d in enumerate(ds):
        alone = simulate(loop, d, t_end=3.0, dt=0.01)  # the same operating points, one seed
        torch.testing.assert_close(batched.x[:, i], alone.x[:, 0], rtol=0, atol=1e-12)
        torch.testing.assert_close(batched.P_farm[:, i], alone.P_farm[:, 0], rtol=0, atol=1e-12)
    # the turbulence moves the farm's power, differently for each seed
    spread = batched.P_farm[0].std(-1)
    assert float(spread.min()) > 1e-4
    assert float((batched.P_farm[0, 0] - batched.P_farm[0, 1]).abs().max()) > 1e-4


# ---------------------------------------------------------------------------------------------
# Monte Carlo summary
# ---------------------------------------------------------------------------------------------


def test_monte_carlo_summary_is_numpys_percentiles():
    rng = np.random.default_rng(0)
    values = rng.normal(size=(60, 3))
    values[[3, 17, 40], 1] = np.nan  # missing (e.g. diverged) runs
    s = monte_carlo_summary(torch.tensor(values))
    np.testing.assert_allclose(s.median.numpy(), np.nanmedian(values, axis=0), rtol=1e-13)
    np.testing.assert_allclose(s.low.numpy(), np.nanpercentile(values, 5, axis=0), rtol=1e-13)
    np.testing.assert_allclose(s.high.numpy(), np.nanpercentile(values, 95, axis=0), rtol=1e-13)
    assert s.n.tolist() == [60, 57, 60]
    d = s.as_dict()
    assert set(d) == {"median", "q05", "q95", "n"} and d["n"] == [60, 57, 60]
    table = s.table(["itae", "overshoot", "settling"])
    lines = table.splitlines()
    assert len(lines) == 4 and "median" in lines[0] and "95 %" in lines[0]
    assert lines[2].split()[0] == "overshoot" and lines[2].split()[-1] == "57"
    other = monte_carlo_summary(torch.tensor(values.T), dim=1, quantiles=(0.25, 0.75))
    np.testing.assert_allclose(other.low.numpy(), np.nanpercentile(values, 25, axis=0),
                               rtol=1e-13)
    assert set(other.as_dict()) == {"median", "q25", "q75", "n"}
    one = monte_carlo_summary(torch.tensor([3.0, 1.0, 2.0]))
    assert isinstance(one, MonteCarloSummary) and one.as_dict()["median"] == 2.0
    assert one.table().splitlines()[1].split()[0] == "value"


@pytest.mark.parametrize("values, kwargs, error", [
    (torch.tensor([1.0, math.inf]), {}, ValueError),
    (torch.tensor([1, 2]), {}, TypeError),
    (torch.zeros(0), {}, ValueError),
    (torch.tensor([1.0, 2.0]), {"quantiles": (0.6, 0.9)}, ValueError),
    (torch.tensor([1.0, 2.0]), {"quantiles": 0.5}, ValueError),
])
def test_monte_carlo_summary_refuses_bad_input(values, kwargs, error):
    with pytest.raises(error, match="values|quantiles"):
        monte_carlo_summary(values, **kwargs)


def test_table_labels_must_match():
    with pytest.raises(ValueError, match="labels"):
        monte_carlo_summary(torch.ones(4, 2)).table(["a"])


# ---------------------------------------------------------------------------------------------
# bad inputs
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("kwargs, name", [
    ({"v_mean": 0.0, "ti": 0.1}, "v_mean"),
    ({"v_mean": -5.0, "ti": 0.1}, "v_mean"),
    ({"v_mean": math.nan, "ti": 0.1}, "v_mean"),
    ({"v_mean": 12.0, "ti": 0.0}, "ti"),
    ({"v_mean": 12.0, "ti": -0.1}, "ti"),
    ({"v_mean": 12.0, "ti": 1.5}, "ti"),
    ({"v_mean": 12.0, "ti": math.inf}, "ti"),
    ({"v_mean": 12.0, "ti": 0.1, "z_hub": 0.0}, "z_hub"),
    ({"v_mean": 12.0, "ti": 0.1, "spectrum": "davenport"}, "spectrum"),
    ({"v_mean": 12.0, "ti": 0.1, "length_scale": -1.0}, "length_scale"),
    ({"v_mean": "12", "ti": 0.1}, "v_mean"),
    ({"v_mean": True, "ti": 0.1}, "v_mean"),
])
def test_bad_turbulence_raises_naming_the_field(kwargs, name):
    with pytest.raises(ValueError, match=name):
        Turbulence(**kwargs)


@pytest.mark.parametrize("duration, dt, match", [
    (60.0, 0.0, "dt"), (60.0, -0.1, "dt"), (60.0, math.nan, "dt"), (math.inf, 0.1, "duration"),
    (0.3, 0.1, "too short"), (60.05, 0.1, "whole number"), (-1.0, 0.1, "duration"),
])
def test_bad_record_raises_naming_the_argument(duration, dt, match):
    with pytest.raises(ValueError, match=match):
        TURB.series([1], duration, dt)


@pytest.mark.parametrize("seeds, error", [
    ([-1], ValueError), ([1.5], TypeError), (torch.tensor([1.0]), TypeError), (True, TypeError),
    ([], ValueError), ("1", TypeError), (2**63, ValueError), (torch.tensor([True]), TypeError),
])
def test_bad_seeds_raise(seeds, error):
    with pytest.raises(error, match="seeds"):
        TURB.series(seeds, 10.0, 0.1)


def test_other_bad_arguments_raise():
    with pytest.raises(TypeError, match="dtype"):
        TURB.series([1], 10.0, 0.1, dtype=torch.float16)
    with pytest.raises(TypeError, match="random_amplitudes"):
        TURB.series([1], 10.0, 0.1, random_amplitudes=1)
    with pytest.raises(ValueError, match="wind_series"):
        TURB.disturbances([1], 10.0, 0.1, base=Disturbance(wind_series=([0.0], [1.0])))
    with pytest.raises(TypeError, match="base"):
        TURB.disturbances([1], 10.0, 0.1, base="fault")
    with pytest.raises(ValueError, match="t_start"):
        TURB.disturbances([1], 10.0, 0.1, t_start=-1.0)
    with pytest.raises(ValueError, match="one-dimensional"):
        TURB.disturbances([[1, 2]], 10.0, 0.1)
    with pytest.raises(ValueError, match="i_ref"):
        ntm_sigma(12.0, "D")
    with pytest.raises(ValueError, match="i_ref"):
        ntm_sigma(12.0, 1.2)
    with pytest.raises(ValueError, match="z_hub"):
        turbulence_scale_parameter(-3.0)
