"""Kundur (1994) chapter 12 examples: published values and internal-consistency checks.

Published values are from P. Kundur, *Power System Stability and Control*, McGraw-Hill 1994,
Examples 12.2 and 12.3. They are all compared at relative tolerance 1e-3, the tolerance
docs/model.md §7 states for the published values.
For some values the printed precision is looser than this (for example -0.110 is only good to
+-0.0005, which is 4.5e-3 relative), but the computed values meet 1e-3 anyway, so no tolerance
is loosened. The largest relative error, 6.3e-4, is on -0.110.
Examples 12.4 and 12.6 have no trusted published numbers here: they are checked by limits
(KA -> 0, KSTAB -> 0), by the Jacobian of the nonlinear equations and, for Ra = 0 without
saturation, by the independent Heffron-Phillips one-axis closed forms.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from powersys.kundur import (
    PSS,
    Exciter,
    KundurMachine,
    equilibrium_state,
    example_12_2,
    example_12_3,
    example_12_4,
    example_12_6,
    initial_conditions,
    nonlinear_rhs,
    numerical_state_matrix,
    state_matrix,
)

REL = 1e-3  # docs/model.md §7: the tolerance for the published (rounded) values


def _close(computed: float, published: float, rel: float = REL) -> None:
    assert computed == pytest.approx(published, rel=rel), (computed, published)


def _match_spectra(a: np.ndarray, b: np.ndarray, tol: float) -> None:
    """Every eigenvalue of a has a partner in b (same multiset), up to tol (absolute)."""
    a, b = list(np.asarray(a, complex)), list(np.asarray(b, complex))
    assert len(a) == len(b)
    for lam in a:
        j = int(np.argmin([abs(lam - mu) for mu in b]))
        assert abs(lam - b[j]) <= tol * max(1.0, abs(lam)), (lam, b)
        b.pop(j)


def _complex_step_jacobian(machine, op, exciter=None, pss=None, h=1e-30):
    """Jacobian of nonlinear_rhs (incremental magnetisation) by complex-step differentiation:
    exact to rounding, no subtractive cancellation."""
    x0 = equilibrium_state(op, exciter, pss).astype(complex)
    n = x0.size
    J = np.empty((n, n))
    for k in range(n):
        x = x0.copy()
        x[k] += 1j * h
        f = nonlinear_rhs(machine, op, x, exciter=exciter, pss=pss, magnetization="incremental")
        J[:, k] = f.imag / h
    return J


# ------------------------------------------------------------------------------------------
# Example 12.2 (classical model) -- published values
# ------------------------------------------------------------------------------------------
def test_example_12_2_published_operating_point_and_KS():
    r = example_12_2()
    _close(r.delta0_deg, 49.92)  # computed 49.919
    _close(r.extras["E_prime"], 1.123)
    _close(r.K["KS"], 0.757)  # computed 0.75737: margin 5e-4 < 1e-3
    # statement of the example: Et = 1.0 at 36 deg, EB = 0.995 at 0 deg
    _close(r.extras["Et_angle_deg"], 36.0)
    _close(r.extras["EB"], 0.995)
    assert r.state_names == ("d_omega", "d_delta")


def test_example_12_2_published_eigenvalues():
    lam0 = example_12_2(KD=0.0).eigenvalues
    assert np.all(np.abs(lam0.real) < 1e-12)  # undamped: +-j6.39
    _close(abs(lam0[0].imag), 6.39)  # computed 6.3866: margin 5e-4
    lam10 = example_12_2(KD=10.0)
    _close(lam10.swing_mode.real, -0.714)
    _close(lam10.swing_mode.imag, 6.35)  # computed 6.3465: margin 5e-4
    assert lam10.eigenvalues[1] == np.conj(lam10.eigenvalues[0])


def test_example_12_2_power_balance_is_independent_check():
    # P = E' E_B sin(delta0) / (X'd + X_E): the classical power-angle equation must give P.
    r = example_12_2()
    P = r.extras["E_prime"] * r.extras["EB"] * math.sin(math.radians(r.delta0_deg)) / r.extras["XT"]
    assert P == pytest.approx(0.9, rel=1e-12)


# ------------------------------------------------------------------------------------------
# Example 12.3 (field circuit, constant Efd) -- published values
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "key, published",
    [
        ("K1", 0.7643),
        ("K2", 0.8649),
        ("K3", 0.3230),
        ("K4", 1.4187),
        ("K5", -0.1463),
        ("K6", 0.4168),
    ],
)
def test_example_12_3_published_K_constants(key, published):
    _close(example_12_3().K[key], published)


def test_example_12_3_published_angle_Efd_and_swing_mode():
    r = example_12_3()
    _close(r.delta0_deg, 79.13)
    _close(r.extras["Efd0"], 2.395)
    _close(r.swing_mode.real, -0.110)  # computed -0.10993: margin 6e-4
    _close(r.swing_mode.imag, 6.41)
    assert r.state_names == ("d_omega", "d_delta", "d_psi_fd")
    assert np.all(r.eigenvalues.real < 0)


def test_initial_values_satisfy_independent_identities():
    m = KundurMachine()
    op = initial_conditions(m, 0.9, 0.3, 1.0, 0.995, 0.65)
    # air-gap flux from the d-q flux components equals |E_t + (Ra + jXl) I_t|
    assert math.hypot(op.psi_ad0, op.psi_aq0) == pytest.approx(op.psi_at0, rel=1e-12)
    # air-gap torque = terminal power + armature copper loss
    assert op.Te0 == pytest.approx(0.9 + m.Ra * (0.9**2 + 0.3**2), rel=1e-12)
    # terminal power from the d-q components
    assert op.ed0 * op.id0 + op.eq0 * op.iq0 == pytest.approx(0.9, rel=1e-12)
    assert op.eq0 * op.id0 - op.ed0 * op.iq0 == pytest.approx(0.3, rel=1e-12)
    # total factor Ksd = psi_at / (psi_at + psi_I) and incremental 1/(1 + Bsat psi_I)
    psi_I = m.Asat * math.exp(m.Bsat * (op.psi_at0 - m.psiT1))
    assert op.Ksd == pytest.approx(op.psi_at0 / (op.psi_at0 + psi_I), rel=1e-12)
    assert op.Ksd_incr == pytest.approx(1.0 / (1.0 + m.Bsat * psi_I), rel=1e-12)


def test_operating_point_is_an_equilibrium_of_the_saturated_nonlinear_model():
    # The saturated model solves psi_at = |psi_ad + j psi_aq| on its own (Brent's method), so a
    # zero right-hand side checks delta0, psi_fd0, Efd0 and Te0 independently.
    m = KundurMachine()
    op = initial_conditions(m, 0.9, 0.3, 1.0, 0.995, 0.65)
    ex, ps = Exciter(), PSS()
    f = nonlinear_rhs(m, op, equilibrium_state(op, ex, ps), exciter=ex, pss=ps)
    assert np.max(np.abs(f)) < 1e-12


def test_machine_data_consistent_with_kundur_standard_parameters():
    m = KundurMachine()
    std = m.standard_parameters()
    # Kundur prints Xd 1.81, Xq 1.76, X'd 0.3, T'd0 8.0: half a unit of the last digit
    assert std["Xd"] == pytest.approx(m.Xd, abs=5e-3)
    assert std["Xq"] == pytest.approx(m.Xq, abs=5e-3)
    assert std["Xdp"] == pytest.approx(m.Xdp, abs=5e-3)  # printed 0.3; checked tighter
    assert std["Td0p"] == pytest.approx(m.Td0p, abs=0.05)


# ------------------------------------------------------------------------------------------
# closed form vs the nonlinear equations
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("case", ["12.3", "12.4", "12.6"])
def test_closed_form_equals_complex_step_jacobian_of_nonlinear_model(case):
    m = KundurMachine()
    op = initial_conditions(m, 0.9, 0.3, 1.0, 0.995, 0.65)
    ex = None if case == "12.3" else Exciter()
    ps = PSS() if case == "12.6" else None
    A, _ = state_matrix(m, op, ex, ps)
    J = _complex_step_jacobian(m, op, ex, ps)
    np.testing.assert_allclose(A, J, rtol=1e-10, atol=1e-12 * np.abs(A).max())


@pytest.mark.parametrize(
    "kw, P, Q, XE, RE",
    [
        (dict(KD=5.0), 0.6, -0.1, 0.4, 0.02),  # underexcited, lossy line, damping
        (dict(saturate_q=False, Ra=0.01), 0.95, 0.5, 0.9, 0.05),  # unsaturated q axis
        (dict(Asat=0.0), 0.5, 0.2, 0.65, 0.0),  # no saturation
    ],
)
def test_closed_form_equals_jacobian_for_other_data(kw, P, Q, XE, RE):
    m = KundurMachine(**kw)
    op = initial_conditions(m, P, Q, 1.02, XE=XE, RE=RE)
    ex, ps = Exciter(KA=50.0, TR=0.05), PSS(KSTAB=4.0, TW=2.0, T1=0.2, T2=0.05)
    A, _ = state_matrix(m, op, ex, ps)
    J = _complex_step_jacobian(m, op, ex, ps)
    np.testing.assert_allclose(A, J, rtol=1e-10, atol=1e-12 * np.abs(A).max())
    # and the public central-difference helper agrees to its truncation error
    Jc = numerical_state_matrix(m, op, ex, ps, magnetization="incremental")
    np.testing.assert_allclose(A, Jc, rtol=1e-6, atol=1e-7 * np.abs(A).max())


def test_without_saturation_closed_form_equals_jacobian_of_full_model():
    # Asat = 0: total = incremental = 1, so Kundur's linearisation is the exact Jacobian of the
    # fully nonlinear model (Brent-solved air-gap flux), taken here by central differences.
    m = KundurMachine(Asat=0.0)
    op = initial_conditions(m, 0.9, 0.3, 1.0, XE=0.65)
    ex, ps = Exciter(), PSS()
    A, _ = state_matrix(m, op, ex, ps)
    J = numerical_state_matrix(m, op, ex, ps, magnetization="saturated")
    np.testing.assert_allclose(A, J, rtol=1e-6, atol=1e-7 * np.abs(A).max())


def test_Ra0_unsaturated_matches_heffron_phillips_one_axis_closed_forms():
    # With Ra = 0 and no saturation, Kundur's field-circuit model is the one-axis (E'q) model
    # with X'd = Xl + Lad Lfd/(Lad+Lfd), T'd0 = (Lad+Lfd)/(omega0 Rfd). Its Heffron-Phillips
    # constants (de Mello-Concordia closed forms, docs/model.md §2) give the
    # same eigenvalues (state scaling psi_fd <-> E'q does not change them).
    m = KundurMachine(Ra=0.0, Asat=0.0)
    std = m.standard_parameters()
    Xd, Xq, Xdp, Td0p = std["Xd"], std["Xq"], std["Xdp"], std["Td0p"]
    P, Q, Et, XE = 0.9, 0.3, 1.0, 0.65
    It = complex(P, -Q) / Et
    EQ = Et + 1j * Xq * It
    di = math.atan2(EQ.imag, EQ.real)
    Eb = Et - 1j * XE * It
    Vb, d0 = abs(Eb), di - math.atan2(Eb.imag, Eb.real)
    phi = math.atan2(Q, P)
    Id = abs(It) * math.sin(di + phi)
    Vtd, Vtq = Et * math.sin(di), Et * math.cos(di)
    Eqp = Vtq + Xdp * Id
    Xdps, Xqs, Xds = Xdp + XE, Xq + XE, Xd + XE
    s0, c0 = math.sin(d0), math.cos(d0)
    K1 = Eqp * Vb * c0 / Xdps - Vb**2 * (Xq - Xdp) * math.cos(2 * d0) / (Xdps * Xqs)
    K2 = Vb * s0 / Xdps
    K3 = Xdps / Xds
    K4 = (Xd - Xdp) * Vb * s0 / Xdps
    K5 = (Vtd / Et) * Xq * Vb * c0 / Xqs - (Vtq / Et) * Xdp * Vb * s0 / Xdps
    K6 = (Vtq / Et) * XE / Xdps
    w0, twoH = m.omega0, 2 * m.H
    ex = Exciter()
    A_hp = np.array(
        [
            [0.0, w0, 0.0, 0.0],
            [-K1 / twoH, 0.0, -K2 / twoH, 0.0],
            [-K4 / Td0p, 0.0, -1.0 / (K3 * Td0p), -ex.KA / Td0p],
            [K5 / ex.TR, 0.0, K6 / ex.TR, -1.0 / ex.TR],
        ]
    )
    op = initial_conditions(m, P, Q, Et, XE=XE)
    assert math.radians(example_12_3(machine=m).delta0_deg) == pytest.approx(d0, rel=1e-12)
    A3, _ = state_matrix(m, op)
    _match_spectra(np.linalg.eigvals(A3), np.linalg.eigvals(A_hp[:3, :3]), 1e-9)
    A4, _ = state_matrix(m, op, ex)
    _match_spectra(np.linalg.eigvals(A4), np.linalg.eigvals(A_hp), 1e-9)


# ------------------------------------------------------------------------------------------
# Examples 12.4 and 12.6: limits and structure
# ------------------------------------------------------------------------------------------
def test_KA_to_zero_recovers_example_12_3_plus_transducer_pole():
    ex = Exciter(KA=0.0, TR=0.02)
    lam = example_12_4(exciter=ex).eigenvalues
    expected = np.append(example_12_3().eigenvalues, -1.0 / ex.TR)
    _match_spectra(lam, expected, 1e-10)
    # and continuity: a tiny gain moves the modes only slightly
    lam_small = example_12_4(exciter=Exciter(KA=1e-6, TR=0.02)).eigenvalues
    _match_spectra(lam_small, expected, 1e-5)


def test_KSTAB_to_zero_recovers_example_12_4_plus_pss_poles():
    ps = PSS(KSTAB=0.0)
    lam = example_12_6(pss=ps).eigenvalues
    expected = np.concatenate([example_12_4().eigenvalues, [-1.0 / ps.TW, -1.0 / ps.T2]])
    _match_spectra(lam, expected, 1e-10)


def test_avr_destabilises_and_pss_restores_the_swing_mode():
    # Kundur's narrative of Examples 12.4/12.6: KA = 200 with K5 < 0 gives negative damping
    # of the swing mode, the PSS damps it. Signs only (no published numbers asserted).
    r3, r4, r6 = example_12_3(), example_12_4(), example_12_6()
    assert r3.K["K5"] < 0
    assert r4.swing_mode.real > 0
    assert np.all(r6.eigenvalues.real < 0)
    assert r6.damping_ratio > 0.1 > r3.damping_ratio > 0 > r4.damping_ratio
    assert r4.state_names[-1] == "d_v1" and len(r6.state_names) == 6


def test_result_is_readable_and_read_only():
    r = example_12_3()
    text = r.table()
    assert "K1" in text and "Example 12.3" in text and "swing mode" in text
    assert r.A.dtype == np.float64 and r.eigenvalues.dtype == np.complex128
    with pytest.raises(ValueError):
        r.A[0, 0] = 1.0
    # eigenvalues sorted by decreasing real part
    assert np.all(np.diff(r.eigenvalues.real) <= 1e-12)


# ------------------------------------------------------------------------------------------
# bad input
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "field, value",
    [
        ("Xd", 0.0),
        ("Xq", -1.0),
        ("Xdp", 0.0),
        ("Xl", -0.1),
        ("Td0p", 0.0),
        ("H", -3.5),
        ("Lad", 0.0),
        ("Laq", float("nan")),
        ("Lfd", -0.1),
        ("Rfd", 0.0),
        ("f0", float("inf")),
        ("psiT1", 0.0),
        ("Ra", -0.001),
        ("KD", -1.0),
        ("Asat", -0.1),
        ("Bsat", -1.0),
    ],
)
def test_machine_rejects_bad_values_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        KundurMachine(**{field: value})


def test_machine_rejects_inconsistent_reactances_and_wrong_types():
    with pytest.raises(ValueError, match="Xdp"):
        KundurMachine(Xdp=2.0)
    with pytest.raises(ValueError, match="Xq"):
        KundurMachine(Xq=0.1)
    with pytest.raises(TypeError, match="H"):
        KundurMachine(H="3.5")  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "cls, field, value",
    [
        (Exciter, "TR", 0.0),
        (Exciter, "KA", -1.0),
        (PSS, "TW", 0.0),
        (PSS, "T1", -0.1),
        (PSS, "T2", 0.0),
        (PSS, "KSTAB", -9.5),
    ],
)
def test_controllers_reject_bad_values(cls, field, value):
    with pytest.raises(ValueError, match=field):
        cls(**{field: value})


def test_functions_reject_bad_arguments():
    m = KundurMachine()
    with pytest.raises(ValueError, match="EB"):
        initial_conditions(m, 0.9, 0.3, 1.0, EB=1.2, XE=0.65)
    with pytest.raises(ValueError, match="XE"):
        initial_conditions(m, 0.9, 0.3, 1.0, XE=0.0)
    with pytest.raises(ValueError, match="Et"):
        initial_conditions(m, 0.9, 0.3, -1.0)
    with pytest.raises(ValueError, match="KD"):
        example_12_2(KD=-1.0)
    op = initial_conditions(m, 0.9, 0.3, 1.0)
    with pytest.raises(ValueError, match="exciter"):
        state_matrix(m, op, pss=PSS())
    with pytest.raises(ValueError, match="saturation"):
        state_matrix(m, op, saturation="partial")
    with pytest.raises(ValueError, match="shape"):
        nonlinear_rhs(m, op, np.zeros(4))
    with pytest.raises(ValueError, match="magnetization"):
        nonlinear_rhs(m, op, equilibrium_state(op), magnetization="linear")
