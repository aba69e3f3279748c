"""The multi-machine model (powersys.grid, powersys.machines, linear.linearize_system):
the SMIB as one case of it, model limits (GENROU -> one-axis -> classical), the network solve
against a Kron reduction, invariance under renaming and reordering, symmetry, autograd against
finite differences."""

import math
from dataclasses import replace

import numpy as np
import pytest
import scipy.linalg
import torch

import powersys as ps
from powersys import ybus
from powersys.cases import KUNDUR_GENROU, ieee9, study_smib, two_area
from powersys.grid import GridModel
from powersys.linear import linearize_system
from powersys.system import (
    GENROU,
    Bus,
    ClassicalMachine,
    Generator,
    Line,
    Load,
    System,
)


def _eigs(op):
    return torch.linalg.eigvals(linearize_system(op).A).numpy()


def _match(a, b):
    """Relative errors of the best one-to-one matching of two eigenvalue sets."""
    cost = np.abs(a[:, None] - b[None, :])
    r, c = scipy.optimize.linear_sum_assignment(cost)
    return np.abs(a[r] - b[c]) / np.maximum(np.abs(b[c]), 1e-12), r, c


def test_study_smib_equals_the_smib_model():
    """docs/model.md's SMIB (AVR only) built as a System, the TCSC a device on the line: the
    same equilibrium and the same eigenvalues as powersys.linearize. The two network solves
    differ (closed form vs Newton on the bus voltages), so the agreement is to rounding, not
    bitwise."""
    case = ps.StudyCase().without_wind()
    op_smib = ps.operating_point(case, P=0.9, Vt=1.0)
    op = GridModel(study_smib(case, P=0.9, Vt=1.0)).operating_point()
    for name, ref in (("G1.delta", op_smib.delta0), ("G1.Eq_p", op_smib.Eq_p0),
                      ("G1.exc.Efd", op_smib.Efd0), ("TCSC.X", op_smib.X0)):
        assert float(op.state(name)) == pytest.approx(float(ref), rel=1e-12)
    lam_smib = torch.linalg.eigvals(ps.linearize(None, op_smib).A).numpy()
    rel, _, _ = _match(_eigs(op), lam_smib)
    assert rel.max() < 1e-10


def test_study_smib_trajectory_equals_the_smib_simulator():
    """A +10 % torque step, 1.5 s at 5 ms: the general RK4 with its Newton network solve and
    the SMIB simulator agree to the network solve's tolerance."""
    case = ps.StudyCase().without_wind()
    op_smib = ps.operating_point(case, P=0.9, Vt=1.0)
    ref = ps.simulate(ps.ClosedLoop(op_smib), ps.Disturbance(pm_step=0.09, pm_time=0.2),
                      t_end=1.5, dt=0.005)
    op = GridModel(study_smib(case)).operating_point()
    res = ps.transient.simulate_system(op, [ps.transient.TorqueStep("G1", 0.2, 0.09)],
                                       t_end=1.5, dt=0.005)
    delta_ref = ref["delta"]
    assert torch.allclose(res["G1.delta"], delta_ref, rtol=0, atol=1e-9)
    assert (res["G1.delta"] - res["G1.delta"][0]).abs().max() > 0.05  # it did swing


def _one_axis_limit(machine: GENROU, Tq0_pp: float) -> GENROU:
    """GENROU with X''_d = X'_d = X''_q, X'_q = X_q and a vanishing T''_q0 (ANDES's one-axis)."""
    return replace(machine, Xd_pp=machine.Xd_p, Xq_pp=machine.Xd_p, Xq_p=machine.Xq,
                   Tq0_pp=Tq0_pp)


def test_genrou_reduces_to_the_one_axis_model():
    """In the limit X''_d = X'_d = X''_q, X'_q = X_q, T''_q0 -> 0, GENROU's eigenvalues are the
    one-axis model's plus the decoupled -1/T''_d0 and -1/T'_q0 and a fast -1/T''_q0-like mode;
    the error of the rest falls in proportion to T''_q0."""
    base = two_area(machine="one_axis")
    lam_1 = _eigs(GridModel(base).operating_point())
    errors = []
    for tq in (1e-5, 1e-6):
        gens = tuple(replace(g, machine=_one_axis_limit(replace(KUNDUR_GENROU, H=g.machine.H),
                                                        tq)) for g in base.generators)
        lam_g = _eigs(GridModel(replace(base, generators=gens)).operating_point())
        rel, r, c = _match(lam_1, lam_g)
        # the modes above 0.1 1/s (the electromechanical and field modes): near zero sit the
        # double zero of the angle and speed references (no infinite bus, D = 0) and a slow
        # real mode, which the stiff -1/T''_q0 makes sensitive to rounding
        errors.append(rel[np.abs(lam_1[r]) > 0.1].max())
        extra = np.delete(lam_g, c)
        expected = ([-1 / KUNDUR_GENROU.Td0_pp] * 4 + [-1 / KUNDUR_GENROU.Tq0_p] * 4)
        slow = np.sort(extra.real[np.abs(extra) < 1e3])
        assert np.allclose(slow, np.sort(expected), rtol=1e-6)
    assert errors[1] < 1e-5
    assert errors[0] / errors[1] == pytest.approx(10.0, rel=0.2)


def test_one_axis_reduces_to_the_classical_model():
    """With X_q = X'_d and T'_d0 -> infinity (constant field voltage) the one-axis machine keeps
    E'_q constant: the classical model's electromechanical modes, the E'_q modes tending to 0."""
    base = ieee9(machine="one_axis")
    lam_c = _eigs(GridModel(ieee9(machine="classical")).operating_point())
    gens = tuple(replace(g, machine=replace(g.machine, Xq=g.machine.Xd_p, Td0_p=1e9))
                 for g in base.generators)
    lam_1 = _eigs(GridModel(replace(base, generators=gens)).operating_point())
    osc_c = lam_c[lam_c.imag > 1e-3]
    osc_1 = lam_1[lam_1.imag > 1e-3]
    osc_c, osc_1 = osc_c[np.argsort(osc_c.imag)], osc_1[np.argsort(osc_1.imag)]
    assert osc_c.size == osc_1.size == 2
    assert np.allclose(osc_1, osc_c, rtol=1e-7)


def test_network_solve_equals_kron_reduction():
    """Classical machines with constant-impedance loads: the electrical powers of the general
    model's Newton network solve equal those of the network Kron-reduced to the internal EMFs,
    P_i = Re(E_i conj((Y_red E)_i)), at an arbitrary (non-equilibrium) rotor state."""
    system = ieee9(machine="classical")
    model = GridModel(system, reference=None)
    op = model.operating_point()
    gen = torch.Generator().manual_seed(3)
    x = op.x0 + 0.3 * torch.randn(op.x0.shape, generator=gen, dtype=torch.float64)
    _, aux = model.rates(x, op, v_guess=op.V0)
    n = len(system.buses)
    Y = model.admittance(op=op).clone()
    nb = n + model.n_gen
    Yf = torch.zeros(nb, nb, dtype=Y.dtype)
    Yf[:n, :n] = Y
    E = []
    for k, g in enumerate(system.generators):
        i = system.bus_index(g.bus)
        y = 1.0 / (1j * g.machine.Xd_p) * (g.S_rated_mva / system.base_mva)
        Yf[n + k, n + k] += y
        Yf[i, i] += y
        Yf[n + k, i] -= y
        Yf[i, n + k] -= y
        delta = x[model.index(f"{g.name}.delta")]
        E.append(op.efd[k] * torch.exp(1j * delta.to(torch.complex128)))
    E = torch.stack(E)
    Yr = ybus.kron_reduce(Yf, torch.arange(n, nb))
    P_ref = (E * (Yr @ E).conj()).real / model.gen_scale
    assert torch.allclose(aux["Pe"], P_ref, rtol=0, atol=1e-11)


def _permuted(system: System) -> System:
    """The same system with its buses, branches and generators renamed and reordered."""
    rename = {b.name: f"bus_{b.name}" for b in system.buses}
    gname = {g.name: f"M{k}" for k, g in enumerate(reversed(system.generators))}
    buses = tuple(replace(b, name=rename[b.name]) for b in reversed(system.buses))
    lines = tuple(replace(br, from_bus=rename[br.to_bus], to_bus=rename[br.from_bus])
                  for br in reversed(system.lines))
    trafos = tuple(replace(br, from_bus=rename[br.from_bus], to_bus=rename[br.to_bus])
                   for br in system.transformers[::-1])
    gens = tuple(replace(g, name=gname[g.name], bus=rename[g.bus])
                 for g in reversed(system.generators))
    return replace(system, buses=buses, lines=lines, transformers=trafos,
                   shunts=tuple(replace(s, bus=rename[s.bus]) for s in system.shunts),
                   loads=tuple(replace(ld, bus=rename[ld.bus]) for ld in system.loads[::-1]),
                   generators=gens)


def test_renaming_and_reordering_changes_no_eigenvalue():
    """Every eigenvalue but the zero of the uniform speed mode (no governor, D = 0), which
    rounding places at +-1e-12 or so. Both orders measure the angles against the same machine
    (the slack G3, renamed in the permuted system)."""
    system = two_area(exciter="exst1")
    model, model_p = GridModel(system), GridModel(_permuted(system))
    assert model.reference == "G3" and model_p.system.generator(model_p.reference).bus == "bus_3"
    lam = _eigs(model.operating_point())
    lam_p = _eigs(model_p.operating_point())
    zero, zero_p = np.abs(lam) < 1e-8, np.abs(lam_p) < 1e-8
    assert zero.sum() == zero_p.sum() == 1
    rel, _, _ = _match(lam[~zero], lam_p[~zero_p])
    assert rel.max() < 1e-10


def test_the_reference_machine_removes_the_angle_zero_mode():
    """In the synchronous frame (reference=None) a system without an infinite bus has the
    double zero of the angles' common rotation and the uniform speed (a Jordan block, split by
    rounding into a +-1e-6 pair); in a reference machine's frame one exact zero is left (the
    speed mode, physical with D = 0 and no governor) and every other eigenvalue is unchanged."""
    system = two_area()
    lam_sync = _eigs(GridModel(system, reference=None).operating_point())
    lam_ref = _eigs(GridModel(system).operating_point())
    assert lam_sync.size == lam_ref.size + 1
    near_sync, near_ref = np.abs(lam_sync) < 1e-4, np.abs(lam_ref) < 1e-4
    assert near_sync.sum() == 2 and near_ref.sum() == 1
    assert np.abs(lam_ref[near_ref]).max() < 1e-10
    rel, r, _ = _match(lam_ref[~near_ref], lam_sync[~near_sync])
    slow = np.abs(lam_ref[~near_ref][r]) < 0.01  # the slow real mode at +0.005 1/s, which the
    assert rel[~slow].max() < 1e-9  # rounding-split zero pair of the synchronous frame perturbs
    assert rel[slow].max() < 1e-6


def test_symmetric_two_area_variant_has_symmetric_inter_area_shape():
    """Kundur's network with equal loads at buses 7 and 9 and equal machines: mirrored in bus 8
    (1<->3, 2<->4), so the inter-area mode's speed shape is antisymmetric: s(G3) = -s(G1),
    s(G4) = -s(G2). The generation is made symmetric by giving G1 the slack's power."""
    base = two_area()
    total = base.loads[0].P + base.loads[1].P
    loads = tuple(replace(ld, P=total / 2) for ld in base.loads)
    shunts = tuple(replace(s, b=2.75) for s in base.shunts)
    gens = tuple(replace(g, machine=replace(g.machine, H=6.5), V=1.03 if g.name in ("G1", "G3")
                         else 1.01) for g in base.generators)
    system = replace(base, loads=loads, shunts=shunts, generators=gens)
    for _ in range(60):  # move G1's output towards the slack's until they agree
        p1, p3 = system.generator("G1").P, float(ps.grid.power_flow(system).P_gen[2])
        if abs(p3 - p1) < 1e-12:
            break
        gens = tuple(replace(g, P=(p1 + p3) / 2) if g.name == "G1" else g
                     for g in system.generators)
        system = replace(system, generators=gens)
    assert abs(p3 - p1) < 1e-12
    model = GridModel(system)
    lin = linearize_system(model.operating_point())
    res = ps.modal_analysis(lin.A, lin.state_names, em_states=[f"G{i}.omega" for i in range(1, 5)])
    lam = res.eigenvalues
    osc = (lam.imag > 0.5).nonzero().flatten()
    k = int(osc[torch.argmin(lam.imag[osc])])  # the slowest oscillation: the inter-area mode
    idx = [model.index(f"G{i}.omega") for i in range(1, 5)]
    s = res.right[idx, k]
    s = s / s[0]
    assert torch.allclose(s[2], -s[0], atol=1e-8) and torch.allclose(s[3], -s[1], atol=1e-8)


def test_linearisation_equals_central_differences():
    """The autograd state matrix (through the implicit network solve) against central finite
    differences of the state equations with the network solved to convergence."""
    model = GridModel(two_area(exciter="exst1"))
    op = model.operating_point()
    A = linearize_system(op).A
    h = 1e-6
    cols = []
    for j in range(model.n_states):
        e = torch.zeros(model.n_states, dtype=torch.float64)
        e[j] = h
        fp, _ = model.rates(op.x0 + e, op, v_guess=op.V0)
        fm, _ = model.rates(op.x0 - e, op, v_guess=op.V0)
        cols.append((fp - fm) / (2 * h))
    A_fd = torch.stack(cols, -1)
    assert torch.allclose(A, A_fd, rtol=1e-6, atol=1e-5 * A.abs().max())


def test_small_step_response_follows_the_linear_model():
    """A small torque step simulated by the nonlinear RK4 equals the response of the linear
    model, x(t) = A^-1 (e^{A t} - I) B u (scipy's expm), to second order in the step size."""
    model = GridModel(two_area())
    op = model.operating_point()
    lin = linearize_system(op)
    du, t_end = 1e-4, 1.0
    res = ps.transient.simulate_system(op, [ps.transient.TorqueStep("G1", 0.0, du)],
                                       t_end=t_end, dt=0.01)
    A, B = lin.A.numpy(), lin.B.numpy()
    col = lin.input_names.index("G1.torque")
    # augmented exponential: x(t) = int_0^t e^{A s} ds B u
    n = A.shape[0]
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n], aug[:n, n] = A, B[:, col] * du
    x_lin = scipy.linalg.expm(aug * t_end)[:n, n]
    dx = (res.x[-1] - op.x0).numpy()
    assert np.abs(dx - x_lin).max() < 1e-3 * np.abs(x_lin).max()


def test_batch_equals_one_by_one():
    """Two load levels in one batch equal the two solved separately (equilibrium and A)."""
    system = two_area()
    model = GridModel(system)
    scales = torch.tensor([0.95, 1.0], dtype=torch.float64)
    flow = GridModel(system).power_flow(load_scale=scales[:, None].expand(2, 2))
    op = model.operating_point(flow)
    A = linearize_system(op).A
    for k, s in enumerate(scales.tolist()):
        loads = tuple(replace(ld, P=ld.P * s, Q=ld.Q * s) for ld in system.loads)
        single = replace(system, loads=loads)
        op_k = GridModel(single).operating_point()
        assert torch.allclose(op.x0[k], op_k.x0, rtol=0, atol=1e-12)
        assert torch.allclose(A[k], linearize_system(op_k).A, rtol=1e-9, atol=1e-9)


def test_float32_model_agrees_with_float64():
    lam64 = _eigs(GridModel(two_area()).operating_point())
    model32 = GridModel(two_area(), dtype=torch.float32)
    op32 = model32.operating_point()
    assert op32.x0.dtype == torch.float32
    lam32 = torch.linalg.eigvals(linearize_system(op32).A.double()).numpy()
    em = np.abs(lam64.imag) > 1.0
    rel, _, _ = _match(lam64[em], lam32)
    assert rel.max() < 1e-3


def test_energy_function_is_conserved_in_a_lossless_classical_system():
    """Three classical machines (D = 0, R_a = 0) on a lossless network with purely reactive
    loads: the transient energy W = sum M ω_b Δω²/2 - sum T_m δ - sum_{i<j} E_i E_j B_ij
    cos δ_ij (B of the network Kron-reduced to the EMFs) is constant along the exact solution;
    RK4's drift falls with dt^4."""
    buses = tuple(Bus(str(i)) for i in range(1, 5))
    lines = (Line("a", "1", "4", x=0.2), Line("b", "2", "4", x=0.25), Line("c", "3", "4", x=0.3),
             Line("d", "1", "2", x=0.5))
    loads = (Load("Q4", "4", P=0.0, Q=0.3, p_mix=(1, 0, 0), q_mix=(1, 0, 0)),)
    gens = (Generator("G1", "1", ClassicalMachine(H=4.0, Xd_p=0.3), control="slack", V=1.02),
            Generator("G2", "2", ClassicalMachine(H=3.0, Xd_p=0.25), P=0.6, V=1.01),
            Generator("G3", "3", ClassicalMachine(H=5.0, Xd_p=0.2), P=-0.4, V=1.0))
    system = System("lossless", buses, lines, (), (), loads, gens)
    model = GridModel(system, reference=None)  # W is written in the synchronous frame
    op = model.operating_point()
    x0 = op.x0.clone()
    for g, kick in (("G1", 0.004), ("G2", -0.006)):
        x0[model.index(f"{g}.omega")] += kick
    n = len(buses)
    Yf = torch.zeros(n + 3, n + 3, dtype=torch.complex128)
    Yf[:n, :n] = model.admittance(op=op)
    for k, g in enumerate(gens):
        i, y = system.bus_index(g.bus), 1.0 / (1j * g.machine.Xd_p)
        Yf[n + k, n + k] += y
        Yf[i, i] += y
        Yf[i, n + k] -= y
        Yf[n + k, i] -= y
    Bred = ybus.kron_reduce(Yf, torch.arange(n, n + 3)).imag
    assert ybus.kron_reduce(Yf, torch.arange(n, n + 3)).real.abs().max() < 1e-12
    E, M = op.efd, torch.tensor([2 * g.machine.H for g in gens], dtype=torch.float64)
    wb = 2 * math.pi * system.f0

    def energy(res):
        d = res.x[:, [model.index(f"G{i}.delta") for i in (1, 2, 3)]]
        w = res.x[:, [model.index(f"G{i}.omega") for i in (1, 2, 3)]] - 1.0
        kinetic = 0.5 * (M * wb * w**2).sum(-1)
        pot = -(op.torque * d).sum(-1)
        for i in range(3):
            for j in range(i + 1, 3):
                pot = pot - E[i] * E[j] * Bred[i, j] * torch.cos(d[:, i] - d[:, j])
        return kinetic + pot

    drifts = []
    for dt in (0.02, 0.01):
        res = ps.transient.simulate_system(op, t_end=4.0, dt=dt, x0=x0)
        W = energy(res)
        drifts.append(float((W - W[0]).abs().max()))
    kinetic0 = 0.5 * wb * (8.0 * 0.004**2 + 6.0 * 0.006**2)
    assert drifts[1] < 1e-4 * kinetic0
    assert drifts[0] / drifts[1] > 10.0  # RK4: 16 or more (measured: 32)


def test_exciter_equilibrium_outside_its_limits_is_refused():
    system = two_area(exciter="exst1")
    gens = tuple(replace(g, exciter=replace(g.exciter, VR_max=1.0)) for g in system.generators)
    with pytest.raises(ValueError, match="G1.exc.*outside its limits"):
        GridModel(replace(system, generators=gens)).operating_point()


def test_tgov1_droop_sets_the_frequency_of_a_lossless_system():
    """Three classical machines with TGOV1 (droops R_i) on a lossless network with purely
    reactive loads: no power is consumed, so after a torque step dT on G1 the new steady state
    shares it by the droops exactly, dω = dT S_1 / sum_i (S_i / R_i) for every machine (the
    linear model's steady state -A^-1 B du); the governors also remove the zero eigenvalue of
    the uniform speed."""
    from powersys.system import TGOV1

    buses = tuple(Bus(str(i)) for i in range(1, 5))
    lines = (Line("a", "1", "4", x=0.2), Line("b", "2", "4", x=0.25), Line("c", "3", "4", x=0.3))
    loads = (Load("Q4", "4", P=0.0, Q=0.3, p_mix=(1, 0, 0), q_mix=(1, 0, 0)),)
    R = (0.05, 0.04, 0.08)
    S = (100.0, 200.0, 150.0)
    gens = tuple(
        Generator(f"G{k + 1}", str(k + 1), ClassicalMachine(H=4.0, Xd_p=0.3), S_rated_mva=S[k],
                  P=P, V=1.0, control="slack" if k == 0 else "PV",
                  governor=TGOV1(R=R[k], VMIN=-2.0, VMAX=2.0))
        for k, P in enumerate((0.0, 0.6, -0.4)))
    system = System("lossless_gov", buses, lines, (), (), loads, gens)
    lin = linearize_system(GridModel(system).operating_point())
    assert np.abs(np.linalg.eigvals(lin.A.numpy())).min() > 1e-3
    du = np.zeros(lin.B.shape[-1])
    dT = 0.01
    du[lin.input_names.index("G1.torque")] = dT
    dx = -np.linalg.solve(lin.A.numpy(), lin.B.numpy() @ du)
    expected = dT * S[0] / sum(s / r for s, r in zip(S, R, strict=True))
    for g in ("G1", "G2", "G3"):
        assert dx[lin.state_names.index(f"{g}.omega")] == pytest.approx(expected, rel=1e-9)


def test_governed_dict_round_trip_and_equilibrium():
    from powersys.system import TGOV1

    system = two_area(exciter="exst1")
    gens = tuple(replace(g, governor=TGOV1()) for g in system.generators)
    system = replace(system, generators=gens)
    assert System.from_dict(system.to_dict()) == system
    model = GridModel(system)
    assert "G1.gov.LAG_y" in model.state_names
    op = model.operating_point()  # checks every derivative vanishes
    assert op.pref.shape == (4,)


def test_genrou_limit_follows_the_one_axis_trajectory():
    """The one-axis limit of GENROU (X''_d = X'_d = X''_q, X'_q = X_q, small T''_q0) in the
    time domain: a torque step on Kundur's two-area system (constant field voltage), 0.5 s at
    1 ms; the rotor angles of the two models differ by O(T''_q0): the difference halves with
    T''_q0 (4 ms -> 2 ms; its fast mode near -3.5/T''_q0 keeps RK4 at 1 ms stable)."""
    base = two_area(machine="one_axis")
    events = [ps.transient.TorqueStep("G1", 0.05, 0.05)]

    def angles(system):
        op = GridModel(system).operating_point()
        return ps.simulate_system(op, events, t_end=0.5, dt=0.001,
                                  record_every=50).angles_deg("G3")

    a = angles(base)
    swing = (a - a[:1]).abs().max()
    assert swing > 0.5  # degrees: the step moved the rotors
    errors = []
    for tq in (4e-3, 2e-3):
        gens = tuple(replace(g, machine=_one_axis_limit(replace(KUNDUR_GENROU, H=g.machine.H),
                                                        tq)) for g in base.generators)
        errors.append(float((angles(replace(base, generators=gens)) - a).abs().max()))
    assert errors[1] < 1e-3 * swing
    assert errors[0] / errors[1] == pytest.approx(2.0, rel=0.15)
