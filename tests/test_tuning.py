"""Tests of powersys.tuning (refine, ga_then_refine) and of the GA-tuned TCSC lead-lag on the
study case against the phase-compensation CPSS."""

from __future__ import annotations

import math

import pytest
import torch
from hypothesis import example, given, settings
from hypothesis import strategies as st

from powersys import CPSS, StudyCase, ga, linearize, operating_point
from powersys.modal import modal_analysis
from powersys.objectives import (
    closed_loop_eigenvalues,
    closed_loop_matrix,
    eigen_objective,
    leadlag_from_vector,
)
from powersys.tuning import ga_then_refine, refine


def rosenbrock(x: torch.Tensor) -> torch.Tensor:
    """(pop, n) -> (pop,); minimum 0 at (1, ..., 1)."""
    return (100 * (x[..., 1:] - x[..., :-1] ** 2) ** 2 + (1 - x[..., :-1]) ** 2).sum(-1)


# BOX, TIGHT: ``low + (high - low)`` is exactly ``high`` in floating point; INEXACT: it is not
BOX = [(-2.0, 2.0), (-1.0, 3.0), (-1.5, 2.5)]
TIGHT = [(-2.0, 0.5), (-1.0, 0.25), (-1.5, 0.125)]  # the unconstrained minimum lies outside
INEXACT = [(-2.0, 0.5), (-1.0, 0.2), (-1.5, 0.1)]  # -1.5 + 1.6 rounds past 0.1

coordinate = st.floats(0.0, 1.0, allow_nan=False)


@settings(max_examples=30, deadline=None, database=None)
@given(u=st.tuples(coordinate, coordinate, coordinate),
       method=st.sampled_from(["adam", "lbfgs"]),
       box=st.sampled_from([BOX, TIGHT, INEXACT]))
@example(u=(0.0, 0.0, 1.0), method="adam", box=INEXACT)  # a start exactly on the rounded corner
@example(u=(1.0, 1.0, 1.0), method="lbfgs", box=INEXACT)
def test_refine_never_worse_than_start_and_stays_in_bounds(u, method, box):
    # lo + (hi - lo) * 1.0 may round past hi (INEXACT): keep the start inside the box
    x0 = [min(max(lo + (hi - lo) * ui, lo), hi) for ui, (lo, hi) in zip(u, box, strict=True)]
    res = refine(rosenbrock, x0, box, method=method, steps=25 if method == "adam" else 4)
    start = float(rosenbrock(torch.tensor([x0], dtype=torch.float64)))
    assert res.fun_start == start
    assert res.fun <= res.fun_start
    assert res.improvement >= 0
    lo = torch.tensor([b[0] for b in box], dtype=torch.float64)
    hi = torch.tensor([b[1] for b in box], dtype=torch.float64)
    assert bool(((res.x >= lo) & (res.x <= hi)).all())
    assert res.fun == float(rosenbrock(res.x.unsqueeze(0)))
    assert res.history and res.method == method


def test_refine_result_within_bounds_that_do_not_round_exactly():
    # -1.5 + 1.6 * 1.0 rounds to 0.10000000000000009 > 0.1: the saturated sigmoid must not leave
    # the box (the result is fed back to ga.minimize(x0=...), which checks the bounds)
    res = refine(rosenbrock, [-2.0, -1.0, -0.7], INEXACT, method="lbfgs", steps=4)
    assert all(lo <= v <= hi for (lo, hi), v in zip(INEXACT, res.x.tolist(), strict=True))
    assert float(res.x[2]) == 0.1  # the bound is active
    ga.minimize(rosenbrock, INEXACT, pop_size=4, generations=1, x0=res.x)


def test_refine_rejects_a_start_outside_the_bounds():
    # -x is best at x = 5, outside the box: it must never come back as the result
    with pytest.raises(ValueError, match="x0"):
        refine(lambda x: -x.sum(-1), [5.0], [(0.0, 1.0)], steps=20)


@pytest.mark.parametrize("method, steps", [("adam", 3000), ("lbfgs", 50)])
def test_refine_converges_to_the_interior_minimum(method, steps):
    res = refine(rosenbrock, [-1.2, 1.0, 0.5], BOX, method=method, steps=steps,
                 lr=0.02 if method == "adam" else None)
    assert res.fun < 1e-6
    torch.testing.assert_close(res.x, torch.ones(3, dtype=torch.float64), rtol=0, atol=1e-2)


def test_refine_finds_the_constrained_minimum_on_a_bound():
    # min of (x - 3)^2 + (y + 2)^2 on [0, 1] x [-1, 1] is at (1, -1) on the corner
    def f(x):
        return (x[..., 0] - 3) ** 2 + (x[..., 1] + 2) ** 2

    res = refine(f, [0.5, 0.0], [(0.0, 1.0), (-1.0, 1.0)], method="lbfgs", steps=30)
    assert res.fun == pytest.approx(5.0, abs=1e-4)
    assert 0.0 <= float(res.x[0]) <= 1.0 and -1.0 <= float(res.x[1]) <= 1.0


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(method="sgd"), "method"),
        (dict(steps=-1), "steps"),
        (dict(bounds=[(1.0, 0.0), (0.0, 1.0), (0.0, 1.0)]), "bounds"),
        (dict(bounds=[(0.0, math.inf), (0.0, 1.0), (0.0, 1.0)]), "bounds"),
        (dict(x0=[0.5, 0.5]), "x0"),
        (dict(x0=[0.5, math.nan, 0.5]), "x0"),
    ],
)
def test_refine_rejects_bad_arguments(kwargs, name):
    args = dict(x0=[0.5, 0.5, 0.5], bounds=[(0.0, 1.0)] * 3) | kwargs
    with pytest.raises(ValueError, match=name):
        refine(rosenbrock, args.pop("x0"), args.pop("bounds"), **args)


def test_ga_then_refine_rejects_mismatched_names():
    with pytest.raises(ValueError, match="names"):
        ga_then_refine(rosenbrock, BOX, names=("a", "b"))


# --------------------------------------------------------------------------------------------
# the study case: GA-tuned TCSC lead-lag vs the phase-compensation CPSS
# --------------------------------------------------------------------------------------------

LL_BOUNDS = [(-100.0, 100.0), (0.05, 2.0), (0.05, 2.0)]  # K, T1, T3 (Tw = 12, T2 = T4 = 0.1)


@pytest.fixture(scope="module")
def study():
    case = StudyCase()
    ops = operating_point(case, P=torch.tensor([0.7, 0.9, 1.0]), Vt=1.0)
    plant = linearize(None, ops)

    def fun(X):
        return eigen_objective(closed_loop_eigenvalues(plant, None, leadlag_from_vector(X)))

    return case, ops, plant, fun


@pytest.fixture(scope="module")
def tuned(study):
    _, _, _, fun = study
    return ga_then_refine(fun, LL_BOUNDS, ("K", "T1", "T3"),
                          ga_options=dict(pop_size=30, generations=20, seed=0),
                          refine_options=dict(method="adam", steps=50))


def test_ga_tuned_leadlag_is_stable_and_beats_cpss(study, tuned):
    case, ops, plant, fun = study
    cpss = CPSS.design(operating_point(case, P=0.9, Vt=1.0))
    names = plant.state_names + ("pss.washout", "pss.stage1", "pss.stage2")
    zeta_cpss = modal_analysis(closed_loop_matrix(plant, cpss, None).detach(), names).em_damping
    ll = leadlag_from_vector(tuned.ga.x.unsqueeze(0), batch_dims=0)
    # check on the autograd Jacobian of the nonlinear closed loop, independent of the assembly
    lin = linearize(None, ops, tcsc=ll)
    modes = modal_analysis(lin.A.detach(), lin.state_names)
    assert bool((modes.eigenvalues.real < 0).all())  # every mode at every operating point
    assert modes.em_damping.shape == (3,)
    assert bool((modes.em_damping > zeta_cpss).all()), (modes.em_damping, zeta_cpss)
    assert bool((modes.em_damping > 0.3).all())
    for (lo, hi), v in zip(LL_BOUNDS, tuned.ga.x.tolist(), strict=True):
        assert lo <= v <= hi


def test_refine_improves_the_ga_result_on_the_eigen_objective(study, tuned):
    _, ops, _, fun = study
    assert tuned.refined.fun_start == pytest.approx(tuned.ga.fun, rel=1e-12, abs=1e-15)
    assert tuned.refined.fun < tuned.ga.fun  # J is in its tie-breaker region: more zeta_min
    assert tuned.refined.improvement > 0
    with torch.no_grad():
        assert float(fun(tuned.refined.x.unsqueeze(0))) == pytest.approx(tuned.refined.fun,
                                                                          rel=1e-12)
    ll = leadlag_from_vector(tuned.refined.x.unsqueeze(0), batch_dims=0)
    lin = linearize(None, ops, tcsc=ll)
    assert bool((torch.linalg.eigvals(lin.A.detach()).real < 0).all())
    d = tuned.to_dict()
    assert set(d["x_refined"]) == {"K", "T1", "T3"}


def test_ga_on_eigen_objective_matches_per_individual_evaluation(study):
    """The batched objective seen by the GA equals one-individual-at-a-time evaluation."""
    _, _, plant, fun = study
    g = torch.Generator().manual_seed(11)
    lo = torch.tensor([b[0] for b in LL_BOUNDS], dtype=torch.float64)
    hi = torch.tensor([b[1] for b in LL_BOUNDS], dtype=torch.float64)
    X = lo + (hi - lo) * torch.rand(8, 3, generator=g, dtype=torch.float64)
    with torch.no_grad():
        batched = fun(X)
        single = torch.stack([fun(X[i:i + 1])[0] for i in range(8)])
    torch.testing.assert_close(batched, single, rtol=1e-12, atol=1e-14)
    res = ga.minimize(fun, LL_BOUNDS, pop_size=8, generations=2, seed=1)
    assert res.nfev == 16 and math.isfinite(res.fun)
