"""The study's Table 2 reproduced by the network-general model (issue 20, item 7's first step).

Every tuned controller of ``results/controllers.json`` is connected to the study SMIB built as a
general ``System`` (``powersys.cases.study_smib``: the PSS on the port ``"G1.exciter"``, the
TCSC controllers on ``"TCSC"``, both fed the machine's speed) and linearised with
``linearize_system``; its eigenvalues equal those of ``results/table2_eigenvalues.json``, which
the study computed on the SMIB code (``powersys.linear.linearize`` and the controllers' linear
blocks), in every regime and without the farm.
"""

import json
from pathlib import Path

import numpy as np
import pytest
import scipy.optimize
import torch

import powersys as ps
from experiments.config import StudyConfig
from experiments.report import load_controllers
from powersys.cases import study_smib
from powersys.signals import Loop, Speed

RESULTS = Path(__file__).resolve().parents[1] / "results"


def test_table2_eigenvalues_are_reproduced_by_the_general_model():
    cfg = StudyConfig()
    controllers = load_controllers(RESULTS / "controllers.json")
    table = json.loads((RESULTS / "table2_eigenvalues.json").read_text())
    case = ps.StudyCase()
    systems = {f"{v:g} m/s": study_smib(case, P=cfg.P, Vt=cfg.Vt, wind_speed=v)
               for v in cfg.wind_speeds}
    systems["no farm"] = study_smib(case.without_wind(), P=cfg.P, Vt=cfg.Vt)
    assert set(controllers) == set(table)
    worst = 0.0
    for name, c in controllers.items():
        loops = [Loop(ctrl, Speed("G1"), port, name=label)
                 for ctrl, port, label in ((c["pss"], "G1.exciter", "PSS"),
                                           (c["tcsc"], "TCSC", "POD")) if ctrl is not None]
        for label, system in systems.items():
            op = ps.GridModel(system, loops=loops).operating_point()
            lam = torch.linalg.eigvals(ps.linearize_system(op).A.detach()).numpy()
            ref = np.array([complex(a, b) for a, b in table[name][label]["eigenvalues"]])
            assert lam.size == ref.size, (name, label)
            r, k = scipy.optimize.linear_sum_assignment(np.abs(lam[:, None] - ref[None, :]))
            rel = np.abs(lam[r] - ref[k]) / np.maximum(np.abs(ref[k]), 1e-3)
            worst = max(worst, float(rel.max()))
    assert worst < 1e-9


@pytest.mark.slow
def test_table4_runs_are_reproduced_by_the_general_model():
    """``-m slow`` (about 8 minutes on 2 cores): every tuned controller x regime x disturbance
    of Table 4 (the +10 % P_m step, the 100 ms fault at bus m, the 2 m/s gust; 10 s at 5 ms)
    simulated by ``simulate_system`` on the general model equals the SMIB simulator's run that
    the study scored, rotor angle and speed, where neither lost synchronism (the two simulators
    flag divergence by different rules: the SMIB's by angle, the general one's by speed)."""
    cfg = StudyConfig()
    controllers = load_controllers(RESULTS / "controllers.json")
    case = ps.StudyCase()
    v = torch.tensor(cfg.wind_speeds, dtype=torch.float64)
    op_smib = ps.operating_point(case, P=cfg.P, Vt=cfg.Vt, wind_speed=v)
    dists = ps.standard_disturbances()
    t0 = 1.0
    events = {"pm_step": [ps.transient.TorqueStep("G1", t0, 0.1 * cfg.P)],
              "fault": [ps.transient.BusFault("m", t0, t0 + 0.1, x=case.network.X_fault)],
              "wind_gust": [ps.transient.WindChange.gust("W1", t0, 2.0, 4.0)]}
    worst, compared = 0.0, 0
    for c in controllers.values():
        loops = [Loop(ctrl, Speed("G1"), port, name=label)
                 for ctrl, port, label in ((c["pss"], "G1.exciter", "PSS"),
                                           (c["tcsc"], "TCSC", "POD")) if ctrl is not None]
        model = ps.GridModel(study_smib(case, P=cfg.P, Vt=cfg.Vt), loops=loops)
        op = model.operating_point(model.power_flow(wind_speed=v[:, None]))
        loop = ps.ClosedLoop(op_smib, pss=c["pss"], tcsc=c["tcsc"])
        for d, evs in events.items():
            with torch.no_grad():
                ref = ps.simulate(loop, dists[d], t_end=cfg.t_end, dt=cfg.dt)
                res = ps.simulate_system(op, evs, t_end=cfg.t_end, dt=cfg.dt)
            ok = ~ref.diverged & ~res.diverged
            compared += int(ok.sum())
            for ours, theirs in (("G1.delta", "delta"), ("G1.omega", "omega")):
                diff = (res[ours] - ref[theirs])[ok].abs()
                if diff.numel():
                    worst = max(worst, float(diff.max()))
    assert compared >= 80  # of 99 runs: all but the unstable designs'
    assert worst < 1e-9
