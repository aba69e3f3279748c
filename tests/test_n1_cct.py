"""experiments.n1_cct: the CCT of the N-1 fault, searched on spliced restarts, against direct runs."""

import math
from pathlib import Path

import pytest
import torch

import powersys as ps
from experiments.heldout import _loops
from experiments.n1_cct import N1Setting, _candidates, _turns, n1_cct
from experiments.report import load_controllers
from powersys.cases import study_smib
from powersys.signals import Speed
from powersys.transient import BranchTrip, BusFault

RESULTS = Path(__file__).resolve().parents[1] / "results"


def _lost_after(op, duration: float, s: N1Setting) -> torch.Tensor:
    """Loss of synchronism within ``t_after`` of clearing, from ONE run with the fault and the
    trip as events (the simulator's own switching, no splicing)."""
    events = [BusFault(s.fault_bus, 0.0, duration, x=s.x_fault), BranchTrip(s.trip, duration)]
    res = ps.simulate_system(op, events, t_end=duration + s.t_after, dt=s.dt, speed_limit=0.1)
    d0 = op.x0[..., op.model.index("G1.delta")]
    away = (res["G1.delta"] - d0[..., None]).abs() > math.pi
    return away.any(-1) | res.diverged


def test_the_searched_bracket_is_stable_below_and_unstable_above_in_direct_runs():
    """For the study's GA-LL at its three regimes the bracket [lo, hi] of the search (fault-on
    record + batched restarts with the circuit tripped) is confirmed by direct event runs:
    cleared at lo the machine keeps synchronism over t_after, cleared at hi it does not."""
    c = load_controllers(RESULTS / "controllers.json")["GA-LL"]
    model = ps.GridModel(study_smib(ps.StudyCase(), double_circuit=True),
                         loops=_loops(c["pss"], c["tcsc"], Speed("G1")))
    wind = torch.tensor([[8.0], [12.0], [18.0]], dtype=torch.float64)
    op = model.operating_point(model.power_flow(wind_speed=wind))
    s = N1Setting(upper=0.3, dt_fault=0.01, dt=0.01, t_after=2.0, t_check=0.5, per_round=4)
    out = n1_cct(op, s)
    for r, entry in enumerate(out):
        lo, hi = entry["bracket"]
        assert hi - lo == pytest.approx(s.dt_fault)
        assert entry["cct_s"] == pytest.approx(0.5 * (lo + hi))
        assert not bool(_lost_after(op, lo, s)[r])
        assert bool(_lost_after(op, hi, s)[r])
        assert entry["instability"] in ("first-swing", "multi-swing")


def test_candidates_and_turns():
    assert _candidates(0, 10, 4) == [2, 4, 6, 8]
    assert _candidates(3, 4, 8) == []
    assert all(3 < k < 7 for k in _candidates(3, 7, 8))
    t = torch.linspace(0.0, 10.0, 1001, dtype=torch.float64)
    omega = 1.0 + 1e-3 * torch.sin(t + 0.1)  # zero crossings at k pi - 0.1: 3 within (0, 10)
    assert int(_turns(omega, torch.tensor(1001))) == 3
    assert int(_turns(omega, torch.tensor(400))) == 1  # only the crossing at pi - 0.1 (t < 4)
