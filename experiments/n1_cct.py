"""The critical clearing time of the N-1 contingency on the general model (issue 21).

Standard practice judges a damping design by the CCT of a fault cleared by tripping the faulted
circuit; Table 4's CCT (:func:`powersys.stability.critical_clearing_time`) is that of a fault at
bus m cleared without a trip, all the SMIB code can pose. Here the fault is the held-out
family's N-1 case: a three-phase fault (reactance ``Network.X_fault``) at the sending end n of
the double-circuit section of the study SMIB (:func:`powersys.cases.study_smib` with
``double_circuit=True``), applied at the equilibrium and cleared after ``tau`` by tripping
circuit ``Ln2``, on :class:`powersys.GridModel`.

**Search** (as the SMIB's, on the public simulator): one run of the sustained fault at a fine
step ``dt_fault`` records the fault-on trajectory, so the state at clearing after any ``tau = k
dt_fault`` is its recorded state ``k``; each round then restarts every candidate duration from
its clearing state in ONE batched post-fault run (``simulate_system`` with ``x0``, the circuit
tripped at its start, step ``dt``) over ``t_after + t_check``. Round 1 tries ``per_round``
durations evenly spaced on ``[0, upper]``, each later round ``per_round`` inside the bracket
(half inside each horizon's where the two horizons' brackets differ), until the bracket is one
fault step wide; the CCT is the bracket's midpoint (as the SMIB's). A duration is unstable when
``|δ - δ0| > π`` (or the simulator flags a speed deviation above 0.1 pu) within ``t_after``
after clearing, or already during the fault; the same runs judged over ``t_after + t_check``
give a second CCT, and ``horizon_converged`` says where the two agree within one fault step.
At the shortest unstable duration ``turns_before_loss`` counts the sign changes of ``ω - 1``
between clearing and the loss (0: a first-swing loss).
"""

from __future__ import annotations

import contextlib
import logging
import math
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from powersys import simulate_system
from powersys.grid import GridOperatingPoint
from powersys.transient import BranchTrip, BusFault

#: the loss-of-synchronism rules (the study simulator's)
ANGLE_LIMIT = math.pi
SPEED_LIMIT = 0.1


@dataclass(frozen=True)
class N1Setting:
    """What the search needs besides the operating point."""

    fault_bus: str = "n"
    trip: str = "Ln2"
    x_fault: float = 1e-3  #: fault reactance [pu]
    upper: float = 0.5  #: longest fault tried [s]
    dt_fault: float = 0.001  #: step of the fault-on run, the CCT's resolution [s]
    dt: float = 0.005  #: step of the post-fault runs [s]
    t_after: float = 10.0  #: horizon after clearing that decides loss of synchronism [s]
    t_check: float = 5.0  #: the longer horizon's extra time [s]
    per_round: int = 8  #: durations per round


@contextlib.contextmanager
def _quiet_divergence():
    """The simulator's per-run divergence warnings muted: the search expects them."""
    log = logging.getLogger("powersys.transient")
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        yield
    finally:
        log.setLevel(level)


def _losses(delta: Tensor, omega: Tensor, delta0: Tensor, diverged: Tensor, n_after: int
            ) -> tuple[Tensor, Tensor, Tensor]:
    """Loss within the first ``n_after`` records and within all, and the first loss index
    (records (..., n_t); ``n_t`` where none)."""
    away = (delta - delta0[..., None]).abs() > ANGLE_LIMIT
    away = away | ((omega - 1.0).abs() > SPEED_LIMIT)
    n_t = delta.shape[-1]
    idx = torch.where(away.any(-1), away.float().argmax(-1), torch.full_like(
        away[..., 0], n_t, dtype=torch.long))
    # a run flagged diverged without crossing a limit (a non-finite state, a failed network
    # solution) counts as lost at both horizons
    silent = diverged & ~away.any(-1)
    return away[..., :n_after + 1].any(-1) | silent, away.any(-1) | diverged, idx


def _turns(omega: Tensor, stop: Tensor) -> Tensor:
    """Sign changes of ``ω - 1`` before index ``stop`` (...), records (..., n_t)."""
    s = torch.sign(omega - 1.0)
    change = (s[..., 1:] * s[..., :-1] < 0)
    keep = torch.arange(change.shape[-1], device=omega.device) < (stop[..., None] - 1)
    return (change & keep).sum(-1)


def _candidates(lo: int, hi: int, m: int) -> list[int]:
    """Up to ``m`` integers strictly inside ``(lo, hi)``, evenly spread."""
    inner = np.unique(np.round(np.linspace(lo, hi, m + 2)[1:-1]).astype(int))
    return [int(k) for k in inner if lo < k < hi]


def n1_cct(op: GridOperatingPoint, s: N1Setting) -> list[dict]:
    """The N-1 CCT at every operating point of ``op`` (batch (n_op,)): a list of ``{"cct_s",
    "cct_longer_horizon_s", "horizon_converged", "bracket", "stable_at_upper",
    "unstable_at_rest", "instability", "turns_before_loss", "rounds"}`` per operating point."""
    with _quiet_divergence():
        return _search(op, s)


def _search(op: GridOperatingPoint, s: N1Setting) -> list[dict]:
    model = op.model
    n_op = op.x0.shape[0]
    i_d, i_w = model.index("G1.delta"), model.index("G1.omega")
    delta0 = op.x0[..., i_d].detach()
    K = round(s.upper / s.dt_fault)
    with torch.no_grad():
        fault = simulate_system(op, [BusFault(s.fault_bus, 0.0, K * s.dt_fault, x=s.x_fault)],
                                t_end=K * s.dt_fault, dt=s.dt_fault, speed_limit=SPEED_LIMIT)
    xf = fault.x  # (n_op, K + 1, n)
    away_f = ((xf[..., i_d] - delta0[:, None]).abs() > ANGLE_LIMIT) | \
        ((xf[..., i_w] - 1.0).abs() > SPEED_LIMIT) | fault.diverged[:, None]
    # durations from the first fault-on loss on are unstable at both horizons
    first_f = [int(torch.nonzero(away_f[r]).min()) if bool(away_f[r].any()) else K + 1
               for r in range(n_op)]
    n_after = round(s.t_after / s.dt)
    n_total = n_after + round(s.t_check / s.dt)
    lo = [[0, 0] for _ in range(n_op)]  # per regime, per horizon: largest stable k
    hi = [[min(K + 1, f), min(K + 1, f)] for f in first_f]  # smallest unstable k (K+1: none)
    turns = [-1] * n_op
    tried: list[set] = [set() for _ in range(n_op)]
    rounds = 0
    at_rest = [False] * n_op
    while True:
        plan = []
        for r in range(n_op):
            if rounds == 0:
                ks = [int(k) for k in np.unique(np.round(np.linspace(0, K, s.per_round)))]
                ks = [k for k in ks if k < first_f[r]]
            elif lo[r][0] == lo[r][1] and hi[r][0] == hi[r][1]:
                ks = _candidates(lo[r][0], hi[r][0], s.per_round)
            else:
                half = max(1, s.per_round // 2)
                ks = _candidates(lo[r][0], hi[r][0], half) + _candidates(lo[r][1], hi[r][1], half)
            plan.append(sorted({k for k in ks if k not in tried[r]}))
        if not any(plan):
            break
        m = max(len(p) for p in plan)
        # pad every regime's list to m with its first entry (duplicates are harmless)
        ks = torch.tensor([(p + [p[0]] * (m - len(p))) if p else [0] * m for p in plan],
                          device=xf.device).T  # (m, n_op)
        x0 = xf[torch.arange(n_op, device=xf.device)[None, :], ks]  # (m, n_op, n)
        with torch.no_grad():
            post = simulate_system(op, [BranchTrip(s.trip, 0.0)], x0=x0.contiguous(),
                                   t_end=n_total * s.dt, dt=s.dt, speed_limit=SPEED_LIMIT)
        short, long_, idx = _losses(post.x[..., i_d], post.x[..., i_w], delta0, post.diverged,
                                    n_after)
        turn = _turns(post.x[..., i_w], idx)
        for r in range(n_op):
            for j, k in enumerate(plan[r]):
                tried[r].add(k)
                for h, lost in ((0, bool(short[j, r])), (1, bool(long_[j, r]))):
                    if lost and k < hi[r][h]:
                        hi[r][h] = k
                        if h == 0:
                            turns[r] = int(turn[j, r])
                    elif not lost and k > lo[r][h]:
                        lo[r][h] = k
                if k == 0 and bool(short[j, r]):
                    at_rest[r] = True
        rounds += 1
    def cct(r: int, h: int) -> float:
        if at_rest[r]:
            return math.nan
        if hi[r][h] > K:
            return math.inf
        return 0.5 * (lo[r][h] + hi[r][h]) * s.dt_fault

    out = []
    for r in range(n_op):
        c10, c15 = cct(r, 0), cct(r, 1)
        converged = (c10 == c15) or (math.isfinite(c10) and math.isfinite(c15)
                                     and abs(c10 - c15) <= s.dt_fault)
        kind = ("unstable at rest" if at_rest[r] else "stable at upper" if hi[r][0] > K else
                "during the fault" if hi[r][0] >= first_f[r] else
                "first-swing" if turns[r] == 0 else "multi-swing")
        out.append({"cct_s": c10, "cct_longer_horizon_s": c15, "horizon_converged": converged,
                    "bracket": [lo[r][0] * s.dt_fault, min(hi[r][0], K + 1) * s.dt_fault],
                    "stable_at_upper": hi[r][0] > K, "unstable_at_rest": at_rest[r],
                    "instability": kind, "turns_before_loss": turns[r], "rounds": rounds})
    return out
