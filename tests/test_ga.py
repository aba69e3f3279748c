"""Tests of powersys.ga: convergence on test functions with known optima, the operators against
their published distributions, reproducibility, bounds, the digit encoding and input checks."""

from __future__ import annotations

import json
import logging
import math

import numpy as np
import pytest
import torch
from scipy import stats

from powersys import ga
from powersys.ga import _Rng, decode_digits, encode_digits, minimize


def sphere(x: torch.Tensor) -> torch.Tensor:
    return (x * x).sum(-1)


def rastrigin(x: torch.Tensor) -> torch.Tensor:
    return 10 * x.shape[-1] + (x * x - 10 * torch.cos(2 * math.pi * x)).sum(-1)


class Recorder:
    """Wraps an objective and keeps every population it is called with."""

    def __init__(self, fun):
        self.fun = fun
        self.calls: list[torch.Tensor] = []

    def __call__(self, x):
        self.calls.append(x.clone())
        return self.fun(x)


BOX3 = [(-5.0, 5.0)] * 3


# --------------------------------------------------------------------------------------------
# convergence (tolerances: see each test; each was checked on 20 seeds, not only the one here)
# --------------------------------------------------------------------------------------------


def test_sphere_converges():
    # f < 1e-4 means ||x|| < 0.01, 0.1 % of the range; seeds 0..19 give at most 3.4e-5
    res = minimize(sphere, BOX3, generations=100, seed=0)
    assert res.fun < 1e-4
    assert float(sphere(res.x)) == res.fun
    assert res.history["best"][-1] == pytest.approx(res.fun)


@pytest.mark.parametrize("n_vars", [2, 3, 5])
def test_rastrigin_finds_global_basin(n_vars):
    """Every local minimum of Rastrigin other than 0 has f >= 0.99 (one coordinate near +-1),
    so f < 0.1 means the global basin was found; inside it, with |x_i| <= 1/2,
    1 - cos(2 pi x) >= 8 x^2 gives f >= 81 sum x^2, so |x_i| <= sqrt(f / 81).
    Seeds 0..19 with this budget reach at most f = 0.023 in 5-D."""
    res = minimize(rastrigin, [(-5.12, 5.12)] * n_vars, pop_size=100, generations=200, seed=1)
    assert res.fun < 0.1
    assert float(res.x.abs().max()) <= math.sqrt(res.fun / 81)


def test_shifted_optimum_next_to_bounds():
    # optimum 0.05 % of the range inside the upper bound, 0.2 % above the lower, and one on it
    centre = torch.tensor([4.995, -4.98, 5.0], dtype=torch.float64)
    res = minimize(lambda x: sphere(x - centre), BOX3, generations=100, seed=0)
    assert res.fun < 1e-4
    assert torch.all((res.x - centre).abs() < 1e-2)


@pytest.mark.parametrize(
    "crossover, mutation", [("blend", "polynomial"), ("sbx", "gaussian"), ("blend", "gaussian")]
)
def test_other_real_operators_converge(crossover, mutation):
    res = minimize(
        sphere,
        BOX3,
        generations=100,
        seed=0,
        crossover=crossover,
        mutation=mutation,
        mutation_scale=0.02,
    )
    assert res.fun < 1e-3  # ||x|| < 0.032, 0.3 % of the range


def test_float32_run():
    # float32 changes the trajectory, not the budget needed: seeds 0..19 reach <= 5.4e-5 in
    # 150 generations (float64: <= 1.7e-5)
    res = minimize(sphere, BOX3, generations=150, seed=0, dtype=torch.float32)
    assert res.x.dtype == torch.float32 and res.population.dtype == torch.float32
    assert res.fitness.dtype == torch.float32
    assert res.fun < 1e-4


def test_x0_is_evaluated_in_generation_zero_and_kept_by_elitism():
    centre = torch.tensor([1.234, -0.5, 3.0], dtype=torch.float64)
    seen = {}

    def cb(gen, pop, fit):
        seen.setdefault(gen, pop.clone())

    res = minimize(lambda x: sphere(x - centre), BOX3, generations=5, x0=centre, callback=cb)
    assert torch.equal(seen[0][0], centre)
    assert res.fun == 0.0 and torch.equal(res.x, centre)
    for gen in range(1, 5):  # the elite row 0 is the unchanged x0
        assert torch.equal(seen[gen][0], centre)


# --------------------------------------------------------------------------------------------
# reproducibility, bounds, call pattern
# --------------------------------------------------------------------------------------------

CONFIGS = [
    {},
    {"crossover": "blend", "mutation": "gaussian"},
    {"encoding": "digits"},
    {"encoding": "digits", "crossover": "uniform"},
    {"encoding": "digits", "crossover": "two_point"},
]


@pytest.mark.parametrize("cfg", CONFIGS)
def test_same_seed_is_bitwise_identical_and_seeds_differ(cfg):
    runs = [minimize(rastrigin, BOX3, generations=15, seed=s, **cfg) for s in (3, 3, 4)]
    a, b, c = runs
    assert torch.equal(a.population, b.population) and torch.equal(a.fitness, b.fitness)
    assert torch.equal(a.x, b.x) and a.fun == b.fun and a.history == b.history
    assert not torch.equal(a.population, c.population)


@pytest.mark.parametrize("cfg", CONFIGS)
def test_every_evaluated_individual_is_within_bounds(cfg):
    bounds = [(-1.0, 0.3), (0.0, 1e-3), (-0.1, 0.3), (2.0, 7.0)]
    low = torch.tensor([b[0] for b in bounds], dtype=torch.float64)
    high = torch.tensor([b[1] for b in bounds], dtype=torch.float64)
    # optimum far outside the box pushes the population against the bounds
    target = torch.tensor([-3.0, 1.0, 5.0, 9.0], dtype=torch.float64)
    rec = Recorder(lambda x: sphere(x - target))
    minimize(rec, bounds, generations=30, seed=0, **cfg)
    allx = torch.stack(rec.calls)
    assert torch.all(allx >= low) and torch.all(allx <= high)
    # the run did press against the box: some individual came within 1 % of the range of each
    # bound nearest the target (clipping operators and the digit grid reach it exactly)
    corner = torch.tensor([-1.0, 1e-3, 0.3, 7.0], dtype=torch.float64)
    closest = ((allx - corner).abs() / (high - low)).flatten(0, 1).amin(0)
    assert torch.all(closest < 1e-2)


def test_fun_called_once_per_generation_with_whole_population():
    rec = Recorder(sphere)
    res = minimize(rec, [(-1, 1)] * 4, pop_size=17, generations=12, elitism=3)
    assert len(rec.calls) == 12 == res.generations
    assert all(x.shape == (17, 4) and x.dtype == torch.float64 for x in rec.calls)
    assert res.nfev == 17 * 12
    assert len(res.history["best"]) == len(res.history["mean"]) == 12
    # elitism >= 1 and a deterministic fun: the generation's best never gets worse
    best = res.history["best"]
    assert all(b1 <= b0 for b0, b1 in zip(best, best[1:], strict=False))
    for x, b, m in zip(rec.calls, best, res.history["mean"], strict=True):
        assert b == float(sphere(x).min()) and m == pytest.approx(float(sphere(x).mean()))


def test_callback_can_stop_and_result_serialises():
    res = minimize(sphere, BOX3, generations=50, callback=lambda g, p, f: g == 4)
    assert res.generations == 5 and res.nfev == 5 * 54
    d = json.loads(json.dumps(res.to_dict(), allow_nan=False))
    assert d["fun"] == res.fun and len(d["x"]) == 3 and len(d["population"]) == 54
    assert d["seed"] == 0 and d["history"]["best"] == res.history["best"]


def test_debug_log_line_per_generation_and_progress(caplog):
    with caplog.at_level(logging.DEBUG, logger="powersys.ga"):
        minimize(sphere, BOX3, generations=6, progress=True)
    assert sum("generation" in r.getMessage() for r in caplog.records) == 6


# --------------------------------------------------------------------------------------------
# non-finite fitness
# --------------------------------------------------------------------------------------------


def test_nan_fitness_is_worst_and_counted(caplog):
    def fun(x):  # undefined for x0 > 0 (e.g. an unstable design)
        f = sphere(x - 1.0)
        return torch.where(x[:, 0] > 0, torch.full_like(f, math.nan), f)

    with caplog.at_level(logging.WARNING, logger="powersys.ga"):
        res = minimize(fun, BOX3, generations=40, seed=0)
    assert res.n_nonfinite > 0 and sum(res.history["nonfinite"]) == res.n_nonfinite
    assert any("NaN/inf" in r.getMessage() for r in caplog.records)
    assert math.isfinite(res.fun) and res.x[0] <= 0
    assert all(math.isfinite(m) for m in res.history["mean"])
    assert torch.isinf(res.fitness[~torch.isfinite(fun(res.population))]).all()
    # constrained optimum: x0 = 0, others 1 -> f = 1
    assert res.fun < 1.0 + 1e-2


def test_all_nonfinite_first_generation_raises():
    with pytest.raises(RuntimeError, match="generation 0"):
        minimize(lambda x: torch.full((x.shape[0],), math.inf, dtype=x.dtype), BOX3)


# --------------------------------------------------------------------------------------------
# digit encoding
# --------------------------------------------------------------------------------------------


def test_digits_round_trip_and_chromosome_length():
    bounds = [(-5.0, 5.0), (0.01, 1.0), (0.0, 50.0)] * 3  # 9 variables, as in Table 1
    b = torch.tensor(bounds, dtype=torch.float64)
    gen = torch.Generator().manual_seed(0)
    x = b[:, 0] + (b[:, 1] - b[:, 0]) * torch.rand(1000, 9, generator=gen, dtype=torch.float64)
    genes = encode_digits(x, bounds, 3)
    assert genes.shape == (1000, 27) and genes.dtype == torch.long
    assert int(genes.min()) >= 0 and int(genes.max()) <= 9
    res = (b[:, 1] - b[:, 0]) / 999
    # nearest grid point: within half a grid step (plus rounding)
    assert torch.all((decode_digits(genes, bounds, 3) - x).abs() <= res / 2 * (1 + 1e-9))
    # genes -> value -> genes is the identity, and the grid end points are the bounds
    g = torch.randint(0, 10, (500, 27), generator=gen)
    assert torch.equal(encode_digits(decode_digits(g, bounds, 3), bounds, 3), g)
    ends = decode_digits(torch.tensor([[0] * 27, [9] * 27]), b, 3)
    assert torch.equal(ends, b.T)
    # value = low + (high - low) * int(genes) / 999 on an explicit example
    one = decode_digits(torch.tensor([4, 9, 9, 0, 0, 7, 9, 9, 9]), bounds[:3], 3, torch.float64)
    expect = torch.tensor([-5 + 10 * 499 / 999, 0.01 + 0.99 * 7 / 999, 50.0], dtype=torch.float64)
    torch.testing.assert_close(one, expect, rtol=0, atol=1e-14)


def test_digits_ga_finds_sphere_optimum_within_resolution():
    rec = Recorder(sphere)
    res = minimize(rec, BOX3, encoding="digits", generations=200, seed=0)
    assert res.genes is not None and res.genes.shape == (54, 9)
    step = 10 / 999  # the grid points nearest 0 are +-step/2; the test allows one step
    assert float(res.x.abs().max()) <= step
    # every evaluated individual is on the digit grid
    k = (torch.stack(rec.calls) + 5) / 10 * 999
    assert torch.allclose(k, k.round(), atol=1e-9)


# --------------------------------------------------------------------------------------------
# operators against their published distributions (fixed seeds; KS / chi-square at 0.1 %)
# --------------------------------------------------------------------------------------------


def _rng(seed=0):
    return _Rng(seed, torch.float64, torch.device("cpu"))


def test_sbx_spread_factor_follows_deb_agrawal_density():
    """Far from the bounds SBX keeps the pair's mean and its spread factor
    beta = |c2 - c1| / |p2 - p1| has CDF 0.5 beta^(eta+1) (beta <= 1) and
    1 - 0.5 beta^-(eta+1) (beta > 1) (Deb & Agrawal 1995)."""
    n, eta = 20_000, 15.0
    p1 = torch.full((n, 1), -0.5, dtype=torch.float64)
    p2 = torch.full((n, 1), 0.5, dtype=torch.float64)
    low = torch.tensor([-1e6], dtype=torch.float64)
    c1, c2 = ga._sbx(p1, p2, low, -low, 1.0, _rng(), eta=eta, var_prob=1.0)
    torch.testing.assert_close(c1 + c2, p1 + p2, rtol=0, atol=1e-12)
    beta = ((c2 - c1).abs() / (p2 - p1).abs()).flatten().numpy()

    def cdf(b):
        b = np.asarray(b)
        return np.where(b <= 1, 0.5 * b ** (eta + 1), 1 - 0.5 * np.maximum(b, 1) ** -(eta + 1))

    assert stats.kstest(beta, cdf).pvalue > 1e-3


def test_sbx_respects_probability_and_bounds():
    n = 10_000
    gen = torch.Generator().manual_seed(1)
    p1 = torch.rand(n, 3, generator=gen, dtype=torch.float64)
    p2 = torch.rand(n, 3, generator=gen, dtype=torch.float64)
    low, high = torch.zeros(3, dtype=torch.float64), torch.ones(3, dtype=torch.float64)
    c1, c2 = ga._sbx(p1, p2, low, high, 0.6, _rng(), eta=2.0)
    assert torch.all((c1 >= 0) & (c1 <= 1) & (c2 >= 0) & (c2 <= 1))
    changed = ((c1 != p1) & (c1 != p2)).any(1).double().mean().item()
    # pair crosses w.p. 0.6, then each of 3 variables w.p. 0.5: 0.6 * (1 - 0.5^3) = 0.525
    assert changed == pytest.approx(0.525, abs=4 * math.sqrt(0.525 * 0.475 / n))


def test_polynomial_mutation_follows_deb_goyal_density():
    """Mid-range (so the bound terms (1 - d)^(eta+1) = 0.5^21 are negligible) the step
    delta = (y - x)/(high - low) has density 0.5 (eta+1) (1 - |delta|)^eta (Deb & Goyal 1996)."""
    n, eta = 20_000, 20.0
    x = torch.zeros(n, 1, dtype=torch.float64)
    low, high = torch.tensor([-1.0], dtype=torch.float64), torch.tensor([1.0], dtype=torch.float64)
    y = ga._polynomial(x, low, high, 1.0, _rng(), eta=eta)
    delta = ((y - x) / 2).flatten().numpy()

    def cdf(d):
        d = np.asarray(d)
        return np.where(d < 0, 0.5 * (1 + d) ** (eta + 1), 1 - 0.5 * (1 - d) ** (eta + 1))

    assert stats.kstest(delta, cdf).pvalue > 1e-3
    # near a bound the child still stays inside
    x_edge = torch.full((n, 1), 0.999, dtype=torch.float64)
    y_edge = ga._polynomial(x_edge, low, high, 1.0, _rng(1), eta=eta)
    assert torch.all((y_edge >= -1) & (y_edge <= 1))


def test_blend_and_gaussian_distributions():
    n = 20_000
    p1 = torch.full((n, 1), 1.0, dtype=torch.float64)
    p2 = torch.full((n, 1), 3.0, dtype=torch.float64)
    low, high = (
        torch.tensor([-100.0], dtype=torch.float64),
        torch.tensor([100.0], dtype=torch.float64),
    )
    c1, c2 = ga._blend(p1, p2, low, high, 1.0, _rng(), blend_alpha=0.5)
    # BLX-0.5: uniform on [1 - 0.5*2, 3 + 0.5*2] = [0, 4]
    for c in (c1, c2):
        assert stats.kstest(c.flatten().numpy(), stats.uniform(0, 4).cdf).pvalue > 1e-3
    y = ga._gaussian(
        torch.zeros(n, 1, dtype=torch.float64), low, high, 1.0, _rng(), mutation_scale=0.01
    )
    assert stats.kstest(y.flatten().numpy(), stats.norm(0, 2.0).cdf).pvalue > 1e-3


def test_tournament_selection_probabilities():
    """With replacement, a k-way tournament picks the i-th best of N with probability
    ((N - i + 1)^k - (N - i)^k) / N^k."""
    N, k, n = 10, 3, 100_000
    fitness = torch.randperm(N, generator=torch.Generator().manual_seed(0)).double()
    winners = ga._tournament(fitness, n, k, _rng())
    rank = fitness[winners].long().numpy()  # fitness value = rank - 1
    counts = np.bincount(rank, minlength=N)
    i = np.arange(1, N + 1)
    p = ((N - i + 1) ** k - (N - i) ** k) / N**k
    chi2 = ((counts - n * p) ** 2 / (n * p)).sum()
    assert chi2 < stats.chi2.ppf(0.999, N - 1)


def test_digit_operators():
    rng = _rng()
    g = torch.randint(0, 10, (5000, 12), generator=torch.Generator().manual_seed(0))
    m = ga._digit_mutation(g, 0.25, rng)
    changed = (m != g).double().mean().item()
    assert changed == pytest.approx(0.25, abs=4 * math.sqrt(0.25 * 0.75 / g.numel()))
    assert int(m.min()) >= 0 and int(m.max()) <= 9
    a, b = torch.zeros(2000, 12, dtype=torch.long), torch.ones(2000, 12, dtype=torch.long)
    for name, segments in (("single_point", 2), ("two_point", 3)):
        c1, c2 = ga.DIGIT_CROSSOVERS[name](a, b, 1.0, rng)
        assert torch.equal(c1 + c2, torch.ones_like(c1))  # genes exchanged, not invented
        runs = 1 + (c1[:, 1:] != c1[:, :-1]).sum(1)
        assert int(runs.max()) <= segments and int(runs.min()) >= 1
        assert (runs == segments).float().mean() > 0.5
    c1, _ = ga.DIGIT_CROSSOVERS["uniform"](a, b, 1.0, rng)
    assert c1.double().mean().item() == pytest.approx(0.5, abs=4 * math.sqrt(0.25 / c1.numel()))


# --------------------------------------------------------------------------------------------
# bad input
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs, err, match",
    [
        ({"bounds": [(1.0, 0.0)]}, ValueError, "bounds"),
        ({"bounds": [(0.0, 0.0)]}, ValueError, "bounds"),
        ({"bounds": [(0.0, math.inf)]}, ValueError, "bounds"),
        ({"bounds": [(0.0, math.nan)]}, ValueError, "bounds"),
        ({"bounds": [0.0, 1.0]}, ValueError, "bounds"),
        ({"bounds": []}, ValueError, "bounds"),
        ({"bounds": [("a", "b")]}, ValueError, "bounds"),
        ({"pop_size": 1}, ValueError, "pop_size"),
        ({"pop_size": 2.5}, TypeError, "pop_size"),
        ({"generations": 0}, ValueError, "generations"),
        ({"elitism": 54}, ValueError, "elitism"),
        ({"elitism": -1}, ValueError, "elitism"),
        ({"tournament_size": 0}, ValueError, "tournament_size"),
        ({"crossover": "pmx"}, ValueError, "crossover"),
        ({"crossover": "sbx", "encoding": "digits"}, ValueError, "crossover"),
        ({"mutation": "flip"}, ValueError, "mutation"),
        ({"selection": "roulette"}, ValueError, "selection"),
        ({"encoding": "binary"}, ValueError, "encoding"),
        ({"digits": 0, "encoding": "digits"}, ValueError, "digits"),
        ({"crossover_prob": 1.5}, ValueError, "crossover_prob"),
        ({"mutation_prob": -0.1}, ValueError, "mutation_prob"),
        ({"mutation_scale": 0.0}, ValueError, "mutation_scale"),
        ({"x0": [9.0, 0.0, 0.0]}, ValueError, "x0"),
        ({"x0": [0.0, 0.0]}, ValueError, "x0"),
        ({"x0": torch.zeros(55, 3)}, ValueError, "x0"),
        ({"dtype": torch.int64}, TypeError, "dtype"),
        ({"fun": 3}, TypeError, "fun"),
        ({"fun": lambda x: x}, ValueError, "fun must return fitness of shape"),
    ],
)
def test_bad_input(kwargs, err, match):
    args = {"fun": sphere, "bounds": BOX3, "generations": 2}
    args.update(kwargs)
    with pytest.raises(err, match=match):
        minimize(**args)


def test_bounds_tensor_and_device_follow_input():
    b = torch.tensor(BOX3, dtype=torch.float32)
    res = minimize(sphere, b, generations=3, dtype=torch.float32)
    assert res.x.device == b.device and res.x.dtype == torch.float32
