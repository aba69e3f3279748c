"""Golden test of the whole study (``-m slow``: about 7 minutes on 2 cores): a fresh run of
``experiments.reproduce`` gives the headline numbers committed in ``results/summary.json``.

Run it after any change that should not move the study (a restructuring, a speed-up):
``python3 -m pytest -m slow tests/test_golden_study.py``. On the machine that produced the
committed files the numbers agree bit for bit; the tolerance (1e-4 relative) only allows for
another BLAS or CPU, which can steer the GA to a different but equivalent optimum.
"""

import json
import math
from pathlib import Path

import pytest
import torch

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "results" / "summary.json"
#: per controller and regime: the eigen-analysis, the CCT and each disturbance's metrics
EIGEN_KEYS = ("zeta_min_em", "zeta_min_all")
METRIC_KEYS = ("ddelta_overshoot_pct", "ddelta_settling_s", "max_abs_ddelta_deg", "itae",
               "diverged", "unstable")
REL, ABS = 1e-4, 1e-9


def headline(summary: dict) -> dict[str, object]:
    """The numbers the docs quote, flattened to ``"controller / regime / key": value``."""
    out: dict[str, object] = {}
    for name, regimes in summary["controllers"].items():
        for regime, rec in regimes.items():
            head = f"{name} / {regime}"
            out[f"{head} / swing zeta"] = rec["eigen"]["swing"]["zeta"]
            out.update({f"{head} / {k}": rec["eigen"][k] for k in EIGEN_KEYS})
            if "cct_s" not in rec:  # the case without a farm: eigen-analysis only
                continue
            out[f"{head} / cct_s"] = rec["cct_s"]
            for dist in ("pm_step", "fault", "wind_gust"):
                out.update({f"{head} / {dist} / {k}": rec[dist][k] for k in METRIC_KEYS})
    return out


def _close(a, b) -> bool:
    if isinstance(a, bool) or a is None or b is None or isinstance(b, bool):
        return a == b
    return math.isclose(a, b, rel_tol=REL, abs_tol=ABS)


def test_headline_flattening_sees_every_row():
    """The comparison below covers every controller and regime of the committed file (and a
    changed value is caught: the check itself can fail)."""
    committed = json.loads(COMMITTED.read_text())
    flat = headline(committed)
    rows = [rec for r in committed["controllers"].values() for rec in r.values()]
    simulated = sum("cct_s" in rec for rec in rows)
    assert len(flat) == 3 * len(rows) + simulated * (1 + 3 * len(METRIC_KEYS))
    key = next(k for k, v in flat.items() if isinstance(v, float))
    assert not _close(flat[key], flat[key] * (1 + 10 * REL) + 10 * ABS)


@pytest.mark.slow
def test_a_fresh_study_reproduces_the_committed_headline_numbers(tmp_path):
    from experiments.config import StudyConfig
    from experiments.reproduce import DEFAULT_THREADS, run

    # as the README command runs it: DEFAULT_THREADS torch threads per process (the worker
    # inherits the count), not the test process's default
    threads = torch.get_num_threads()
    torch.set_num_threads(DEFAULT_THREADS)
    try:
        run(StudyConfig(), tmp_path / "results", jobs=2)
    finally:
        torch.set_num_threads(threads)
    fresh = headline(json.loads((tmp_path / "results" / "summary.json").read_text()))
    committed = headline(json.loads(COMMITTED.read_text()))
    assert fresh.keys() == committed.keys()
    moved = {k: (committed[k], fresh[k]) for k in committed if not _close(committed[k], fresh[k])}
    assert moved == {}, f"{len(moved)} headline numbers moved (committed, fresh): {moved}"
