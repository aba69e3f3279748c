"""Device groups of powersys.machines and powersys.governors against independent references:
GENROU's quadratic saturation (ANDES's GENROU: the equilibrium, the curve through S(1.0) and
S(1.2), the open-circuit characteristic, the field currents transcribed from ANDES's equations,
the unsaturated path bit for bit) and the TGOV1 governor (equilibrium, droop, the lag and
lead-lag's closed-form step response, the valve limits)."""

import cmath
import math
from dataclasses import FrozenInstanceError, replace

import numpy as np
import pytest
import torch

from powersys.cases import KUNDUR_GENROU, two_area
from powersys.governors import GOVERNOR_GROUPS, GOVERNOR_MODELS, TGOV1, TGOV1Group
from powersys.grid import GridModel
from powersys.machines import MACHINE_GROUPS, GENROUGroup, quadratic_saturation
from powersys.system import GENROU

DT = torch.float64
OMEGA_B = 2 * math.pi * 60.0

SAT_A = replace(KUNDUR_GENROU, saturation=(0.1, 0.4))
SAT_B = GENROU(H=4.0, D=1.5, Ra=0.004, Xl=0.15, Xd=2.0, Xq=1.9, Xd_p=0.35, Xq_p=0.6,
               Xd_pp=0.22, Xq_pp=0.22, Td0_p=6.0, Tq0_p=0.5, Td0_pp=0.04, Tq0_pp=0.06,
               saturation=(0.05, 0.3))
PLAIN = replace(KUNDUR_GENROU, Ra=0.003)


def _group(*machines):
    return GENROUGroup([f"G{i}" for i in range(len(machines))], machines, dtype=DT)


def _phasors(pairs):
    return torch.tensor([cmath.rect(m, a) for m, a in pairs], dtype=torch.complex128)


def _stator_currents(grp, states, E_fd, V):
    """I_d, I_q from the states' EMF and the terminal voltage in the rotor frame (the stator
    equations ``v_d = E_d + X''_q I_q - R_a I_d``, ``v_q = E_q - X''_d I_d - R_a I_q``)."""
    v = V * torch.exp(-1j * states["delta"])
    vd, vq = -v.imag, v.real
    Ed, Eq = grp.emf(states, E_fd)
    Ra, Xd, Xq = grp.impedance()
    det = Ra * Ra + Xd * Xq
    Id = (Ra * (Ed - vd) + Xq * (Eq - vq)) / det
    Iq = (-Xd * (Ed - vd) + Ra * (Eq - vq)) / det
    return vd, vq, Id, Iq


def _closed_form_se(psi, S10, S12):
    """The quadratic curve S(ψ) = B (ψ - A)^2 / ψ through S(1.0) = S10 and S(1.2) = S12,
    with A < 1 found by bisection on ``(1 - A)/(1.2 - A) = sqrt(S10 / (1.2 S12))``."""
    target = math.sqrt(S10 / (1.2 * S12))
    lo, hi = -50.0, 1.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if (1 - mid) / (1.2 - mid) > target:
            lo = mid
        else:
            hi = mid
    A = 0.5 * (lo + hi)
    B = S10 / (1 - A) ** 2
    psi = np.asarray(psi, dtype=float)
    return np.where(psi >= A, B * (psi - A) ** 2 / psi, 0.0), A, B


# ------------------------------------------------------------------------------ GENROU
@pytest.mark.parametrize("S10, S12", [(0.1, 0.4), (0.05, 0.3), (0.02, 0.06), (0.3, 0.5)])
def test_saturation_curve_is_the_quadratic_through_its_two_points(S10, S12):
    grp = _group(replace(KUNDUR_GENROU, saturation=(S10, S12)))
    psi = np.array([0.3, 0.7, 0.95, 1.0, 1.05, 1.2, 1.4, 2.0])
    se = grp.saturation_factor(torch.tensor(psi, dtype=DT)[:, None])[:, 0].numpy()
    ref, A, B = _closed_form_se(psi, S10, S12)
    np.testing.assert_allclose(se, ref, rtol=1e-12, atol=1e-14)
    assert se[3] == pytest.approx(S10, rel=1e-12) and se[5] == pytest.approx(S12, rel=1e-12)
    assert quadratic_saturation(S10, S12) == pytest.approx((A, B), rel=1e-10)
    assert float(grp.SAT_A[0]) == pytest.approx(A, rel=1e-10)


def test_no_saturation_gives_andes_disabled_coefficients():
    assert quadratic_saturation(0.0, 0.0) == (1.0, 0.0)
    grp = _group(PLAIN, replace(PLAIN, saturation=(0.0, 0.0)))
    assert not grp.saturated
    assert torch.equal(grp.saturation_factor(torch.tensor([[1.5, 0.0]], dtype=DT)),
                       torch.zeros(1, 2, dtype=DT))


@pytest.mark.parametrize("batch", [(), (3,)])
def test_saturated_equilibrium_has_zero_rates_and_a_consistent_stator(batch):
    grp = _group(SAT_A, SAT_B, PLAIN)
    V = _phasors([(1.03, 0.35), (0.98, -0.1), (1.05, 0.2)])
    current = _phasors([(0.9, 0.1), (1.1, -0.45), (0.7, 0.5)])  # lagging, leading, ...
    if batch:
        scale = torch.tensor([[1.0], [0.5], [1.2]], dtype=DT)
        V, current = V.expand(*batch, 3), current * scale
    states, E_fd, torque = grp.init(V, current)
    vd, vq, Id, Iq = _stator_currents(grp, states, E_fd, V)
    i = current * torch.exp(-1j * states["delta"])
    torch.testing.assert_close(Id, -i.imag, rtol=0, atol=1e-12)  # the rotor angle is right
    torch.testing.assert_close(Iq, i.real, rtol=0, atol=1e-12)
    rates = grp.electrical_rates(states, Id, Iq, E_fd)
    te = vd * Id + vq * Iq + grp.Ra * (Id * Id + Iq * Iq)
    rates.update(grp.rotor_rates(states, torque, te, OMEGA_B))
    assert set(rates) == set(grp.state_kinds)
    for kind, rate in rates.items():
        assert float(rate.abs().max()) < 1e-12, kind
    # saturation moved the equilibrium: the field voltage exceeds the unsaturated one
    plain = _group(replace(SAT_A, saturation=None), replace(SAT_B, saturation=None), PLAIN)
    _, E_fd0, _ = plain.init(V, current)
    assert bool((E_fd[..., :2] > E_fd0[..., :2] + 0.05).all())
    assert torch.equal(E_fd[..., 2], E_fd0[..., 2])


def test_saturated_equilibrium_satisfies_the_q_axis_condition():
    """``ψ''_q (1 + S_e γ_qd) = (X_q - X''_q) I_q`` at the equilibrium, with ``S_e`` from the
    closed-form curve (the condition ANDES's δ_0 solves)."""
    grp = _group(SAT_A, SAT_B)
    V, current = _phasors([(1.02, 0.3), (1.0, 0.0)]), _phasors([(1.0, -0.2), (0.8, 0.3)])
    states, E_fd, _ = grp.init(V, current)
    _, _, _, Iq = _stator_currents(grp, states, E_fd, V)
    Ed, Eq = grp.emf(states, E_fd)
    for k, machine in enumerate((SAT_A, SAT_B)):
        psi = math.hypot(float(Ed[k]), float(Eq[k]))
        se = float(_closed_form_se([psi], *machine.saturation)[0][0])
        gqd = (machine.Xq - machine.Xl) / (machine.Xd - machine.Xl)
        lhs = float(Ed[k]) * (1 + se * gqd)
        assert lhs == pytest.approx((machine.Xq - machine.Xq_pp) * float(Iq[k]), abs=1e-12)
        # and ANDES's delta0 formula (atan form) gives the same angle
        psi0 = complex(V[k]) + complex(machine.Ra, machine.Xd_pp) * complex(current[k])
        a = abs(psi0) * (1 + se * gqd)
        b = abs(complex(current[k])) * (machine.Xq_pp - machine.Xq)
        th = cmath.phase(psi0) - cmath.phase(complex(current[k]))
        delta0 = math.atan(b * math.cos(th) / (b * math.sin(th) - a)) + cmath.phase(psi0)
        assert float(states["delta"][k]) == pytest.approx(delta0, abs=1e-12)


def test_open_circuit_characteristic():
    """No load (I = 0): the d axis carries the whole flux ``ψ'' = V``, the field voltage (and
    current) is ``E_fd = V (1 + S_e(V))``, ``E'_q = ψ_kd = V`` and the q-axis states vanish."""
    grp = _group(SAT_A, SAT_B)
    Vm = torch.tensor([[0.8], [1.0], [1.1], [1.25]], dtype=DT).expand(4, 2)
    V = torch.polar(Vm, torch.full_like(Vm, 0.4))
    states, E_fd, torque = grp.init(V, torch.zeros_like(V))
    for k, machine in enumerate((SAT_A, SAT_B)):
        se = _closed_form_se(Vm[:, k].numpy(), *machine.saturation)[0]
        np.testing.assert_allclose(E_fd[:, k].numpy(), Vm[:, k].numpy() * (1 + se), rtol=1e-13)
    torch.testing.assert_close(states["delta"], torch.full_like(Vm, 0.4), rtol=0, atol=1e-14)
    for kind in ("Eq_p", "psi_kd"):
        torch.testing.assert_close(states[kind], Vm, rtol=1e-13, atol=1e-14)
    for kind in ("Ed_p", "psi_kq"):
        assert float(states[kind].abs().max()) < 1e-14
    assert float(torque.abs().max()) < 1e-14
    xad_ifd, _ = grp.field_currents(states, torch.zeros_like(Vm), torch.zeros_like(Vm))
    torch.testing.assert_close(xad_ifd, E_fd, rtol=1e-13, atol=0)


def test_field_currents_follow_andes_equations():
    """``XadIfd`` and ``XaqI1q`` at random states against a numpy transcription of ANDES's
    genrou.py (lines 154-187), with ``S_e`` from the algebraic ``S_e ψ = SL (ψ - A)^2 B``."""
    gen = np.random.default_rng(0)
    grp = _group(SAT_A, SAT_B)
    n = 50
    s = {k: torch.tensor(gen.uniform(lo, hi, (n, 2)), dtype=DT) for k, lo, hi in
         (("Eq_p", 0.6, 1.4), ("Ed_p", -0.6, 0.6), ("psi_kd", 0.5, 1.3), ("psi_kq", -0.7, 0.7))}
    Id, Iq = (torch.tensor(gen.uniform(-1.5, 1.5, (n, 2)), dtype=DT) for _ in range(2))
    xad, xaq = grp.field_currents(s, Id, Iq)
    for k, m in enumerate((SAT_A, SAT_B)):
        e1q, e1d, e2d, e2q = (s[key][:, k].numpy() for key in ("Eq_p", "Ed_p", "psi_kd",
                                                                "psi_kq"))
        id_, iq = Id[:, k].numpy(), Iq[:, k].numpy()
        gd1, gq1 = (m.Xd_pp - m.Xl) / (m.Xd_p - m.Xl), (m.Xq_pp - m.Xl) / (m.Xq_p - m.Xl)
        gd2 = (m.Xd_p - m.Xd_pp) / (m.Xd_p - m.Xl) ** 2
        gq2 = (m.Xq_p - m.Xq_pp) / (m.Xq_p - m.Xl) ** 2
        gqd = (m.Xq - m.Xl) / (m.Xd - m.Xl)
        psi2q = gq1 * e1d + (1 - gq1) * e2q
        psi2d = gd1 * e1q + gd2 * (m.Xd_p - m.Xl) * e2d
        psi2 = np.sqrt(psi2d**2 + psi2q**2)
        se = _closed_form_se(psi2, *m.saturation)[0]
        ref_d = e1q + (m.Xd - m.Xd_p) * (gd1 * id_ - gd2 * e2d + gd2 * e1q) + se * psi2d
        ref_q = e1d + (m.Xq - m.Xq_p) * (gq2 * e1d - gq2 * e2q - gq1 * iq) + se * psi2q * gqd
        np.testing.assert_allclose(xad[:, k].numpy(), ref_d, rtol=1e-12, atol=1e-13)
        np.testing.assert_allclose(xaq[:, k].numpy(), ref_q, rtol=1e-12, atol=1e-13)


def test_zero_saturation_equals_none_bit_for_bit():
    V, current = _phasors([(1.03, 0.35), (0.97, -0.2)]), _phasors([(0.9, 0.1), (0.6, -0.7)])
    a = _group(PLAIN, replace(SAT_B, saturation=None))
    b = _group(replace(PLAIN, saturation=(0.0, 0.0)), replace(SAT_B, saturation=(0.0, 0.0)))
    sa, ea, ta = a.init(V, current)
    sb, eb, tb = b.init(V, current)
    assert torch.equal(ea, eb) and torch.equal(ta, tb)
    assert all(torch.equal(sa[k], sb[k]) for k in a.state_kinds)
    # the pre-saturation rotor angle, exactly
    assert torch.equal(sa["delta"], torch.angle(V + (a.Ra + 1j * a.Xq) * current))
    Id, Iq = torch.tensor([0.3, -0.2], dtype=DT), torch.tensor([0.8, 0.5], dtype=DT)
    ra, rb = a.electrical_rates(sa, Id, Iq, ea), b.electrical_rates(sb, Id, Iq, eb)
    assert all(torch.equal(ra[k], rb[k]) for k in ra)


def test_unsaturated_device_in_a_mixed_group_is_bit_identical():
    V, current = _phasors([(1.03, 0.35), (0.97, -0.2)]), _phasors([(0.9, 0.1), (0.6, -0.7)])
    mixed, alone = _group(SAT_A, PLAIN), _group(PLAIN)
    assert mixed.saturated and not alone.saturated
    sm, em, tm = mixed.init(V, current)
    sa, ea, ta = alone.init(V[1:], current[1:])
    assert torch.equal(em[1:], ea) and torch.equal(tm[1:], ta)
    assert all(torch.equal(sm[k][1:], sa[k]) for k in alone.state_kinds)
    Id, Iq = torch.tensor([0.3, -0.2], dtype=DT), torch.tensor([0.8, 0.5], dtype=DT)
    rm = mixed.electrical_rates(sm, Id, Iq, em)
    ra = alone.electrical_rates(sa, Id[1:], Iq[1:], ea)
    assert all(torch.equal(rm[k][1:], ra[k]) for k in ra)


def test_a_saturated_two_area_system_initialises_in_the_grid():
    system = two_area()
    gens = tuple(replace(g, machine=replace(g.machine, saturation=(0.1, 0.4)))
                 for g in system.generators)
    op = GridModel(replace(system, generators=gens)).operating_point()  # checks dx = 0
    op0 = GridModel(system).operating_point()
    assert bool((op.efd > op0.efd + 0.1).all())
    assert MACHINE_GROUPS[GENROU] is GENROUGroup


# ------------------------------------------------------------------------------ TGOV1
def test_tgov1_parameters_are_andes_defaults_and_validated():
    gov = TGOV1()
    assert (gov.R, gov.VMAX, gov.VMIN, gov.T1, gov.T2, gov.T3, gov.Dt) == (
        0.05, 1.2, 0.0, 0.1, 0.2, 10.0, 0.0)
    assert GOVERNOR_MODELS["tgov1"] is TGOV1 and GOVERNOR_GROUPS[TGOV1] is TGOV1Group
    with pytest.raises(FrozenInstanceError):
        gov.R = 0.1
    for bad in (dict(R=0.0), dict(T1=-0.1), dict(T3=0.0), dict(T2=-1.0), dict(Dt=-1.0),
                dict(VMIN=1.0, VMAX=1.0), dict(R=float("nan"))):
        with pytest.raises(ValueError, match=next(iter(bad)) if "VMIN" not in bad else "VMIN"):
            TGOV1(**bad)
    with pytest.raises(TypeError):
        TGOV1(R="0.05")


def _govs(*params):
    return TGOV1Group([f"G{i}.gov" for i in range(len(params))], params, dtype=DT)


def _rk4(grp, s, omega, pref, t_end, dt, record=None):
    """Fixed-step RK4 of the governor states at a constant speed; optionally the output."""
    kinds = grp.state_kinds
    x = torch.stack([s[k] for k in kinds])
    def f(x):
        r = grp.rates(dict(zip(kinds, x, strict=True)), omega, pref)
        return torch.stack([r[k] for k in kinds])
    out = [grp.output(dict(zip(kinds, x, strict=True)), omega)]
    for _ in range(round(t_end / dt)):
        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if record is not None:
            out.append(grp.output(dict(zip(kinds, x, strict=True)), omega))
    return dict(zip(kinds, x, strict=True)), torch.stack(out)


def test_tgov1_initialises_to_a_steady_state():
    grp = _govs(TGOV1(), TGOV1(R=0.04, T2=1.0, T3=5.0, Dt=0.5, VMIN=-0.2))
    tm0 = torch.tensor([[0.7, 0.0], [1.1, 0.9]], dtype=DT)
    s, pref = grp.init(tm0)
    assert grp.state_kinds == ("LAG_y", "LL_x") and grp.state_names[0] == "G0.gov.LAG_y"
    torch.testing.assert_close(pref, grp.R * tm0, rtol=0, atol=0)
    one = torch.ones_like(tm0)
    assert all(float(r.abs().max()) < 1e-14 for r in grp.rates(s, one, pref).values())
    torch.testing.assert_close(grp.output(s, one), tm0, rtol=0, atol=1e-15)


def test_tgov1_static_droop():
    """At a constant speed ``1 + Δω`` the torque settles at ``T_m0 - Δω/R - D_t Δω``."""
    p = TGOV1(R=0.05, T1=0.1, T2=0.3, T3=1.0, Dt=2.0)
    grp = _govs(p, replace(p, Dt=0.0, R=0.08))
    tm0 = torch.tensor([0.6, 0.6], dtype=DT)
    s, pref = grp.init(tm0)
    for dw in (0.004, -0.006):
        omega = torch.full_like(tm0, 1.0 + dw)
        end, _ = _rk4(grp, s, omega, pref, t_end=25.0, dt=0.01)
        expected = tm0 - dw / grp.R - grp.Dt * dw
        torch.testing.assert_close(grp.output(end, omega), expected, rtol=0, atol=1e-9)


def test_tgov1_step_response_is_the_lag_lead_lag_closed_form():
    """A reference step ``ΔP_ref`` through ``1/R``, the lag ``1/(1 + sT1)`` and the lead-lag
    ``(1 + sT2)/(1 + sT3)``: ``ΔT_m(t) = ΔP_ref/R (1 - (T1 - T2)/(T1 - T3) e^{-t/T1} -
    (T3 - T2)/(T3 - T1) e^{-t/T3})``."""
    T1, T2, T3, R = 0.1, 0.5, 1.2, 0.05
    grp = _govs(TGOV1(R=R, T1=T1, T2=T2, T3=T3))
    tm0 = torch.tensor([0.5], dtype=DT)
    s, pref = grp.init(tm0)
    dp = 0.01  # a 0.2 pu torque step: within the valve limits
    dt = 2e-3
    _, out = _rk4(grp, s, torch.ones_like(tm0), pref + dp, t_end=3.0, dt=dt, record=True)
    t = np.arange(out.shape[0]) * dt
    ref = 0.5 + dp / R * (1 - (T1 - T2) / (T1 - T3) * np.exp(-t / T1)
                          - (T3 - T2) / (T3 - T1) * np.exp(-t / T3))
    np.testing.assert_allclose(out[:, 0].numpy(), ref, rtol=0, atol=1e-8)
    # the instantaneous lead: the output jumps by nothing at t = 0 (the lag comes first)
    assert float(out[0, 0]) == 0.5


def test_tgov1_valve_limits_are_anti_windup():
    p = TGOV1(R=0.05, VMAX=1.0, VMIN=0.2, T1=0.1, T2=0.0, T3=0.1, Dt=0.0)
    grp = _govs(p)
    tm0 = torch.tensor([0.5], dtype=DT)
    s, pref = grp.init(tm0)
    low = torch.tensor([0.97], dtype=DT)  # 3 % under-speed asks for 0.5 + 0.6 pu: beyond VMAX
    end, out = _rk4(grp, s, low, pref, t_end=3.0, dt=1e-3, record=True)
    assert float(out.max()) <= 1.0 + 1e-12
    assert float(out[-1, 0]) == pytest.approx(1.0, abs=1e-9)
    at_limit = {"LAG_y": torch.tensor([1.0], dtype=DT), "LL_x": torch.tensor([1.0], dtype=DT)}
    assert float(grp.rates(at_limit, low, pref)["LAG_y"]) == 0.0  # held: no windup
    # back at nominal speed the valve closes at once (no wound-up integral to unwind)
    back = grp.rates(at_limit, torch.ones_like(low), pref)["LAG_y"]
    assert float(back) == pytest.approx((0.5 - 1.0) / 0.1)
    # an over-speed drives it to VMIN
    end, out = _rk4(grp, s, torch.tensor([1.03], dtype=DT), pref, t_end=3.0, dt=1e-3,
                    record=True)
    assert float(out.min()) >= 0.2 - 1e-12 and float(out[-1, 0]) == pytest.approx(0.2, abs=1e-9)
    # a state past a limit reads as the limit
    past = {"LAG_y": torch.tensor([1.3], dtype=DT), "LL_x": torch.tensor([1.0], dtype=DT)}
    assert float(grp.output(past, torch.ones_like(low))) == 1.0


def test_tgov1_auxiliary_input_and_damping():
    p = TGOV1(R=0.05, Dt=1.5, T2=0.0, T3=1.0)
    grp = _govs(p)
    tm0 = torch.tensor([0.4], dtype=DT)
    s, pref = grp.init(tm0)
    paux = torch.tensor([0.002], dtype=DT)
    rate = grp.rates(s, torch.ones_like(tm0), pref, paux)["LAG_y"]
    assert float(rate) == pytest.approx(0.002 / 0.05 / p.T1)
    # the damping term acts without delay
    assert float(grp.output(s, torch.tensor([1.01], dtype=DT))) == pytest.approx(0.4 - 0.015)


def test_tgov1_equilibrium_outside_the_valve_limits_is_refused():
    grp = _govs(TGOV1(), TGOV1(VMAX=0.8))
    with pytest.raises(ValueError, match=r"governor 'G1.gov'.*0.9 pu.*\[0, 0.8\]"):
        grp.init(torch.tensor([[0.5, 0.5], [0.5, 0.9]], dtype=DT))


def test_governors_import_only_params_so_system_can_import_them():
    """powersys.system may import the governor parameter classes: governors imports no
    powersys module but params and devices (machines imports system, which would close a
    cycle)."""
    import ast
    import pathlib

    import powersys.governors as gov

    tree = ast.parse(pathlib.Path(gov.__file__).read_text())
    local = {node.module for node in ast.walk(tree)
             if isinstance(node, ast.ImportFrom) and node.level == 1}
    assert local == {"params", "devices"}
    grp = _govs(TGOV1(), TGOV1(R=0.04))
    assert grp.n == 2 and grp.n_states == 4
    assert grp.state_names == ("G0.gov.LAG_y", "G1.gov.LAG_y", "G0.gov.LL_x", "G1.gov.LL_x")
    assert grp.R.dtype == DT and grp.R.tolist() == [0.05, 0.04]
