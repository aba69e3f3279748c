"""Tests of powersys.modal against closed forms, scipy.linalg.eig and finite differences."""

from __future__ import annotations

import io
import json
import math
import warnings

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest
import scipy.linalg
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib.figure import Figure
from scipy.optimize import linear_sum_assignment

from powersys.modal import (
    MODE_LABELS,
    ModalResult,
    RotorModes,
    damping_ratio,
    label_modes,
    min_damping,
    modal_analysis,
    plot_s_plane,
    rotor_modes,
)

F64 = torch.float64
F32 = torch.float32


# --------------------------------------------------------------------------------------------
# helpers (independent references)
# --------------------------------------------------------------------------------------------
def oscillator(zeta: float, omega: float) -> np.ndarray:
    """x'' + 2 zeta omega x' + omega^2 x = 0 in companion form: eigenvalues -zeta w +- j w_d."""
    return np.array([[0.0, 1.0], [-(omega**2), -2.0 * zeta * omega]])


def random_matrix(n: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).standard_normal((n, n))


def match(ours: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One-to-one matching of two eigenvalue sets (Hungarian on |difference|)."""
    cost = np.abs(ours[:, None] - ref[None, :])
    rows, cols = linear_sum_assignment(cost)
    return rows, cols


def scipy_participation(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues and normalised |participation| from scipy's left/right eigenvectors.

    scipy returns left eigenvectors u_i with u_i^H A = lambda_i u_i^H, so the row left
    eigenvector is psi_i = u_i^H / (u_i^H v_i), and p_ki = |v_ki psi_ik|.
    """
    lam, vl, vr = scipy.linalg.eig(A, left=True, right=True)
    psi = vl.conj().T  # rows
    psi = psi / np.sum(psi * vr.T, axis=1, keepdims=True)
    raw = np.abs(vr * psi.T)
    return lam, raw / raw.sum(axis=0, keepdims=True)


def heffron_phillips(D: float = 0.0, TA: float = 0.05, KA: float = 200.0) -> np.ndarray:
    """5-state Heffron-Phillips SMIB model with a static exciter and a voltage transducer.

    States (delta, omega, Eq1, Efd, vm); K1..K6 of Kundur (1994) Example 12.3, H = 3.5 s,
    T'd0 = 8 s, TR = 0.02 s, omega0 = 2 pi 60 rad/s.
    """
    K1, K2, K3, K4, K5, K6 = 0.7643, 0.8649, 0.3230, 1.4187, -0.1463, 0.4168
    H, Td0, TR, w0 = 3.5, 8.0, 0.02, 2 * np.pi * 60
    return np.array(
        [
            [0.0, w0, 0.0, 0.0, 0.0],
            [-K1 / (2 * H), -D / (2 * H), -K2 / (2 * H), 0.0, 0.0],
            [-K4 / Td0, 0.0, -1.0 / (K3 * Td0), 1.0 / Td0, 0.0],
            [0.0, 0.0, 0.0, -1.0 / TA, -KA / TA],
            [K5 / TR, 0.0, K6 / TR, 0.0, -1.0 / TR],
        ]
    )


HP_NAMES = ("delta", "omega", "Eq1", "Efd", "vm")


# --------------------------------------------------------------------------------------------
# closed forms
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("dtype", [F32, F64])
@pytest.mark.parametrize("zeta,f_n", [(0.05, 0.5), (0.3, 1.2), (0.7, 2.0), (-0.1, 1.0)])
def test_second_order_oscillator_closed_form(dtype, zeta, f_n):
    omega = 2 * math.pi * f_n
    res = modal_analysis(torch.as_tensor(oscillator(zeta, omega), dtype=dtype), ["delta", "omega"])
    wd = omega * math.sqrt(1 - zeta**2)
    expected = np.array([complex(-zeta * omega, wd), complex(-zeta * omega, -wd)])
    rtol = 1e-5 if dtype == F32 else 1e-12
    assert res.eigenvalues.dtype == (torch.complex64 if dtype == F32 else torch.complex128)
    assert res.damping.dtype == dtype and res.participation.dtype == dtype
    np.testing.assert_allclose(res.eigenvalues.numpy(), expected, rtol=rtol)
    np.testing.assert_allclose(res.damping.numpy(), [zeta, zeta], rtol=rtol, atol=rtol)
    np.testing.assert_allclose(res.frequency_hz.numpy(), [wd / (2 * math.pi)] * 2, rtol=rtol)
    # 2x2: complex participation p_11 = (lambda_1 - a_22)/(lambda_1 - lambda_2) and p_21 = 1 - p_11
    # have equal modulus 1/(2 sqrt(1 - zeta^2)), so the normalised factors are 1/2 each
    np.testing.assert_allclose(res.participation.numpy(), np.full((2, 2), 0.5), rtol=rtol)
    assert int(res.em_index) == 0  # positive-frequency member
    assert float(res.em_eigenvalue.imag) > 0
    np.testing.assert_allclose(float(res.em_damping), zeta, rtol=rtol, atol=rtol)
    np.testing.assert_allclose(float(res.em_frequency_hz), wd / (2 * math.pi), rtol=rtol)


@pytest.mark.parametrize("KD,expected", [(0.0, complex(0.0, 6.39)), (10.0, complex(-0.714, 6.35))])
def test_kundur_example_12_2_classical_model(KD, expected):
    """Kundur (1994) Example 12.2: classical SMIB model, K_S = 0.757 pu/rad, H = 3.5 s, 60 Hz.

    Published eigenvalues: +-j6.39 (KD = 0) and -0.714 +- j6.35 (KD = 10), given to 3 figures.
    """
    KS, H, w0 = 0.757, 3.5, 2 * math.pi * 60
    A = np.array([[0.0, w0], [-KS / (2 * H), -KD / (2 * H)]])
    res = modal_analysis(A, ["delta", "omega"])
    lam = complex(res.em_eigenvalue)
    # rel 1e-3 (Kundur's values have three figures; K_S itself is rounded)
    assert lam == pytest.approx(expected, rel=1e-3)
    assert complex(res.eigenvalues[1]) == pytest.approx(lam.conjugate())
    assert float(res.em_damping) == pytest.approx(-lam.real / abs(lam), rel=1e-12)


def block_system() -> tuple[np.ndarray, list[str], np.ndarray, np.ndarray]:
    """Block-diagonal A with known modes, states shuffled by a permutation."""
    z1, w1, z2, w2 = 0.05, 2 * math.pi * 1.1, 0.4, 2 * math.pi * 0.3
    blocks = [oscillator(z1, w1), np.array([[-3.0]]), oscillator(z2, w2), np.array([[0.5]])]
    A0 = scipy.linalg.block_diag(*blocks)
    names0 = ["delta", "omega", "x_real", "y1", "y2", "x_unstable"]
    perm = np.array([3, 0, 5, 2, 4, 1])  # new state i is old state perm[i]
    A = A0[np.ix_(perm, perm)]
    names = [names0[p] for p in perm]
    wd1, wd2 = w1 * math.sqrt(1 - z1**2), w2 * math.sqrt(1 - z2**2)
    # sorted by real part descending, conjugate pairs with +Im first
    expected = np.array(
        [
            0.5,
            complex(-z1 * w1, wd1),
            complex(-z1 * w1, -wd1),
            complex(-z2 * w2, wd2),
            complex(-z2 * w2, -wd2),
            -3.0,
        ]
    )
    zetas = np.array([-1.0, z1, z1, z2, z2, 1.0])
    return A, names, expected, zetas


def test_block_diagonal_known_modes_and_participation():
    A, names, expected, zetas = block_system()
    res = modal_analysis(A, names)
    np.testing.assert_allclose(res.eigenvalues.numpy(), expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(res.damping.numpy(), zetas, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(
        res.frequency_hz.numpy(), np.abs(expected.imag) / (2 * np.pi), rtol=1e-12, atol=1e-14
    )
    p = res.participation.numpy()
    idx = {s: names.index(s) for s in names}
    # decoupled first-order states own their modes completely
    assert p[idx["x_unstable"], 0] == pytest.approx(1.0, abs=1e-12)
    assert p[idx["x_real"], 5] == pytest.approx(1.0, abs=1e-12)
    # oscillator blocks: 1/2 each inside the block, 0 outside
    for mode in (1, 2):
        assert p[idx["delta"], mode] == pytest.approx(0.5, abs=1e-12)
        assert p[idx["omega"], mode] == pytest.approx(0.5, abs=1e-12)
        assert p[idx["y1"], mode] == pytest.approx(0.0, abs=1e-12)
    for mode in (3, 4):
        assert p[idx["y1"], mode] == pytest.approx(0.5, abs=1e-12)
        assert p[idx["y2"], mode] == pytest.approx(0.5, abs=1e-12)
        assert p[idx["delta"], mode] == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(p.sum(axis=0), np.ones(6), rtol=1e-12)
    assert int(res.em_index) == 1
    assert res.dominant_states(0, top=1) == [("x_unstable", pytest.approx(1.0, abs=1e-12))]
    top = res.dominant_states(None, top=2)  # EM mode
    assert {name for name, _ in top} == {"delta", "omega"}


def test_damping_well_defined_for_zero_real_and_imaginary_eigenvalues():
    # eigenvalues 0 and -1
    res = modal_analysis(np.array([[0.0, 1.0], [0.0, -1.0]]), ["delta", "omega"])
    np.testing.assert_allclose(res.eigenvalues.numpy(), [0.0, -1.0], atol=1e-15)
    np.testing.assert_array_equal(res.damping.numpy(), [0.0, 1.0])
    # real positive and negative
    res = modal_analysis(np.diag([2.0, -3.0]), ["delta", "omega"])
    np.testing.assert_array_equal(res.damping.numpy(), [-1.0, 1.0])
    np.testing.assert_array_equal(res.frequency_hz.numpy(), [0.0, 0.0])
    # undamped oscillator on the imaginary axis: zeta = 0, f = 2 / (2 pi)
    res = modal_analysis(np.array([[0.0, 1.0], [-4.0, 0.0]]), ["delta", "omega"])
    np.testing.assert_allclose(res.damping.numpy(), [0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(res.frequency_hz.numpy(), [1 / np.pi] * 2, rtol=1e-13)
    # damping_ratio itself at the origin: 0, finite (zero) gradient
    lam = torch.zeros(3, dtype=torch.complex128, requires_grad=True)
    z = damping_ratio(lam)
    assert torch.equal(z.detach(), torch.zeros(3, dtype=F64))
    z.sum().backward()
    assert torch.isfinite(torch.view_as_real(lam.grad)).all()
    # zero_tol maps tiny rounding noise to zeta = 0
    noisy = torch.tensor([1e-9 + 0j, -1e-9 + 0j, -1 + 0j])
    np.testing.assert_array_equal(damping_ratio(noisy, zero_tol=1e-6).numpy(), [0.0, 0.0, 1.0])


def test_min_damping_closed_form_and_frequency_filter():
    lam = torch.tensor(
        [0.5 + 0j, -0.001 + 0.3j, -0.001 - 0.3j, -1 + 1j, -1 - 1j, -0.1 + 5j, -0.1 - 5j],
        dtype=torch.complex128,
    )
    z_slow = 0.001 / math.hypot(0.001, 0.3)  # 0.3 rad/s = 0.0477 Hz
    z_osc = 0.1 / math.hypot(0.1, 5.0)  # 5 rad/s = 0.796 Hz
    assert float(min_damping(lam)) == pytest.approx(-1.0)  # the unstable real mode counts
    assert float(min_damping(lam, min_freq_hz=0.04)) == pytest.approx(z_slow, rel=1e-14)
    # 0.1 Hz excludes the real mode and the 0.0477 Hz pair; 1 rad/s = 0.159 Hz passes
    assert float(min_damping(lam, min_freq_hz=0.1)) == pytest.approx(z_osc, rel=1e-14)
    # 0.5 Hz leaves only the 0.796 Hz pair
    assert float(min_damping(lam, min_freq_hz=0.5)) == pytest.approx(z_osc, rel=1e-14)
    # nothing counts: 1.0
    assert float(min_damping(lam, min_freq_hz=10.0)) == 1.0
    # batched
    batch = torch.stack([lam, torch.full_like(lam, -2.0)])
    np.testing.assert_allclose(min_damping(batch, 0.1).numpy(), [z_osc, 1.0], rtol=1e-14)


# --------------------------------------------------------------------------------------------
# against scipy, sorting, eigenvector identities
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("n,seed", [(2, 0), (5, 1), (8, 2), (12, 3)])
def test_eigenvalues_and_participation_match_scipy(n, seed):
    A = random_matrix(n, seed)
    res = modal_analysis(A, [f"x{i}" for i in range(n)], em_states=("x0",))
    ours = res.eigenvalues.numpy()
    lam_ref, p_ref = scipy_participation(A)
    rows, cols = match(ours, lam_ref)
    scale = max(1.0, np.abs(lam_ref).max())
    np.testing.assert_allclose(ours[rows], lam_ref[cols], rtol=0, atol=1e-11 * scale)
    np.testing.assert_allclose(res.participation.numpy()[:, rows], p_ref[:, cols], atol=1e-9)


@pytest.mark.parametrize("seed", range(6))
def test_sort_order_real_part_descending_pairs_adjacent(seed):
    A = torch.as_tensor(random_matrix(9, 100 + seed))
    lam = modal_analysis(A, [f"x{i}" for i in range(9)], em_states=("x0",)).eigenvalues.numpy()
    assert np.all(np.diff(lam.real) <= 0)
    i = 0
    while i < len(lam):
        if lam[i].imag > 0:
            assert lam[i + 1] == np.conj(lam[i])  # LAPACK returns exact conjugate pairs
            i += 2
        else:
            assert lam[i].imag == 0
            i += 1


@pytest.mark.parametrize("dtype", [F32, F64])
def test_eigenvector_identities(dtype):
    A = torch.as_tensor(random_matrix(7, 7), dtype=dtype)
    res = modal_analysis(A, [f"x{i}" for i in range(7)], em_states=("x0",))
    V, W, lam = res.right, res.left, res.eigenvalues
    Ac = A.to(V.dtype)
    tol = 2e-5 if dtype == F32 else 1e-12
    eye = torch.eye(7, dtype=V.dtype)
    assert torch.allclose(W @ V, eye, atol=tol)
    assert torch.allclose(Ac @ V, V * lam.unsqueeze(-2), atol=tol * 10)
    assert torch.allclose(W @ Ac, lam.unsqueeze(-1) * W, atol=tol * 10)
    # unit columns, largest-modulus entry real positive
    assert torch.allclose(torch.linalg.vector_norm(V, dim=-2), torch.ones(7, dtype=dtype), atol=tol)
    piv = torch.gather(V, -2, V.abs().argmax(dim=-2, keepdim=True))
    assert torch.all(piv.real > 0) and torch.allclose(piv.imag, torch.zeros_like(piv.real))


@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 10))
@settings(max_examples=40, deadline=None)
def test_property_participation_columns_sum_to_one(seed, n):
    A = random_matrix(n, seed) * 10.0
    res = modal_analysis(A, [f"x{i}" for i in range(n)], em_states=("x0",))
    p = res.participation
    assert torch.all(p >= 0)
    assert torch.allclose(p.sum(dim=-2), torch.ones(n, dtype=F64), atol=1e-12)
    assert torch.allclose(res.left @ res.right, torch.eye(n, dtype=torch.complex128), atol=1e-8)


def test_batched_equals_loop():
    n = 5
    rng = np.random.default_rng(11)
    A = torch.as_tensor(rng.standard_normal((3, 4, n, n)))
    names = ["delta", "omega", "a", "b", "c"]
    res = modal_analysis(A, names)
    assert res.batch_shape == (3, 4)
    assert res.eigenvalues.shape == (3, 4, n) and res.participation.shape == (3, 4, n, n)
    assert res.em_index.shape == (3, 4) and res.em_index.dtype == torch.int64
    for i in range(3):
        for j in range(4):
            one = modal_analysis(A[i, j], names)
            sel = res.select((i, j))
            for field in (
                "eigenvalues",
                "damping",
                "frequency_hz",
                "right",
                "left",
                "participation",
            ):
                assert torch.allclose(
                    getattr(sel, field), getattr(one, field), rtol=1e-12, atol=1e-12
                ), field
            assert int(res.em_index[i, j]) == int(one.em_index)
            assert complex(res.em_eigenvalue[i, j]) == pytest.approx(complex(one.em_eigenvalue))


def test_float32_agrees_with_float64():
    A, names, _, _ = block_system()
    A = A + 0.01 * random_matrix(6, 5)  # couple the blocks
    r64 = modal_analysis(torch.as_tensor(A, dtype=F64), names)
    r32 = modal_analysis(torch.as_tensor(A, dtype=F32), names)
    assert r32.eigenvalues.dtype == torch.complex64 and r32.damping.dtype == F32
    scale = float(r64.eigenvalues.abs().max())
    assert torch.allclose(r32.eigenvalues.to(torch.complex128), r64.eigenvalues, atol=1e-5 * scale)
    assert torch.allclose(r32.participation.double(), r64.participation, atol=1e-4)
    assert torch.equal(r32.em_index, r64.em_index)


def test_numpy_and_integer_inputs():
    A = np.array([[0, 1], [-4, -1]])
    res = modal_analysis(A, ["delta", "omega"])
    assert res.damping.dtype == torch.get_default_dtype()  # integers -> default float dtype
    ref = np.sort_complex(np.linalg.eigvals(A.astype(float)))
    np.testing.assert_allclose(np.sort_complex(res.eigenvalues.numpy()), ref, rtol=1e-6)
    res32 = modal_analysis(A.astype(np.float32), ["delta", "omega"])
    assert res32.eigenvalues.dtype == torch.complex64


# --------------------------------------------------------------------------------------------
# the electromechanical mode
# --------------------------------------------------------------------------------------------
def test_em_mode_heffron_phillips_mixed_modes():
    """Strongly mixed modes: the least damped mode is exciter-dominated, not the EM mode."""
    A = heffron_phillips(D=20.0, TA=0.4)
    res = modal_analysis(A, HP_NAMES)
    lam_ref, p_ref = scipy_participation(A)
    em_ref = p_ref[0] + p_ref[1]  # delta + omega
    osc = lam_ref.imag > 1e-9
    k_ref = np.flatnonzero(osc)[np.argmax(em_ref[osc])]
    assert complex(res.em_eigenvalue) == pytest.approx(lam_ref[k_ref], rel=1e-10)
    # the naive choice (least damped oscillatory mode) would be a different mode
    zeta_ref = -lam_ref.real / np.abs(lam_ref)
    k_naive = np.flatnonzero(osc)[np.argmin(zeta_ref[osc])]
    assert abs(lam_ref[k_naive] - lam_ref[k_ref]) > 1.0
    assert float(res.em_damping) > float(res.damping[0])


def test_em_mode_heffron_phillips_high_gain_avr():
    """High-gain AVR (KA = 200): the EM mode is the least damped one and near omega_n."""
    A = heffron_phillips()
    res = modal_analysis(A, HP_NAMES)
    lam_ref, p_ref = scipy_participation(A)
    osc = lam_ref.imag > 1e-9
    k_ref = np.flatnonzero(osc)[np.argmax((p_ref[0] + p_ref[1])[osc])]
    assert complex(res.em_eigenvalue) == pytest.approx(lam_ref[k_ref], rel=1e-10)
    names = {name for name, _ in res.dominant_states(None, top=2)}
    assert names == {"delta", "omega"}


def test_em_prefers_oscillatory_over_real_mode_with_more_em_participation():
    # delta alone in a real mode (participation 1), omega in an oscillator with y (1/2 each)
    A = scipy.linalg.block_diag(np.array([[-1.0]]), oscillator(0.2, 5.0))
    res = modal_analysis(A, ["delta", "omega", "y"])
    assert float(res.em_eigenvalue.imag) > 0
    assert float(res.em_damping) == pytest.approx(0.2, rel=1e-12)
    assert float(res.participation[0, int(res.em_index)]) == pytest.approx(0.0, abs=1e-12)


def test_em_without_oscillatory_modes_takes_largest_participation():
    # upper-triangular: real eigenvalues -1 (state a), -2 (delta), -5 (omega)
    A = np.array([[-1.0, 0.3, 0.2], [0.0, -2.0, 0.4], [0.0, 0.0, -5.0]])
    names = ["a", "delta", "omega"]
    res = modal_analysis(A, names)
    lam_ref, p_ref = scipy_participation(A)
    k_ref = np.argmax(p_ref[1] + p_ref[2])
    assert complex(res.em_eigenvalue) == pytest.approx(lam_ref[k_ref], rel=1e-12)
    assert float(res.em_frequency_hz) == 0.0
    # custom em_states, exact name match
    res_a = modal_analysis(A, names, em_states=("a",))
    assert complex(res_a.em_eigenvalue) == pytest.approx(-1.0)
    assert res_a.em_states == ("a",)


# --------------------------------------------------------------------------------------------
# gradients
# --------------------------------------------------------------------------------------------
def _distinct_matrix(n: int, seed: int) -> torch.Tensor:
    A = random_matrix(n, seed)
    lam = np.linalg.eigvals(A)
    gaps = np.abs(lam[:, None] - lam[None, :]) + np.eye(n) * 1e9
    assert gaps.min() > 0.05  # distinct eigenvalues: eig is differentiable here
    return torch.as_tensor(A, dtype=F64)


def test_gradient_of_min_damping_matches_finite_differences():
    A = _distinct_matrix(5, 21).requires_grad_(True)
    f = lambda a: min_damping(torch.linalg.eigvals(a), min_freq_hz=0.01)  # noqa: E731
    assert torch.autograd.gradcheck(f, (A,), eps=1e-6, atol=1e-6, rtol=1e-5)
    # an explicit central difference on one entry, as a second opinion
    (g,) = torch.autograd.grad(f(A), A)
    h = 1e-6
    E = torch.zeros_like(A)
    E[1, 2] = h
    fd = (f(A.detach() + E) - f(A.detach() - E)) / (2 * h)
    assert float(g[1, 2]) == pytest.approx(float(fd), rel=1e-5, abs=1e-9)


def test_gradient_of_em_damping_through_modal_analysis():
    A = torch.as_tensor(heffron_phillips(D=5.0), dtype=F64).requires_grad_(True)
    f = lambda a: modal_analysis(a, HP_NAMES).em_damping  # noqa: E731
    assert torch.autograd.gradcheck(f, (A,), eps=1e-7, atol=1e-6, rtol=1e-5)


def test_gradient_of_damping_ratio():
    lam = torch.tensor(
        [-0.3 + 2j, 1.0 - 0.5j, -2.0 + 0j], dtype=torch.complex128, requires_grad=True
    )
    assert torch.autograd.gradcheck(damping_ratio, (lam,))


# --------------------------------------------------------------------------------------------
# reporting
# --------------------------------------------------------------------------------------------
def test_table_and_to_dict():
    res = modal_analysis(heffron_phillips(), HP_NAMES)
    text = res.table(top=3)
    lines = text.splitlines()
    assert len(lines) == 2 + 5
    for name in ("delta", "omega", "Eq1", "vm"):
        assert name in text
    em = int(res.em_index)
    assert lines[2 + em].split()[0] == f"{em}*"
    assert sum("*" in line.split()[0] for line in lines[2:]) == 1
    d = res.to_dict()
    d2 = json.loads(json.dumps(d))
    assert d2["state_names"] == list(HP_NAMES)
    assert d2["em_index"] == em
    assert d2["em_damping"] == pytest.approx(float(res.em_damping))
    assert len(d2["participation"]) == 5 and len(d2["participation"][0]) == 5
    assert d2["eigenvalues_imag"][em] > 0


def test_table_with_labels_marks_the_swing_modes_and_gives_the_em_share():
    """With labels the table stars the upper member of every mode labelled "swing" (not the
    largest-participation pick) and lists the EM states' share, the column sum of their
    participation factors (rotor_modes' rotor_participation)."""
    res = modal_analysis(heffron_phillips(), HP_NAMES)
    lam = res.eigenvalues
    em = int(res.em_index)
    other = next(i for i in range(5) if i != em and float(lam[i].imag) >= 0)
    labels = ["other"] * 5
    labels[other] = "swing"
    lines = res.table(labels=labels).splitlines()
    assert [ln.split()[0] for ln in lines[2:] if "*" in ln.split()[0]] == [f"{other}*"]
    share = rotor_modes(res).rotor_participation
    for i, line in enumerate(lines[2:]):
        cells = line.split()
        assert cells[5] == labels[i]
        assert float(cells[6]) == pytest.approx(float(share[i]), abs=5e-4)
    with pytest.raises(ValueError, match="one label per mode"):
        res.table(labels=["swing"] * 4)


def test_batched_reporting_needs_an_index():
    A = torch.stack([torch.as_tensor(heffron_phillips(D=d)) for d in (0.0, 10.0)])
    res = modal_analysis(A, HP_NAMES)
    with pytest.raises(ValueError, match="index"):
        res.table()
    with pytest.raises(ValueError, match="index"):
        res.dominant_states(0)
    with pytest.raises(ValueError, match="index"):
        res.table(index=5)
    assert res.table(index=1) == modal_analysis(A[1], HP_NAMES).table()
    d = json.loads(json.dumps(res.to_dict()))
    assert d["batch_shape"] == [2] and len(d["em_damping"]) == 2


def test_repr_and_type():
    res = modal_analysis(oscillator(0.1, 3.0), ["delta", "omega"])
    assert isinstance(res, ModalResult) and "n_states=2" in repr(res)


# --------------------------------------------------------------------------------------------
# bad input
# --------------------------------------------------------------------------------------------
def test_bad_inputs_raise_naming_the_argument():
    good = np.eye(2)
    with pytest.raises(ValueError, match="A must have shape"):
        modal_analysis(np.zeros((2, 3)), ["delta", "omega"])
    with pytest.raises(ValueError, match="A must have shape"):
        modal_analysis(np.zeros(3), ["delta", "omega", "x"])
    with pytest.raises(ValueError, match="A must be finite"):
        modal_analysis(np.array([[np.nan, 0.0], [0.0, 1.0]]), ["delta", "omega"])
    with pytest.raises(ValueError, match="A must be finite"):
        modal_analysis(np.array([[np.inf, 0.0], [0.0, 1.0]]), ["delta", "omega"])
    with pytest.raises(ValueError, match="state_names"):
        modal_analysis(good, ["delta"])
    with pytest.raises(ValueError, match="state_names must be unique"):
        modal_analysis(good, ["delta", "delta"])
    with pytest.raises(TypeError, match="state_names"):
        modal_analysis(good, "delta")
    with pytest.raises(ValueError, match="em_states"):
        modal_analysis(good, ["a", "b"])
    with pytest.raises(TypeError, match="A must be real"):
        modal_analysis(torch.eye(2, dtype=torch.complex128), ["delta", "omega"])
    with pytest.raises(ValueError, match="osc_tol"):
        modal_analysis(good, ["delta", "omega"], osc_tol=-1.0)
    with pytest.raises(ValueError, match="min_freq_hz"):
        min_damping(torch.tensor([-1 + 1j]), min_freq_hz=-0.1)


def test_near_defective_matrix_warns():
    with pytest.warns(RuntimeWarning, match="defective"):
        modal_analysis(np.array([[-1.0, 1.0], [0.0, -1.0]]), ["delta", "omega"])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        modal_analysis(oscillator(0.1, 3.0), ["delta", "omega"])  # no warning when fine


# --------------------------------------------------------------------------------------------
# plot
# --------------------------------------------------------------------------------------------
def test_plot_s_plane_figure_rays_and_labels():
    import matplotlib.pyplot as plt

    before = plt.get_fignums()
    sets = {
        "no control": modal_analysis(heffron_phillips(), HP_NAMES).eigenvalues,
        "damped": np.array([-1 + 6j, -1 - 6j, -20 + 0j]),
    }
    fig = plot_s_plane(sets, zeta_lines=(0.1, 0.3), title="test")
    assert isinstance(fig, Figure)
    assert plt.get_fignums() == before  # no pyplot state touched
    (ax,) = fig.axes
    assert "σ" in ax.get_xlabel() and "ω" in ax.get_ylabel()
    assert ax.get_title() == "test"
    labels = [line.get_label() for line in ax.lines]
    assert "no control" in labels and "damped" in labels
    for zeta in (0.1, 0.3):
        (ray,) = [ln for ln in ax.lines if ln.get_label() == f"ζ = {zeta:g}"]
        x, y = np.asarray(ray.get_xdata()), np.asarray(ray.get_ydata())
        far = np.abs(x) + np.abs(y) > 0
        assert np.all(x[far] < 0)  # left half plane
        np.testing.assert_allclose(-x[far] / np.hypot(x[far], y[far]), zeta, rtol=1e-12)
        assert np.any(y[far] > 0) and np.any(y[far] < 0)
    # the imaginary axis is drawn
    assert any(np.allclose(ln.get_xdata(), 0.0) for ln in ax.lines if len(ln.get_xdata()) == 2)
    # markers hold the data
    (pts,) = [ln for ln in ax.lines if ln.get_label() == "damped"]
    np.testing.assert_allclose(pts.get_xdata(), [-1, -1, -20])
    x_lo, x_hi = ax.get_xlim()
    assert x_lo < -20 and x_hi > 0.73  # all points visible
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    assert buf.getvalue()[:4] == b"\x89PNG"


def test_plot_s_plane_list_input_and_errors():
    fig = plot_s_plane([np.array([-1 + 1j]), torch.tensor([-2 + 0j])], labels=["a", "b"])
    labels = [ln.get_label() for ln in fig.axes[0].lines]
    assert "a" in labels and "b" in labels
    fig2 = Figure()
    ax = fig2.add_subplot()
    assert plot_s_plane(np.array([-1 + 2j]), ax=ax) is fig2
    with pytest.raises(ValueError, match="labels"):
        plot_s_plane([np.array([-1 + 1j])], labels=["a", "b"])
    with pytest.raises(ValueError, match="labels"):
        plot_s_plane({"a": np.array([-1 + 1j])}, labels=["a"])
    with pytest.raises(ValueError, match="zeta_lines"):
        plot_s_plane([np.array([-1 + 1j])], zeta_lines=(1.5,))
    with pytest.raises(ValueError, match="finite"):
        plot_s_plane([np.array([np.nan + 1j])])


# --------------------------------------------------------------------------------------------
# frequency band of min_damping (EM band vs all oscillatory modes)
# --------------------------------------------------------------------------------------------
def _modes_with(freqs_hz, zetas):
    out = []
    for f, z in zip(freqs_hz, zetas, strict=True):
        wd = 2 * math.pi * f
        wn = wd / math.sqrt(1 - z * z)
        out += [complex(-z * wn, wd), complex(-z * wn, -wd)]
    return out


def test_min_damping_band_em_versus_all_oscillatory():
    # 0.05 Hz farm-like mode (zeta 0.02), 0.8 Hz swing (0.25), 1.9 Hz (0.15), 3.5 Hz control (0.04)
    lam = torch.tensor(_modes_with([0.05, 0.8, 1.9, 3.5], [0.02, 0.25, 0.15, 0.04]) + [-3.0],
                       dtype=torch.complex128)
    assert float(min_damping(lam, 0.1, 2.0)) == pytest.approx(0.15, rel=1e-12)  # EM band
    assert float(min_damping(lam, 0.1)) == pytest.approx(0.04, rel=1e-12)  # all oscillatory
    assert float(min_damping(lam, 0.0, 2.0)) == pytest.approx(0.02, rel=1e-12)
    assert float(min_damping(lam, 0.5, 1.0)) == pytest.approx(0.25, rel=1e-12)
    assert float(min_damping(lam, 2.0, 3.0)) == 1.0  # nothing in the band
    # the band edges are inclusive
    assert float(min_damping(lam, 0.1, 1.9)) == pytest.approx(0.15, rel=1e-12)
    # batched, and gradients flow only to the minimiser inside the band
    batch = torch.stack([lam, lam.conj()])
    np.testing.assert_allclose(min_damping(batch, 0.1, 2.0).numpy(), [0.15, 0.15], rtol=1e-12)
    re = lam.real.clone().requires_grad_(True)
    min_damping(torch.complex(re, lam.imag), 0.1, 2.0).backward()
    nz = torch.nonzero(re.grad).flatten().tolist()
    assert nz == [4, 5]  # the 1.9 Hz pair, not the 3.5 Hz one
    with pytest.raises(ValueError, match="max_freq_hz"):
        min_damping(lam, 0.5, 0.5)
    with pytest.raises(ValueError, match="max_freq_hz"):
        min_damping(lam, 0.1, math.nan)


def test_gradcheck_min_damping_band():
    A0 = torch.tensor(heffron_phillips(D=5.0), dtype=F64)

    def f(a):
        return min_damping(torch.linalg.eigvals(a), 0.1, 2.0)

    assert torch.autograd.gradcheck(f, (A0.clone().requires_grad_(True),), eps=1e-6, atol=1e-5)


# --------------------------------------------------------------------------------------------
# mode labels
# --------------------------------------------------------------------------------------------
LABEL_NAMES = ("delta", "omega", "Eq_p", "Efd", "wind.omega_r", "tcsc.washout",
               "tcsc.stage1", "pss.washout", "tcsc.1.washout")


def labelled_system(scale: float = 1.0) -> np.ndarray:
    """Block-diagonal: rotor pair, exciter pair, farm real, washout real, stage real,
    and an oscillatory block of two washout states."""
    A = np.zeros((9, 9))
    A[0:2, 0:2] = oscillator(0.1, 7.0 * scale)
    A[2:4, 2:4] = oscillator(0.5, 15.0)
    A[4, 4] = -0.3
    A[5, 5] = -0.08
    A[6, 6] = -10.0
    A[7:9, 7:9] = [[-1.0, 3.0], [-0.5, -1.0]]
    return A


def test_label_modes_on_a_hand_made_system():
    res = modal_analysis(labelled_system(), LABEL_NAMES)
    lam = res.eigenvalues.numpy()

    def label_of(labels, z):
        return labels[int(np.argmin(np.abs(lam - z)))]

    osc = modal_analysis(oscillator(0.1, 7.0), ["delta", "omega"]).eigenvalues.numpy()
    exc = modal_analysis(oscillator(0.5, 15.0), ["delta", "omega"]).eigenvalues.numpy()
    pw = np.linalg.eigvals(np.array([[-1.0, 3.0], [-0.5, -1.0]]))
    plain = label_modes(res)
    assert plain.shape == (9,) and set(plain) <= set(MODE_LABELS)
    assert label_of(plain, osc[0]) == "other" and label_of(plain, osc[1]) == "other"
    assert label_of(plain, exc[0]) == "exciter/control"
    assert label_of(plain, -0.3) == "farm"
    assert label_of(plain, -0.08) == "washout"
    assert label_of(plain, -10.0) == "exciter/control"  # a controller state, not a washout
    # an oscillatory mode dominated by a washout state is a control mode, not "washout"
    assert label_of(plain, pw[0]) == "exciter/control"
    # the tracked swing index labels the pair (the conjugate too)
    swing = int(np.argmin(np.abs(lam - osc[0])))
    tagged = label_modes(res, swing)
    assert label_of(tagged, osc[0]) == "swing" and label_of(tagged, osc[1]) == "swing"
    assert (tagged == "swing").sum() == 2
    assert np.all(tagged[plain != tagged] == "swing")


def test_label_modes_batched_and_errors():
    A = np.stack([labelled_system(1.0), labelled_system(3.0)])  # rotor pair moves past exciter
    res = modal_analysis(A, LABEL_NAMES)
    swing = np.array([int(np.argmax(np.where(res.participation[b, 0].numpy() > 0.4,
                                             res.eigenvalues[b].imag.numpy(), -np.inf)))
                      for b in range(2)])
    labels = label_modes(res, torch.tensor(swing))
    assert labels.shape == (2, 9)
    for b in range(2):
        np.testing.assert_array_equal(labels[b], label_modes(res.select(b), int(swing[b])))
        assert (labels[b] == "swing").sum() == 2
    # several indices per system: (..., m)
    both = label_modes(res, torch.tensor([[0, 1], [0, 1]]))
    assert both.shape == (2, 9)
    with pytest.raises(ValueError, match="swing_index must lie"):
        label_modes(res, 9)
    with pytest.raises(ValueError, match="swing_index must have shape"):
        label_modes(res, torch.zeros(3, dtype=torch.int64))
    with pytest.raises(TypeError, match="swing_index must be integer"):
        label_modes(res, 0.5)
    with pytest.raises(TypeError, match="result must be a ModalResult"):
        label_modes(A)


def test_plot_s_plane_frequency_range_and_xlim():
    lam = np.array(_modes_with([0.8, 3.5], [0.2, 0.05]))
    fig = plot_s_plane({"c": lam}, max_freq_hz=5.0, xlim=(-8.0, 1.0))
    ax = fig.axes[0]
    np.testing.assert_allclose(ax.get_ylim(), [-10 * math.pi, 10 * math.pi])
    np.testing.assert_allclose(ax.get_xlim(), [-8.0, 1.0])
    (pts,) = [ln for ln in ax.lines if ln.get_label() == "c"]
    assert np.max(np.abs(pts.get_ydata())) == pytest.approx(2 * math.pi * 3.5)  # inside
    with pytest.raises(ValueError, match="max_freq_hz"):
        plot_s_plane({"c": lam}, max_freq_hz=-1.0)
    with pytest.raises(ValueError, match="xlim"):
        plot_s_plane({"c": lam}, xlim=(1.0, -1.0))


def test_em_states_match_a_multi_machine_models_named_states():
    """With names like "G1.delta" the default em_states pick every machine's delta and omega
    (no exact match exists), so the electromechanical mode of a two-machine model is found
    (both modes are all rotor: the tie goes to the less damped, first in the sorted order)."""
    w1, w2 = 2 * torch.pi * 1.0, 2 * torch.pi * 2.0
    A = torch.zeros(5, 5, dtype=torch.float64)
    A[0, 1], A[1, 0], A[1, 1] = 1.0, -w1 * w1, -0.2  # G1: about 1 Hz, real part -0.1
    A[2, 3], A[3, 2], A[3, 3] = 1.0, -w2 * w2, -2.0  # G2: about 2 Hz, real part -1
    A[4, 4] = -5.0
    names = ["G1.delta", "G1.omega", "G2.delta", "G2.omega", "G1.exc.Efd"]
    res = modal_analysis(A, names)
    assert res.em_states == ("G1.delta", "G1.omega", "G2.delta", "G2.omega")
    assert float(res.em_frequency_hz) == pytest.approx((w1**2 - 0.01) ** 0.5 / (2 * torch.pi),
                                                        rel=1e-12)
    with pytest.raises(ValueError, match="matches none of state_names"):
        modal_analysis(A, ["a", "b", "c", "d", "e"])


# --------------------------------------------------------------------------------------------
# participation against the eigenvalue sensitivity; the rotor modes (rotor_modes)
# --------------------------------------------------------------------------------------------
def test_participation_is_the_eigenvalue_sensitivity_to_the_diagonal():
    """Pérez-Arriaga et al. (1982): the complex participation v_ki w_ik = d lambda_i / d a_kk.
    The magnitude form is checked against a central difference of numpy's eigenvalues."""
    rng = np.random.default_rng(11)
    S = rng.standard_normal((5, 5)) + 3 * np.eye(5)  # a fixed, well-conditioned basis
    blocks = scipy.linalg.block_diag(oscillator(0.1, 6.0), oscillator(0.3, 2.0), [[-4.0]])
    A = S @ blocks @ np.linalg.inv(S)
    res = modal_analysis(A, ["delta", "omega", "x2", "x3", "x4"])
    lam = res.eigenvalues.numpy()
    h = 1e-6
    sens = np.zeros((5, 5), dtype=complex)  # sens[k, i] = d lambda_i / d a_kk
    for k in range(5):
        E = np.zeros((5, 5))
        E[k, k] = h
        up, dn = np.linalg.eigvals(A + E), np.linalg.eigvals(A - E)
        for i, z in enumerate(lam):
            sens[k, i] = (up[np.argmin(abs(up - z))] - dn[np.argmin(abs(dn - z))]) / (2 * h)
    np.testing.assert_allclose(sens.sum(axis=0), 1.0, atol=1e-7)  # sum_k p_ki = w_i v_i = 1
    expected = np.abs(sens) / np.abs(sens).sum(axis=0, keepdims=True)
    np.testing.assert_allclose(res.participation.numpy(), expected, atol=1e-7)


def shared_rotor_system(coupling: float) -> np.ndarray:
    """Two identical oscillators (delta, omega) and (x, y) coupled symmetrically through their
    accelerations, a 3 Hz control pair (zeta 0.05) and a 0.05 Hz pair (zeta 0.02).

    With coupling c the two first modes are (u, u)/sqrt2 and (u, -u)/sqrt2 with frequencies
    sqrt(w^2 -+ c): each has rotor participation exactly 1/2 (no dominant swing mode)."""
    osc = oscillator(0.2, 2 * math.pi * 1.0)
    C = np.array([[0.0, 0.0], [coupling, 0.0]])
    pair = np.block([[osc, C], [C, osc]])
    return scipy.linalg.block_diag(pair, oscillator(0.05, 2 * math.pi * 3.0 / math.sqrt(
        1 - 0.05**2)), oscillator(0.02, 2 * math.pi * 0.05 / math.sqrt(1 - 0.02**2)))


SHARED_NAMES = ["delta", "omega", "x", "y", "tcsc.a", "tcsc.b", "wind.a", "wind.b"]


@pytest.mark.parametrize("dtype", [F32, F64])
def test_rotor_modes_shared_participation_and_both_zeta_min(dtype):
    A = torch.tensor(shared_rotor_system(8.0), dtype=dtype)
    rm = rotor_modes(modal_analysis(A, SHARED_NAMES))
    assert isinstance(rm, RotorModes) and rm.batch_shape == ()
    tol = 1e-4 if dtype == F32 else 1e-10
    listed = rm.modes()
    assert len(listed) == 2  # the two coupled modes, one entry per conjugate pair
    np.testing.assert_allclose([m["rotor_participation"] for m in listed], [0.5, 0.5], atol=tol)
    w = 2 * math.pi
    wn = sorted(math.sqrt(w * w + s * 8.0) for s in (-1.0, 1.0))  # undamped natural frequencies
    for m in listed:
        lam = complex(m["real"], m["imag"])
        assert m["imag"] > 0
        # the closed form: lambda^2 + 2 zeta w lambda + w^2 -+ c = 0, zeta w = 0.2 w fixed
        assert min(abs(lam * lam + 0.4 * w * lam + wn_i**2) for wn_i in wn) < 1e3 * tol
        assert m["zeta"] == pytest.approx(-lam.real / abs(lam), abs=tol)
        assert m["hz"] == pytest.approx(lam.imag / (2 * math.pi), abs=tol)
    # the two modes share the rotor: no single dominant one (0.5 sits on the default rule's
    # edge, so one just above and one just below it)
    res = modal_analysis(A, SHARED_NAMES)
    assert not bool(rotor_modes(res, dominant=0.55).dominant)
    assert bool(rotor_modes(res, dominant=0.45).dominant)
    assert "no dominant swing mode: the largest rotor participation is 0.500 <= 0.55" in (
        rotor_modes(res, dominant=0.55).describe())
    # zeta_min over every oscillatory mode (the 0.05 Hz pair counts) and in 0.1-2 Hz
    assert float(rm.zeta_min_all) == pytest.approx(0.02, abs=tol)
    zeta_pair = min(m["zeta"] for m in listed)
    assert float(rm.zeta_min_band) == pytest.approx(zeta_pair, abs=tol)
    assert float(rm.zeta_min_band) == pytest.approx(
        float(min_damping(rm.eigenvalues, 0.1, 2.0)), abs=tol)
    # the band to 5 Hz takes in the 3 Hz control pair
    rm5 = rotor_modes(modal_analysis(A, SHARED_NAMES), band_hz=(0.1, 5.0))
    assert float(rm5.zeta_min_band) == pytest.approx(0.05, abs=tol)


def test_rotor_modes_dominant_batched_thresholds_and_json():
    A = torch.tensor(np.stack([shared_rotor_system(8.0), shared_rotor_system(0.0)]),
                     dtype=F64)
    A[1, 2:4, 2:4] = torch.tensor(oscillator(0.2, 2 * math.pi * 1.7))  # detuned, decoupled
    rm = rotor_modes(modal_analysis(A, SHARED_NAMES), dominant=0.55)
    assert rm.batch_shape == (2,)
    assert rm.dominant.tolist() == [False, True]
    d = rm.to_dict(1)
    json.dumps(d)
    assert d["dominant_mode"]["rotor_participation"] == pytest.approx(1.0, abs=1e-12)
    assert d["dominant_mode"]["hz"] == pytest.approx(math.sqrt(1 - 0.04), rel=1e-12)
    assert [m["mode"] for m in d["modes"]] == [int(rm.dominant_index[1])]
    assert rm.to_dict(0)["dominant_mode"] is None
    assert rm.to_dict(0)["max_rotor_participation"] == pytest.approx(0.5, abs=1e-10)
    assert "dominant swing mode: mode" in rm.describe(1)
    # the listing threshold is inclusive; the dominance threshold is strict
    res = modal_analysis(A, SHARED_NAMES)
    assert len(rotor_modes(res, 0.5 - 1e-9).modes(0)) == 2
    assert len(rotor_modes(res, 0.6).modes(0)) == 0
    assert rotor_modes(res, dominant=0.45).dominant.tolist() == [True, True]
    assert rotor_modes(res).dominant_threshold == 0.5
    # other rotor states: the (x, y) oscillator
    other = rotor_modes(res, rotor_states=["x", "y"])
    assert other.rotor_states == ("x", "y")
    assert other.to_dict(1)["dominant_mode"]["hz"] == pytest.approx(1.7 * math.sqrt(0.96))
    with pytest.raises(ValueError, match="index"):
        rm.describe()


def test_rotor_modes_sum_every_machine_of_a_network():
    w1, w2 = 2 * torch.pi * 1.0, 2 * torch.pi * 2.0
    A = torch.zeros(5, 5, dtype=torch.float64)
    A[0, 1], A[1, 0], A[1, 1] = 1.0, -w1 * w1, -0.2
    A[2, 3], A[3, 2], A[3, 3] = 1.0, -w2 * w2, -2.0
    A[3, 0] = 3.0  # G2 is pushed by G1's angle: G1's mode shows in G2's states as well
    A[4, 4] = -5.0
    names = ["G1.delta", "G1.omega", "G2.delta", "G2.omega", "G1.exc.Efd"]
    rm = rotor_modes(modal_analysis(A, names))
    assert rm.rotor_states == ("G1.delta", "G1.omega", "G2.delta", "G2.omega")
    # every oscillatory mode lives in rotor states only: participation 1, summed over machines
    np.testing.assert_allclose([m["rotor_participation"] for m in rm.modes()], [1.0, 1.0],
                               atol=1e-12)
    g1 = rotor_modes(modal_analysis(A, names), rotor_states=["G1.delta", "G1.omega"])
    shares = sorted(m["rotor_participation"] for m in g1.modes(None))
    assert len(shares) == 1 and shares[0] == pytest.approx(1.0, abs=1e-12)  # G1's own mode


def test_rotor_modes_bad_inputs_name_the_argument():
    res = modal_analysis(torch.tensor(shared_rotor_system(8.0)), SHARED_NAMES)
    with pytest.raises(TypeError, match="result must be a ModalResult"):
        rotor_modes(res.eigenvalues)
    with pytest.raises(ValueError, match="threshold must lie in"):
        rotor_modes(res, 1.5)
    with pytest.raises(ValueError, match="dominant must lie in"):
        rotor_modes(res, dominant=1.0)
    with pytest.raises(ValueError, match="band_hz"):
        rotor_modes(res, band_hz=(2.0, 1.0))
    with pytest.raises(ValueError, match="band_hz"):
        rotor_modes(res, band_hz=(-0.1, 2.0))
    with pytest.raises(ValueError, match="band_hz"):
        rotor_modes(res, band_hz=(0.1,))
    with pytest.raises(ValueError, match="rotor_states"):
        rotor_modes(res, rotor_states=["G1.delta"])
    with pytest.raises(ValueError, match="osc_tol"):
        rotor_modes(res, osc_tol=-1.0)
