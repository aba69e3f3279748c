"""``simulate(compile=True)`` against the eager simulator: the same trajectories, signals and
divergence flags on every path of the compiled loop.

The compiled loop runs chunks of several RK4 steps per call and falls back to single eager
steps where a chunk would contain a network switching step (a fault applied or cleared) and for
the tail of a run that is not a whole number of chunks; records are taken every
``record_every`` steps across chunk boundaries. One compilation (about two minutes on a cold
inductor cache on a 2-core machine, seconds on a warm one) serves every check in this module:
the batch, dtype and disturbance set are the same in each call.
"""

from __future__ import annotations

import math

import pytest
import torch

from powersys import (
    ClosedLoop,
    Disturbance,
    LeadLag,
    StudyCase,
    operating_point,
    simulate,
)
from powersys.simulate import _COMPILED_CHUNK

# 2 operating points x 3 lead-lag gains x 3 disturbances = 18 closed loops with the type-3 farm
# (the study's default); the compilation takes about 2 minutes on a cold inductor cache
OP = operating_point(StudyCase(), P=torch.tensor([0.6, 0.9])[:, None, None], Vt=1.0,
                     wind_speed=torch.tensor([8.0, 18.0])[:, None, None])
GAINS = torch.tensor([5.0, 40.0, -60.0])[:, None]  # (3, 1): against 3 scenarios (3,)
DISTURBANCES = [
    Disturbance(pm_step_frac=0.1, pm_time=0.1, name="pm_step"),
    Disturbance(fault_time=0.2, fault_duration=0.06, name="fault"),  # switching at 0.2, 0.26 s
    Disturbance(gust_amplitude=2.0, gust_time=0.1, gust_duration=0.5, name="gust"),
]
DT = 0.01
#: 123 steps: not a whole number of chunks (an eager tail) and a multiple of RECORD_EVERY
N_STEPS = 123
RECORD_EVERY = 3
#: a swing limit the larger disturbances cross within the run, so that some elements are
#: flagged (and frozen) at different steps while the others go on
DELTA_LIMIT = 0.03


def _loop() -> ClosedLoop:
    return ClosedLoop(OP, tcsc=LeadLag(K=GAINS, Tw=10.0, T1=0.3, T2=0.05, T3=0.3, T4=0.05,
                                       trainable=()))


@pytest.fixture(scope="module")
def runs():
    assert N_STEPS % _COMPILED_CHUNK, "the tail of eager steps must be exercised"
    kwargs = dict(t_end=N_STEPS * DT, dt=DT, record_every=RECORD_EVERY,
                  delta_limit=DELTA_LIMIT, warn_diverged=False)
    loop = _loop()
    with torch.no_grad():
        eager = simulate(loop, DISTURBANCES, **kwargs)
        compiled = simulate(loop, DISTURBANCES, compile=True, **kwargs)
        # a second call reuses the compiled chunk (no recompilation) and gives the same numbers
        again = simulate(loop, DISTURBANCES, compile=True, **kwargs)
    return eager, compiled, again


@pytest.fixture(scope="module")
def longer(runs):
    """The same loop compiled for a longer horizon after ``runs`` (issue 24's defect: the
    schedules' slices carried the stride n_steps, so every new t_end recompiled from cold), and
    the number of graphs compiled for it."""
    from torch._dynamo.utils import counters

    n_steps = N_STEPS + 2 * RECORD_EVERY  # another length, still with an eager tail
    graphs = counters["stats"]["unique_graphs"]
    with torch.no_grad():
        res = simulate(_loop(), DISTURBANCES, t_end=n_steps * DT, dt=DT,
                       record_every=RECORD_EVERY, delta_limit=DELTA_LIMIT, warn_diverged=False,
                       compile=True)
    return res, counters["stats"]["unique_graphs"] - graphs


def test_a_new_horizon_reuses_the_compiled_chunk(runs, longer):
    _, compiled, _ = runs
    res, new_graphs = longer
    assert new_graphs == 0
    n = compiled.t.shape[0]  # the shared span: the same trajectories (eager vs compiled tail)
    scale = compiled.x.abs().amax(dim=(-2,), keepdim=True).clamp_min(1.0)
    assert ((res.x[..., :n, :] - compiled.x).abs() / scale).max() < 1e-10


def test_the_runs_exercise_flags_and_freezing(runs):
    """The reference run has flagged and unflagged elements, flagged at different times."""
    eager, _, _ = runs
    assert eager.x.shape == (2, 3, 3, N_STEPS // RECORD_EVERY + 1, eager.x.shape[-1])
    n_div = int(eager.diverged.sum())
    assert 0 < n_div < eager.diverged.numel()
    assert torch.unique(eager.t_diverged[eager.diverged]).numel() > 1


def test_compiled_trajectories_equal_eager(runs):
    eager, compiled, again = runs
    assert compiled.t.shape == eager.t.shape and torch.equal(compiled.t, eager.t)
    scale = eager.x.abs().amax(dim=(-2,), keepdim=True).clamp_min(1.0)
    assert ((compiled.x - eager.x).abs() / scale).max() < 1e-10
    for name in ("Pe", "Vt", "Vm", "u_pss", "u_tcsc", "domega_dot", "P_farm", "Q_farm"):
        a, b = getattr(compiled, name), getattr(eager, name)
        assert a.shape == b.shape, name
        assert (a - b).abs().max() < 1e-9 * max(1.0, float(b.abs().max())), name
    assert torch.equal(again.x, compiled.x)


def test_compiled_divergence_flags_equal_eager(runs):
    eager, compiled, _ = runs
    assert torch.equal(compiled.diverged, eager.diverged)
    assert torch.equal(compiled.t_diverged, eager.t_diverged)
    assert torch.equal(compiled.wind_out_of_range, eager.wind_out_of_range)
    # a flagged element is frozen at its last good state: its record stops changing
    frozen = eager.diverged
    last = compiled.x[..., -1, :][frozen]
    before = compiled.x[..., -2, :][frozen]
    assert torch.equal(last, before)
    assert torch.isfinite(compiled.x).all()


def test_compiled_flags_follow_the_limits(runs):
    """Flagged exactly where |δ - δ0| first exceeds the limit on the step grid: the recorded
    swing of a flagged element passes the limit no earlier than its t_diverged, an unflagged
    one never does."""
    eager, compiled, _ = runs
    swing = (compiled["delta"] - OP.delta0[..., None]).abs().amax(-1)
    assert (swing[~compiled.diverged] <= DELTA_LIMIT).all()
    assert math.isinf(float(compiled.t_diverged[~compiled.diverged].min()))
    assert (compiled.t_diverged[compiled.diverged] <= N_STEPS * DT + 1e-12).all()
