"""Tests of powersys.modeshapes on the linearised classical multi-machine model.

The reference is independent of powersys: the model is built here,

    M_i d(dw_i)/dt = -sum_j K_ij d(delta_j) - D_i dw_i,    d(delta_i)/dt = omega_b dw_i,

with a symmetric Laplacian ``K`` (synchronising coefficients) and proportional damping ``D_i =
d M_i``. With ``delta = v e^{st}`` this is ``(s^2 + d s) M v / omega_b + K v = 0``, so the modes
are those of the generalized symmetric eigenproblem ``K v = mu (M / omega_b) v``
(``scipy.linalg.eigh``): ``s = -d/2 +- j sqrt(mu - d^2/4)`` and the speed shape is ``v`` itself
(``dw = s delta / omega_b``), a real vector.
"""

from __future__ import annotations

import io
import math

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest
import scipy.linalg
import torch
from matplotlib.figure import Figure
from matplotlib.text import Annotation
from scipy.optimize import linear_sum_assignment

from powersys.modal import modal_analysis
from powersys.modeshapes import (
    ModeInfo,
    classify_modes,
    machine_states,
    mode_shape,
    modes_table,
    plot_compass,
    track_named_mode,
)

OMEGA_B = 2 * math.pi * 60
DAMP = 0.3  # D_i = DAMP * M_i [1/s]
MACHINES = ("G1", "G2", "G3", "G4")
AREAS = {"G1": 1, "G2": 1, "G3": 2, "G4": 2}


# --------------------------------------------------------------------------------------------
# the reference model
# --------------------------------------------------------------------------------------------
def laplacian(n: int, ties: list[tuple[int, int, float]]) -> np.ndarray:
    K = np.zeros((n, n))
    for i, j, k in ties:
        K[i, j] -= k
        K[j, i] -= k
        K[i, i] += k
        K[j, j] += k
    return K


def classical(M: np.ndarray, K: np.ndarray, d: float = DAMP,
              names: tuple[str, ...] = MACHINES) -> tuple[np.ndarray, list[str]]:
    """State matrix of the classical model, states (delta_1..n, omega_1..n)."""
    n = len(M)
    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = OMEGA_B * np.eye(n)
    A[n:, :n] = -K / M[:, None]
    A[n:, n:] = -d * np.eye(n)
    return A, [f"{m}.delta" for m in names] + [f"{m}.omega" for m in names]


def reference_modes(M: np.ndarray, K: np.ndarray, d: float = DAMP):
    """(eigenvalues with Im > 0, normalised real shapes as columns) from eigh, slowest first."""
    mu, V = scipy.linalg.eigh(K, np.diag(M) / OMEGA_B)
    keep = mu > d * d / 4 + 1e-9  # oscillatory (drops the angle-reference mode mu = 0)
    mu, V = mu[keep], V[:, keep]
    lam = -d / 2 + 1j * np.sqrt(mu - d * d / 4)
    ref = np.argmax(np.abs(V), axis=0)
    return lam, V / V[ref, np.arange(V.shape[1])]


def two_area(tie: float = 0.05, k34: float = 1.5):
    """Two areas of two machines (G1-G2 and G3-G4), tied weakly by G2-G3."""
    M = np.array([13.0, 12.0, 11.0, 14.0])
    K = laplacian(4, [(0, 1, 0.9), (2, 3, k34), (1, 2, tie)])
    return M, K


def analyse(A: np.ndarray, names: list[str]):
    omega = [s for s in names if s.endswith(".omega")]
    return modal_analysis(torch.tensor(A, dtype=torch.float64), names, em_states=omega)


def nearest(result, lam: complex) -> int:
    return int((result.eigenvalues - lam).abs().argmin())


def expected_groups(v: np.ndarray, threshold: float = 0.3) -> tuple[set, set]:
    """The rule on a real shape: the largest entry's sign is group A, the other sign group B."""
    ref = int(np.argmax(np.abs(v)))
    big = np.abs(v) > threshold * np.abs(v[ref])
    a = {MACHINES[i] for i in range(len(v)) if big[i] and np.sign(v[i]) == np.sign(v[ref])}
    b = {MACHINES[i] for i in range(len(v)) if big[i] and np.sign(v[i]) != np.sign(v[ref])}
    return a, b


# --------------------------------------------------------------------------------------------
# machine_states
# --------------------------------------------------------------------------------------------
def test_machine_states_finds_the_machines_in_order():
    names = ["G2.delta", "G2.omega", "EX1.Efd", "TCSC1.X", "G1.delta", "G1.omega", "omega",
             "area1.G7.omega", "G1.Eq_p"]
    machines, index = machine_states(names)
    assert machines == ("G2", "G1", "area1.G7")
    assert index.dtype == torch.int64 and index.tolist() == [1, 5, 7]
    machines, index = machine_states(names, "delta")
    assert machines == ("G2", "G1") and index.tolist() == [0, 4]
    with pytest.raises(ValueError, match="state 'speed' is not present"):
        machine_states(names, "speed")
    with pytest.raises(ValueError, match="state must be"):
        machine_states(names, "G1.omega")


# --------------------------------------------------------------------------------------------
# two areas: one inter-area and two local modes, against eigh
# --------------------------------------------------------------------------------------------
def test_two_area_modes_match_the_generalized_eigenproblem():
    M, K = two_area()
    A, names = classical(M, K)
    result = analyse(A, names)
    lam_ref, V_ref = reference_modes(M, K)
    assert len(lam_ref) == 3
    machines, index = machine_states(names)
    assert machines == MACHINES
    for lam, v in zip(lam_ref, V_ref.T, strict=True):
        k = nearest(result, lam)
        got = complex(result.eigenvalues[k])
        assert abs(got - lam) <= 1e-10 * abs(lam)
        shape = mode_shape(result, k, index=index).numpy()
        np.testing.assert_allclose(shape, v, rtol=0, atol=1e-9)
        np.testing.assert_allclose(mode_shape(result, k, state="delta").numpy(), v, atol=1e-9)


@pytest.mark.parametrize("areas", [None, AREAS])
def test_two_area_classification(areas):
    M, K = two_area()
    A, names = classical(M, K)
    result = analyse(A, names)
    lam_ref, V_ref = reference_modes(M, K)
    infos = classify_modes(result, areas=areas)
    assert [isinstance(m, ModeInfo) for m in infos] == [True] * 3
    assert [m.index for m in infos] == sorted(m.index for m in infos)
    by_freq = sorted(infos, key=lambda m: m.frequency_hz)
    for info, lam, v in zip(by_freq, lam_ref, V_ref.T, strict=True):
        assert abs(info.frequency_hz - lam.imag / (2 * math.pi)) <= 1e-10 * lam.imag / (2 * math.pi)
        assert abs(info.eigenvalue - lam) <= 1e-10 * abs(lam)
        assert info.damping == pytest.approx(-lam.real / abs(lam), rel=1e-10)
        assert info.machines == MACHINES
        np.testing.assert_allclose(info.shape, v, atol=1e-9)
        a, b = expected_groups(v)
        assert (set(info.group_a), set(info.group_b)) == (a, b)
        assert info.group_a[0] == MACHINES[int(np.argmax(np.abs(v)))]
        assert sum(info.participation.values()) <= 1.0 + 1e-12
        assert all(s in names for s in info.participation)
    inter, local_1, local_2 = by_freq
    assert inter.kind == "inter-area"
    assert {frozenset(inter.group_a), frozenset(inter.group_b)} == {
        frozenset({"G1", "G2"}), frozenset({"G3", "G4"})}
    assert local_1.kind == local_2.kind == "local"
    assert {frozenset(local_1.group_a), frozenset(local_1.group_b)} == {
        frozenset({"G1"}), frozenset({"G2"})}
    assert {frozenset(local_2.group_a), frozenset(local_2.group_b)} == {
        frozenset({"G3"}), frozenset({"G4"})}
    table = modes_table(infos)
    assert "inter-area" in table and table.count("local") == 2
    assert len(table.splitlines()) == 2 + 3


def test_areas_fix_what_the_no_area_heuristic_gets_wrong():
    """With a stronger tie the local modes reach into the other area above the threshold: the
    group sizes then say "inter-area", the dominant areas still say "local" (at a low shape
    threshold, 0.1, where the reach counts)."""
    M, K = two_area(tie=0.12, k34=1.1)
    A, names = classical(M, K)
    result = analyse(A, names)
    lam_ref, V_ref = reference_modes(M, K)
    for v in V_ref.T[1:]:  # the two local modes
        a, b = expected_groups(v, threshold=0.1)
        assert min(len(a), len(b)) >= 2  # the reference itself shows the reach
    without = sorted(classify_modes(result, shape_threshold=0.1), key=lambda m: m.frequency_hz)
    with_areas = sorted(classify_modes(result, areas=AREAS, shape_threshold=0.1),
                        key=lambda m: m.frequency_hz)
    assert [m.kind for m in without] == ["inter-area"] * 3
    assert [m.kind for m in with_areas] == ["inter-area", "local", "local"]


def test_filters_band_participation_and_non_machine_modes():
    """An uncoupled 1.5 Hz controller oscillator is not electromechanical; the band drops modes."""
    M, K = two_area()
    A, names = classical(M, K)
    w = 2 * math.pi * 1.5
    ctrl = np.array([[0.0, 1.0], [-w * w, -0.2 * w]])
    A = scipy.linalg.block_diag(A, ctrl)
    names = names + ["PSS1.x1", "PSS1.x2"]
    result = analyse(A, names)
    k_ctrl = nearest(result, complex(-0.1 * w, w * math.sqrt(0.99)))
    assert abs(complex(result.eigenvalues[k_ctrl]) - complex(-0.1 * w, w * math.sqrt(0.99))) < 1e-9
    np.testing.assert_array_equal(mode_shape(result, k_ctrl).numpy(), np.zeros(4))
    infos = classify_modes(result)
    assert len(infos) == 3 and k_ctrl not in [m.index for m in infos]
    every = classify_modes(result, min_participation=0.0)  # the band lets it in
    assert len(every) == 4
    (pss,) = [m for m in every if m.index == k_ctrl]
    assert (pss.group_a, pss.group_b, pss.kind) == ((), (), "local")
    assert set(list(pss.participation)[:2]) == {"PSS1.x1", "PSS1.x2"}
    assert [m.kind for m in classify_modes(result, f_band=(0.1, 1.0))] == ["inter-area"]
    assert classify_modes(result, f_band=(2.0, 3.0)) == []
    assert len(classify_modes(result, participation_states=("omega",))) == 3


# --------------------------------------------------------------------------------------------
# symmetry and permutation
# --------------------------------------------------------------------------------------------
def test_symmetric_system_gives_symmetric_shapes():
    """Four equal machines on a ring with strong ties a (G1-G2, G3-G4) and weak ties b: the
    Laplacian's eigenvectors are (1,1,-1,-1) (mu = 2b, inter-area), (1,-1,-1,1) (2a) and
    (1,-1,1,-1) (2a + 2b), all with entries of equal magnitude."""
    M = np.full(4, 12.0)
    a, b = 1.0, 0.05
    K = laplacian(4, [(0, 1, a), (1, 2, b), (2, 3, a), (3, 0, b)])
    A, names = classical(M, K)
    result = analyse(A, names)
    lam_ref, V_ref = reference_modes(M, K)
    np.testing.assert_allclose(np.sort(np.abs(V_ref), axis=None), np.ones(12), atol=1e-12)
    infos = sorted(classify_modes(result, areas=AREAS), key=lambda m: m.frequency_hz)
    assert len(infos) == 3
    for info, lam in zip(infos, lam_ref, strict=True):
        assert abs(info.eigenvalue - lam) <= 1e-10 * abs(lam)
        np.testing.assert_allclose(np.abs(info.shape), np.ones(4), atol=1e-9)
        np.testing.assert_allclose(info.shape.imag, np.zeros(4), atol=1e-9)
    inter = infos[0]
    # the first machine of equal-magnitude entries is the reference
    np.testing.assert_allclose(inter.shape, [1.0, 1.0, -1.0, -1.0], atol=1e-9)
    assert inter.kind == "inter-area"
    assert (inter.group_a, inter.group_b) == (("G1", "G2"), ("G3", "G4"))
    assert sorted(m.kind for m in classify_modes(result)) == ["inter-area"] * 3  # heuristic
    assert [m.kind for m in infos[1:]] == ["local", "local"]  # areas: in-area swings
    np.testing.assert_allclose(infos[1].shape, [1.0, -1.0, -1.0, 1.0], atol=1e-9)
    np.testing.assert_allclose(infos[2].shape, [1.0, -1.0, 1.0, -1.0], atol=1e-9)


def test_renaming_and_reordering_machines_permutes_the_shapes():
    M, K = two_area()
    A, names = classical(M, K)
    result = analyse(A, names)
    # new names, machines in the order G3, G1, G4, G2, states interleaved (delta, omega) per machine
    rename = {"G1": "north_a", "G2": "north_b", "G3": "south_a", "G4": "south_b"}
    order = [2, 0, 3, 1]
    p = [k for i in order for k in (i, 4 + i)]
    A2 = A[np.ix_(p, p)]
    names2 = [names[k].replace(names[k].split(".")[0], rename[names[k].split(".")[0]])
              for k in p]
    result2 = analyse(A2, names2)
    machines2, _ = machine_states(names2)
    assert machines2 == tuple(rename[MACHINES[i]] for i in order)
    lam1, lam2 = result.eigenvalues.numpy(), result2.eigenvalues.numpy()
    rows, cols = linear_sum_assignment(np.abs(lam1[:, None] - lam2[None, :]))
    np.testing.assert_allclose(lam2[cols], lam1[rows], rtol=1e-10, atol=1e-12)
    areas2 = {rename[m]: AREAS[m] for m in MACHINES}
    infos = {m.index: m for m in classify_modes(result, areas=AREAS)}
    infos2 = {m.index: m for m in classify_modes(result2, areas=areas2)}
    assert len(infos) == len(infos2) == 3
    for k, info in infos.items():
        k2 = nearest(result2, info.eigenvalue)
        np.testing.assert_allclose(mode_shape(result2, k2).numpy(),
                                   mode_shape(result, k).numpy()[order], atol=1e-9)
        info2 = infos2[k2]
        assert info2.kind == info.kind
        assert {rename[m] for m in info.group_a} == set(info2.group_a)
        assert {rename[m] for m in info.group_b} == set(info2.group_b)
        assert info2.group_a[0] == rename[info.group_a[0]]


# --------------------------------------------------------------------------------------------
# batching and errors
# --------------------------------------------------------------------------------------------
def test_mode_shape_batched_against_single_systems():
    systems = [classical(*two_area(tie)) for tie in (0.05, 0.08, 0.12)]
    names = systems[0][1]
    A = torch.tensor(np.stack([s[0] for s in systems]))
    batch = analyse(A.numpy(), names)
    assert tuple(batch.batch_shape) == (3,)
    modes = torch.tensor([1, 3, 5])
    shapes = mode_shape(batch, modes)
    assert shapes.shape == (3, 4) and shapes.is_complex()
    for i in range(3):
        one = batch.select(i)
        torch.testing.assert_close(shapes[i], mode_shape(one, int(modes[i])))
    several = mode_shape(batch.select(0), torch.tensor([1, 3, 5, -3]))
    assert several.shape == (4, 4)
    torch.testing.assert_close(several[3], mode_shape(batch.select(0), 5))
    assert mode_shape(batch, 3).shape == (3, 4)
    # largest-modulus entry exactly 1
    top = shapes.abs().argmax(dim=-1)
    torch.testing.assert_close(shapes.gather(-1, top[:, None]).squeeze(-1),
                               torch.ones(3, dtype=shapes.dtype))


def test_errors_name_the_argument():
    M, K = two_area()
    A, names = classical(M, K)
    result = analyse(A, names)
    batch = analyse(np.stack([A, A]), names)
    with pytest.raises(ValueError, match="state 'speed' is not present"):
        mode_shape(result, 1, state="speed")
    with pytest.raises(ValueError, match=r"mode index out of range.*\[-8, 8\)"):
        mode_shape(result, 8)
    with pytest.raises(TypeError, match="mode must"):
        mode_shape(result, 1.0)
    with pytest.raises(ValueError, match="mode has shape"):
        mode_shape(batch, torch.tensor([1, 2, 3]))
    with pytest.raises(ValueError, match=r"batch shape \(2,\).*result.select\(i\)"):
        classify_modes(batch)
    with pytest.raises(ValueError, match="state 'speed' is not present"):
        classify_modes(result, state="speed")
    with pytest.raises(ValueError, match=r"areas has no area for the machines \['G4'\]"):
        classify_modes(result, areas={"G1": 1, "G2": 1, "G3": 2})
    with pytest.raises(ValueError, match="f_band"):
        classify_modes(result, f_band=(2.0, 1.0))
    with pytest.raises(ValueError, match="coherency_angle"):
        classify_modes(result, coherency_angle=180.0)
    with pytest.raises(ValueError, match="participation_states"):
        classify_modes(result, participation_states=("Efd",))


# --------------------------------------------------------------------------------------------
# the compass plot
# --------------------------------------------------------------------------------------------
def test_compass_plot_has_one_arrow_per_machine():
    M, K = two_area()
    A, names = classical(M, K)
    result = analyse(A, names)
    info = classify_modes(result, areas=AREAS)[1]
    shape = info.shape * np.exp(0.3j)  # a genuinely complex shape
    fig = plot_compass(shape, info.machines, title="inter-area mode")
    assert isinstance(fig, Figure)
    (ax,) = fig.axes
    arrows = [t for t in ax.texts if isinstance(t, Annotation) and t.arrow_patch is not None]
    assert len(arrows) == 4
    tips = np.array([complex(*t.xy) for t in arrows])
    np.testing.assert_allclose(tips, shape, atol=1e-12)
    labels = {t.get_text() for t in ax.texts if not isinstance(t, Annotation)}
    assert labels == set(MACHINES)
    assert ax.get_aspect() == 1.0
    assert ax.get_title() == "inter-area mode"
    fig.savefig(io.BytesIO(), format="png")
    # torch input and a given axes
    fig2 = Figure()
    ax2 = fig2.add_subplot()
    assert plot_compass(mode_shape(result, info.index), MACHINES, ax=ax2) is fig2
    with pytest.raises(ValueError, match="machines has 3 names"):
        plot_compass(shape, MACHINES[:3])


# --------------------------------------------------------------------------------------------
# tracking a named mode through a sweep
# --------------------------------------------------------------------------------------------
def test_track_named_mode_follows_the_inter_area_mode_over_tie_strength():
    ties = np.linspace(0.05, 0.3, 6)
    systems = [classical(*two_area(t)) for t in ties]
    names = systems[0][1]
    As = torch.tensor(np.stack([s[0] for s in systems]))
    tracked = track_named_mode(As, names, "inter-area", areas=AREAS)
    assert tracked.info.kind == "inter-area"
    assert tracked.points.shape == (6, 2)
    expected = np.array([reference_modes(*two_area(t))[0][0] for t in ties])
    np.testing.assert_allclose(tracked.eigenvalue.numpy(), expected, rtol=1e-10)
    np.testing.assert_allclose(tracked.points[:, 1].numpy(), expected.conj(), rtol=1e-10)
    assert tracked.track.alpha[0] == 0.0 and tracked.track.alpha[-1] == 5.0
    assert torch.all(tracked.track.alpha[1:] > tracked.track.alpha[:-1])
    local = track_named_mode(As, names, "local", areas=AREAS)
    assert local.info.kind == "local"
    with pytest.raises(ValueError, match="kind must be one of"):
        track_named_mode(As, names, "swing")
    with pytest.raises(ValueError, match=r"shape \(m, n, n\)"):
        track_named_mode(As[0], names)
