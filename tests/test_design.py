"""powersys.design: the LQR against its closed form, the worst-case gain search against a brute
force grid, the damping-target gain against its definition (phase compensation itself is
tested in test_controllers.py against an independent Heffron-Phillips GEP)."""

import math

import pytest
import torch

from powersys import CPSS, StudyCase, linearize, operating_point
from powersys.design import (
    gain_for_damping,
    lqr_gains,
    max_worst_case_damping_gain,
    phase_compensation_cpss,
)
from powersys.linear import LinearModel, close_loop
from powersys.modal import min_damping, modal_analysis

CASE = StudyCase()


def _double_integrator(batch=()):
    A = torch.tensor([[0.0, 1.0], [0.0, 0.0]], dtype=torch.float64).expand(*batch, 2, 2)
    B = torch.tensor([[0.0, 0.0], [0.0, 1.0]], dtype=torch.float64).expand(*batch, 2, 2)
    C = torch.eye(2, dtype=torch.float64).expand(*batch, 2, 2)
    return LinearModel(A=A, B=B, C=C, D=torch.zeros(*batch, 2, 2, dtype=torch.float64),
                       state_names=("delta", "omega"), x0=torch.zeros(*batch, 2))


@pytest.mark.parametrize("q, r", [(1.0, 1.0), (100.0, 1.0), (4.0, 0.25)])
def test_lqr_of_a_double_integrator_has_its_closed_form(q, r):
    """``x'' = u``, cost ``∫ q x² + r u² dt``: ``K = [sqrt(q/r), sqrt(2 sqrt(q/r))]``."""
    K = lqr_gains(_double_integrator((3,)), ("delta", "omega"), "u_tcsc", {"delta": q}, r=r)
    expected = torch.tensor([math.sqrt(q / r), math.sqrt(2 * math.sqrt(q / r))],
                            dtype=torch.float64)
    assert K.shape == (3, 2)
    torch.testing.assert_close(K, expected.expand(3, 2), rtol=1e-10, atol=0)


def test_lqr_rejects_unknown_names():
    plant = _double_integrator()
    with pytest.raises(ValueError, match=r"unknown state\(s\) \['theta'\]"):
        lqr_gains(plant, ("theta",), "u_tcsc", {})
    with pytest.raises(ValueError, match="input_name must be one of"):
        lqr_gains(plant, ("delta",), "u_exc", {})
    with pytest.raises(ValueError, match="r must be finite and > 0"):
        lqr_gains(plant, ("delta",), "u_tcsc", {"delta": 1.0}, r=0.0)


@pytest.fixture(scope="module")
def plant():
    op = operating_point(CASE, P=torch.tensor([0.6, 0.9, 1.0]), Vt=1.0, wind_speed=12.0)
    return linearize(CASE, op)


T_LEAD = {"Tw": 12.0, "T1": 0.15, "T2": 0.1, "T3": 0.15, "T4": 0.1}


def _worst(plant, K):
    eig = torch.linalg.eigvals(close_loop(plant, pss=CPSS(K=K.reshape(-1, 1), **T_LEAD)).A)
    return min_damping(eig, 0.2).min(-1).values


def test_worst_case_gain_beats_every_point_of_a_finer_grid(plant):
    K, zeta = max_worst_case_damping_gain(plant, lambda K: CPSS(K=K, **T_LEAD, trainable=()),
                                          K_max=60.0, n_grid=60)
    fine = torch.linspace(0.05, 60.0, 1200, dtype=torch.float64)
    with torch.no_grad():
        brute = _worst(plant, fine)
        at_K = float(_worst(plant, torch.tensor([K], dtype=torch.float64)))
        assert zeta == pytest.approx(at_K, abs=1e-12)
    assert zeta >= float(brute.max()) - 1e-9
    assert 0 < K < 60.0


def test_gain_for_damping_is_the_smallest_gain_reaching_the_target():
    op = operating_point(CASE, P=0.9, Vt=1.0)
    lin = linearize(None, op)
    unit = CPSS(K=1.0, **T_LEAD)
    target = 0.25
    K = gain_for_damping(lin, unit, target, K_max=80.0)

    def em_damping(k):
        with torch.no_grad():
            loop = close_loop(lin, pss=CPSS(K=k, **T_LEAD))
            return float(modal_analysis(loop.A, loop.state_names).em_damping)

    assert em_damping(K) >= target
    assert em_damping(K * (1 - 1e-6)) < target
    # below K every gain of a grid stays under the target (K is the first crossing)
    assert all(em_damping(k) < target for k in torch.linspace(0.1, 0.999 * K, 25).tolist())


def test_gain_searches_check_their_arguments(plant):
    unit = CPSS(K=1.0, **T_LEAD)
    with pytest.raises(ValueError, match="slot must be 'pss' or 'tcsc'"):
        gain_for_damping(plant, unit, 0.2, 10.0, slot="exciter")
    with pytest.raises(ValueError, match="K_max must be finite and > 0"):
        max_worst_case_damping_gain(plant, lambda K: unit, K_max=-1.0)


@pytest.mark.parametrize("kwargs, message", [
    ({"zeta_target": 1.0}, r"zeta_target must be in \(0, 1\)"),
    ({"zeta_target": math.nan}, r"zeta_target must be in \(0, 1\)"),
    ({"Tw": 0.0}, "Tw must be finite and >= 0.0001"),
    ({"T4": math.inf}, "T4 must be finite and >= 0.0001"),
])
def test_phase_compensation_checks_its_arguments(kwargs, message):
    """Checked before any linearisation (the operating point is never looked at)."""
    with pytest.raises(ValueError, match=message):
        phase_compensation_cpss(None, **kwargs)
