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
