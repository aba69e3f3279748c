"""powersys.signals and the loops of powersys.grid: named signals, the Padé delay, controllers on
ports (a PSS on an exciter, a damping controller on a TCSC), checked against the SMIB model and
against closing the open-loop linear model by hand."""

import warnings
from dataclasses import replace

import control
import numpy as np
import pytest
import scipy.optimize
import torch

import powersys as ps
from powersys.cases import study_smib, two_area
from powersys.controllers import CPSS, ANFISController, LeadLag
from powersys.grid import GridModel
from powersys.linear import linearize_system
from powersys.signals import (
    AngleDifference,
    LineCurrent,
    LinePower,
    Loop,
    Speed,
    SpeedDifference,
    pade_rates,
)
from powersys.system import TCSCDevice

KUNDUR_PSS = dict(K=20.0, Tw=10.0, T1=0.05, T2=0.02, T3=3.0, T4=5.4)  # Example 12.6, case c


def _eigs(A):
    return torch.linalg.eigvals(A.detach()).numpy()


def _same_spectrum(a, b):
    cost = np.abs(a[:, None] - b[None, :])
    r, c = scipy.optimize.linear_sum_assignment(cost)
    return (np.abs(a[r] - b[c]) / np.maximum(np.abs(b[c]), 1.0)).max()


@pytest.mark.parametrize("delay", [0.05, 0.2])
def test_pade_delay_equals_python_control(delay):
    """The delay's state space H(s) = C (sI - A)^-1 B + D, read off pade_rates by finite
    linearity, equals control.pade(delay, 2) at several frequencies."""
    z = torch.zeros(2, dtype=torch.float64)
    # columns of A and B from the (linear) rates
    A = np.zeros((2, 2))
    C = np.zeros(2)
    for j in range(2):
        e = z.clone()
        e[j] = 1.0
        d1, d2, y, _ = pade_rates(e[0], e[1], torch.tensor(0.0, dtype=torch.float64), None, delay)
        A[:, j] = [float(d1), float(d2)]
        C[j] = float(y)
    d1, d2, y, _ = pade_rates(z[0], z[1], torch.tensor(1.0, dtype=torch.float64), None, delay)
    B, D = np.array([float(d1), float(d2)]), float(y)
    num, den = control.pade(delay, 2)
    for w in (0.5, 3.0, 10.0, 40.0):
        s = 1j * w
        ours = C @ np.linalg.solve(s * np.eye(2) - A, B) + D
        assert ours == pytest.approx(np.polyval(num, s) / np.polyval(den, s), rel=1e-12)


def test_pss_on_the_smib_equals_the_smib_model():
    """A CPSS on the study SMIB's exciter port equals powersys.linearize with pss=..."""
    case = ps.StudyCase().without_wind()
    pss = CPSS(**KUNDUR_PSS)
    op_smib = ps.operating_point(case, P=0.9, Vt=1.0)
    lam_ref = _eigs(ps.linearize(None, op_smib, pss=pss).A)
    model = GridModel(study_smib(case), loops=[Loop(pss, Speed("G1"), "G1.exciter")])
    assert _same_spectrum(_eigs(linearize_system(model.operating_point()).A), lam_ref) < 1e-10


def test_tcsc_lead_lag_on_the_smib_equals_the_smib_model():
    """The study's TCSC lead-lag on the TCSC device's port equals powersys.linearize with
    tcsc=... (the TCSC's limits and the lead-lag's output limits included in the model)."""
    case = ps.StudyCase().without_wind()
    ll = LeadLag(K=70.0, T1=0.12, T3=0.09, limits=(-0.15, 0.15))
    op_smib = ps.operating_point(case, P=0.9, Vt=1.0)
    lam_ref = _eigs(ps.linearize(None, op_smib, tcsc=ll).A)
    model = GridModel(study_smib(case), loops=[Loop(ll, Speed("G1"), "TCSC")])
    assert _same_spectrum(_eigs(linearize_system(model.operating_point()).A), lam_ref) < 1e-10


def _close_by_hand(lin, ctrl, input_name, output_rows, delay=0.0):
    """The closed loop of the open-loop LinearModel ``lin`` and controller ``ctrl`` (its
    linear block, after a Padé delay on the measurement when ``delay`` > 0), composed with
    numpy: u = Cc z + Dc (y, dy/dt), dz = Ac z + Bc (y, dy/dt), y = C x."""
    A, B = lin.A.detach().numpy(), lin.B.detach().numpy()
    b = B[:, lin.input_names.index(input_name)]
    c = output_rows  # y = c x
    Ac, Bc, Cc, Dc = (t.detach().numpy() for t in ctrl.linear_block(torch.float64))
    Bc, Dc = Bc[:, 0], Dc[0, 0]  # the signal only (a lead-lag reads no rate)
    if delay:
        num, den = control.pade(delay, 2)
        ss = control.tf2ss(num, den)
        Ad, Bd, Cd, Dd = (np.asarray(m, dtype=float) for m in (ss.A, ss.B, ss.C, ss.D))
        n, nd, nc = A.shape[0], Ad.shape[0], Ac.shape[0]
        # y_d = Cd zd + Dd y; zd' = Ad zd + Bd y
        M = np.zeros((n + nd + nc, n + nd + nc))
        M[:n, :n] = A + np.outer(b * Dc * Dd[0, 0], c)
        M[:n, n:n + nd] = np.outer(b * Dc, Cd[0])
        M[:n, n + nd:] = np.outer(b, Cc[0])
        M[n:n + nd, :n] = np.outer(Bd[:, 0], c)
        M[n:n + nd, n:n + nd] = Ad
        M[n + nd:, :n] = np.outer(Bc * Dd[0, 0], c)
        M[n + nd:, n:n + nd] = np.outer(Bc, Cd[0])
        M[n + nd:, n + nd:] = Ac
        return M
    n, nc = A.shape[0], Ac.shape[0]
    M = np.zeros((n + nc, n + nc))
    M[:n, :n] = A + Dc * np.outer(b, c)
    M[:n, n:] = np.outer(b, Cc[0])
    M[n:, :n] = np.outer(Bc, c)
    M[n:, n:] = Ac
    return M


def _tie_tcsc_system():
    return replace(two_area(exciter="exst1"),
                   tcscs=(TCSCDevice("TCSC1", "L8-9a", X0=0.02, X_max=0.08, Ts=0.05),))


@pytest.mark.parametrize("delay", [0.0, 0.1])
def test_remote_speed_difference_loop_equals_closing_by_hand(delay):
    """A lead-lag on the TCSC of the two-area tie, fed the speed difference G1 - G3 (delayed):
    the linearised closed loop equals the open-loop model closed by hand with python-control's
    Padé approximant."""
    system = _tie_tcsc_system()
    ll = LeadLag(K=0.5, Tw=10.0, T1=0.3, T2=0.1, T3=0.3, T4=0.1)
    open_model = GridModel(system)
    lin = linearize_system(open_model.operating_point())
    c = np.zeros(open_model.n_states)
    c[open_model.index("G1.omega")], c[open_model.index("G3.omega")] = 1.0, -1.0
    M = _close_by_hand(lin, ll, "TCSC1.u_tcsc", c, delay)
    loop = Loop(ll, SpeedDifference("G1", "G3", delay=delay), "TCSC1")
    closed = linearize_system(GridModel(system, loops=[loop]).operating_point())
    assert _same_spectrum(_eigs(closed.A), np.linalg.eigvals(M)) < 1e-9


def test_pss_on_every_machine_damps_kundurs_inter_area_mode():
    """Kundur's Example 12.6, case c: with the thyristor exciters the inter-area mode is
    unstable; a PSS (K 20, T_W 10, 0.05/0.02, 3.0/5.4) on every machine damps every
    electromechanical mode."""
    system = two_area(exciter="exst1")
    loops = [Loop(CPSS(**KUNDUR_PSS), Speed(g), f"{g}.exciter") for g in ("G1", "G2", "G3", "G4")]
    lam = _eigs(linearize_system(GridModel(system, loops=loops).operating_point()).A)
    em = lam[(lam.imag > 0.5) & (lam.imag < 2 * np.pi * 2.5)]
    assert em.size >= 3 and np.all(-em.real / np.abs(em) > 0.1)


def test_network_signals_at_equilibrium_equal_the_power_flow():
    """LinePower, LineCurrent and AngleDifference read at the equilibrium equal the values
    computed from the power flow's voltages (numpy), the TCSC's X_0 in the branch."""
    system = _tie_tcsc_system()
    ll = LeadLag(K=0.0)
    signals = [LinePower("L8-9a"), LinePower("L8-9a", end="to"), LineCurrent("L8-9a"),
               AngleDifference("7", "9")]
    loops = [Loop(ll, sig, "TCSC1", name=f"s{k}") for k, sig in enumerate(signals)]
    op = GridModel(system, loops=loops).operating_point()
    V = op.flow.result.voltage.numpy()
    br = system.branch("L8-9a")
    i, j = system.bus_index("8"), system.bus_index("9")
    ys = 1 / complex(br.r, br.x - 0.02)
    I_f = (V[i] - V[j]) * ys + V[i] * 0.5j * br.b
    I_t = (V[j] - V[i]) * ys + V[j] * 0.5j * br.b
    expected = [(V[i] * I_f.conjugate()).real, (V[j] * I_t.conjugate()).real, abs(I_f),
                np.angle(V[system.bus_index("7")] / V[j])]
    assert op.signal0.numpy() == pytest.approx(expected, rel=1e-12)


def test_loop_errors_name_the_problem():
    system = _tie_tcsc_system()
    with pytest.raises(ValueError, match="unknown port 'G9.exciter'.*'G1.exciter'"):
        GridModel(system, loops=[Loop(LeadLag(), Speed("G1"), "G9.exciter")])
    exact_rate = ANFISController(rate_time_constant=None)  # reads dy/dt itself, unfiltered
    with pytest.raises(ValueError, match="ANFISController reads the rate of its signal"):
        GridModel(system, loops=[Loop(exact_rate, LinePower("L8-9a"), "TCSC1")])
    # with its rate filter (the default) it reads the signal alone: accepted
    GridModel(system, loops=[Loop(ANFISController(), LinePower("L8-9a"), "TCSC1")])
    with pytest.raises(KeyError, match="no generator 'G7'"):
        GridModel(system, loops=[Loop(LeadLag(), Speed("G7"), "TCSC1")])
    with pytest.raises(ValueError, match="delay must be finite and >= 0"):
        Speed("G1", delay=-0.1)
    with pytest.raises(TypeError, match="controller protocol"):
        Loop(object(), Speed("G1"), "TCSC1")


def test_a_delayed_loop_simulates_and_its_states_are_named():
    system = _tie_tcsc_system()
    loop = Loop(LeadLag(K=0.5, limits=(-0.05, 0.05)), SpeedDifference("G1", "G3", delay=0.1),
                "TCSC1", name="POD")
    model = GridModel(system, loops=[loop])
    assert model.state_names[-5:] == ("POD.delay1", "POD.delay2", "POD.washout", "POD.stage1",
                                      "POD.stage2")
    op = model.operating_point()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = ps.simulate_system(op, [ps.transient.TorqueStep("G1", 0.1, 0.05)], t_end=0.5,
                                 dt=0.001, record_every=50)
    assert not bool(res.diverged)
    assert float(res["TCSC1.X"][-1]) != pytest.approx(0.02, abs=1e-6)  # the POD acted


def test_a_population_of_controllers_linearises_in_one_batch_with_gradients():
    """The GA's use on any system: a TCSC damping controller on the two-area tie with a batch
    of 6 gains gives 6 state matrices in one call, each equal to the single controller's, and
    the damping of the inter-area mode is differentiable in the gain (autograd against central
    differences)."""
    system = _tie_tcsc_system()
    K = torch.linspace(-1.0, 1.0, 6, dtype=torch.float64)
    ll = LeadLag(K=K, Tw=10.0, T1=0.3, T2=0.1, T3=0.3, T4=0.1, trainable=("K",))
    loop = Loop(ll, SpeedDifference("G1", "G3"), "TCSC1")
    model = GridModel(system, loops=[loop])
    op = model.operating_point()
    A = linearize_system(op, create_graph=True).A
    assert A.shape[0] == 6
    single = LeadLag(K=float(K[4]), Tw=10.0, T1=0.3, T2=0.1, T3=0.3, T4=0.1)
    A4 = linearize_system(GridModel(system, loops=[Loop(single, SpeedDifference("G1", "G3"),
                                                        "TCSC1")]).operating_point()).A
    assert torch.allclose(A[4].detach(), A4, rtol=1e-12, atol=1e-10)

    def inter_area_damping(A):
        lam = torch.linalg.eigvals(A)
        band = (lam.imag > 2.0) & (lam.imag < 4.5)  # 0.3-0.7 Hz: the inter-area mode
        zeta = -lam.real / lam.abs()
        return torch.where(band, zeta, torch.full_like(zeta, 10.0)).amin(-1)

    zeta = inter_area_damping(A)
    (grad,) = torch.autograd.grad(zeta.sum(), ll.K)
    h = 1e-6
    for k in (1, 4):
        fd = []
        for sign in (1.0, -1.0):
            c = LeadLag(K=float(K[k]) + sign * h, Tw=10.0, T1=0.3, T2=0.1, T3=0.3, T4=0.1)
            m = GridModel(system, loops=[Loop(c, SpeedDifference("G1", "G3"), "TCSC1")])
            fd.append(inter_area_damping(linearize_system(m.operating_point()).A))
        assert float(grad[k]) == pytest.approx(float((fd[0] - fd[1]) / (2 * h)), rel=1e-5)
