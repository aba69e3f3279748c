"""Tests of powersys.tracking: continuation of eigenvalues, the swing mode, residues, plots."""

from __future__ import annotations

import dataclasses
import io
import math
import re

import numpy as np
import pytest
import torch
from matplotlib.figure import Figure

import powersys as ps
from powersys.linear import close_loop
from powersys.modal import label_modes, modal_analysis
from powersys.objectives import closed_loop_matrix
from powersys.tracking import (
    ModeTrack,
    SweepTrack,
    SwingMode,
    SwingSweep,
    plot_mode_loci,
    plot_root_locus,
    residue_angle,
    residues,
    track_modes,
    track_sweep,
    track_swing_mode,
    track_swing_sweep,
)

DTYPES = (torch.float32, torch.float64)


# --------------------------------------------------------------------------------------------
# a mass-spring-damper whose damping grows with alpha: closed-form root locus
# --------------------------------------------------------------------------------------------
def msd_fn(k: torch.Tensor, c: torch.Tensor, dtype: torch.dtype):
    """A(alpha) = [[0, 1], [-k, -alpha c]] for a batch of (k, c)."""

    def fn(a: float) -> torch.Tensor:
        A = torch.zeros(*k.shape, 2, 2, dtype=dtype)
        A[..., 0, 1] = 1.0
        A[..., 1, 0] = -k.to(dtype)
        A[..., 1, 1] = -a * c.to(dtype)
        return A

    return fn


def msd_closed_form(k: np.ndarray, c: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """(..., n_steps, 2): the upper branch (continuing as the larger real root), then the other."""
    half = alpha * c[..., None] / 2
    disc = np.sqrt((half**2 - k[..., None]).astype(complex))  # j sqrt(k - h^2) before the EP
    upper = -half + np.where(half**2 < k[..., None], disc, disc.real)
    lower = -half - np.where(half**2 < k[..., None], disc, disc.real)
    return np.stack([upper, lower], axis=-1)


@pytest.mark.parametrize("dtype", DTYPES)
def test_pair_meeting_the_real_axis_follows_the_closed_form(dtype):
    # batch (2, 3): branch points alpha* = 2 sqrt(k) / c at 0.5, 0.25, 0.8, ... and one that
    # never coalesces (c small)
    k = torch.tensor([[4.0, 4.0, 9.0], [1.0, 25.0, 2.0]], dtype=torch.float64)
    c = torch.tensor([[8.0, 16.0, 7.5], [1.0, 12.0, 4.0]], dtype=torch.float64)
    start = torch.stack([1j * k.sqrt(), -1j * k.sqrt()], dim=-1)
    tr = track_modes(msd_fn(k, c, dtype), start)
    assert isinstance(tr, ModeTrack)
    cdt = torch.complex64 if dtype == torch.float32 else torch.complex128
    assert tr.path.dtype == cdt and tr.alpha.dtype == dtype
    assert tr.path.shape == (2, 3, tr.n_steps, 2) and tr.eigenvalue.shape == (2, 3, 2)
    assert tr.vectors.shape == (2, 3, 2, 2) and tr.mac.shape == tr.path.shape
    assert float(tr.alpha[0]) == 0.0 and float(tr.alpha[-1]) == 1.0
    assert bool((tr.alpha[1:] > tr.alpha[:-1]).all())
    expected = msd_closed_form(k.numpy(), c.numpy(), tr.alpha.double().numpy())
    got = tr.path.to(torch.complex128).numpy()
    # eigenvalues of a 2x2 near its branch point are sensitive like sqrt(eps)
    atol = 20 * math.sqrt(torch.finfo(dtype).eps) * 10
    np.testing.assert_allclose(got, expected, atol=atol)
    # the branch point was crossed where expected: real at the end exactly where alpha* < 1
    real_end = (tr.eigenvalue.imag == 0).all(dim=-1)
    assert real_end.tolist() == (2 * k.sqrt() / c < 1).tolist()


def test_conjugate_tracked_alone_and_reverse_direction():
    k, c = torch.tensor(4.0, dtype=torch.float64), torch.tensor(8.0, dtype=torch.float64)
    fn = msd_fn(k, c, torch.float64)
    # from the closed loop back to the open loop: the two real modes merge and split into a pair
    back = track_modes(fn, torch.tensor([-4 + 12**0.5, -4 - 12**0.5]), alpha=(1.0, 0.0))
    np.testing.assert_allclose(back.alpha.numpy()[[0, -1]], [1.0, 0.0])
    end = back.eigenvalue.numpy()
    # the larger real mode continues as the upper member (the documented convention)
    np.testing.assert_allclose(end, [2j, -2j], atol=1e-9)
    # integer start indices into eigvals(A(alpha0))
    lam0 = torch.linalg.eigvals(fn(0.0))
    up = int(torch.argmax(lam0.imag))
    tr = track_modes(fn, torch.tensor([up]))
    np.testing.assert_allclose(tr.eigenvalue.numpy(), [-4 + 12**0.5], atol=1e-9)


def rotated_crossing(dtype):
    """Two oscillators crossing in frequency, rotated by a fixed orthogonal matrix."""
    q, _ = torch.linalg.qr(torch.randn(4, 4, generator=torch.Generator().manual_seed(3),
                                       dtype=torch.float64))

    def fn(a: float) -> torch.Tensor:
        w1, w2 = 1.0 + 2.0 * a**2, 3.0 - 2.0 * a**2  # cross at a = sqrt(0.5)
        blocks = torch.zeros(4, 4, dtype=torch.float64)
        blocks[:2, :2] = torch.tensor([[-0.50, w1], [-w1, -0.50]])
        blocks[2:, 2:] = torch.tensor([[-0.52, w2], [-w2, -0.52]])
        return (q @ blocks @ q.T).to(dtype)

    return fn


@pytest.mark.parametrize("dtype", DTYPES)
def test_modes_crossing_in_frequency_keep_their_identity(dtype):
    fn = rotated_crossing(dtype)
    tr = track_modes(fn, torch.tensor([-0.50 + 1j, -0.52 + 3j]), initial_step=0.1,
                     max_step=0.1)
    tol = 1e-3 if dtype == torch.float32 else 1e-10
    np.testing.assert_allclose(tr.eigenvalue.to(torch.complex128).numpy(),
                               [-0.50 + 3j, -0.52 + 1j], atol=tol)
    a = tr.alpha.double().numpy()
    expected = np.stack([-0.50 + 1j * (1 + 2 * a**2), -0.52 + 1j * (3 - 2 * a**2)], axis=-1)
    np.testing.assert_allclose(tr.path.to(torch.complex128).numpy(), expected, atol=tol)
    # MAC decides: the crossing is passed with the full initial step, no step reduction
    np.testing.assert_allclose(np.diff(a), 0.1, rtol=1e-5)
    # the test is not trivial: nearest-neighbour matching on the same grid swaps the modes
    cur = np.array([-0.50 + 1j, -0.52 + 3j])
    for s in a[1:]:
        cand = torch.linalg.eigvals(fn(float(s))).to(torch.complex128).numpy()
        cur = np.array([cand[np.argmin(np.abs(cand - z))] for z in cur])
    assert abs(cur[0] - (-0.52 + 1j)) < 1e-2  # proximity alone ended on the wrong mode


def test_tracking_failure_names_alpha():
    def fn(a: float) -> torch.Tensor:
        theta = 0.0 if a < 0.5 else math.pi / 4  # eigenvectors jump by 45 degrees at 0.5
        r = torch.tensor([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]],
                         dtype=torch.float64)
        return r @ torch.diag(torch.tensor([-1.0, -1.05], dtype=torch.float64)) @ r.T

    with pytest.raises(RuntimeError, match="tracking failed at alpha = ") as err:
        track_modes(fn, torch.tensor([-1.0 + 0j]))
    failed = float(re.search(r"alpha = ([0-9.e+-]+)", str(err.value)).group(1))
    assert 0.499 <= failed < 0.5


def test_bad_inputs_are_named():
    good = msd_fn(torch.tensor(4.0), torch.tensor(8.0), torch.float64)
    start = torch.tensor([2j])
    with pytest.raises(ValueError, match=r"matrix_fn\(0\) must return shape \(\.\.\., N, N\)"):
        track_modes(lambda a: torch.zeros(2, 3, dtype=torch.float64), start)
    with pytest.raises(ValueError, match="shape must not change"):
        track_modes(lambda a: torch.eye(2 if a == 0 else 3, dtype=torch.float64), start)
    with pytest.raises(TypeError, match="real floating"):
        track_modes(lambda a: torch.eye(2, dtype=torch.complex128), start)
    with pytest.raises(ValueError, match="NaN or inf"):
        track_modes(lambda a: torch.full((2, 2), math.nan, dtype=torch.float64), start)
    with pytest.raises(ValueError, match="start has shape"):
        track_modes(good, torch.zeros(3, 1, dtype=torch.complex128))
    with pytest.raises(ValueError, match="start indices"):
        track_modes(good, torch.tensor([5]))
    with pytest.raises(ValueError, match="same eigenvalue twice"):
        track_modes(good, torch.tensor([2j, 2.1j]))
    with pytest.raises(ValueError, match="alpha must be two different"):
        track_modes(good, start, alpha=(1.0, 1.0))
    with pytest.raises(ValueError, match="mac_min"):
        track_modes(good, start, mac_min=1.5)
    with pytest.raises(ValueError, match="min_step <= initial_step"):
        track_modes(good, start, initial_step=0.5, max_step=0.1)


# --------------------------------------------------------------------------------------------
# the swing mode of the study's plant
# --------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def plant():
    op = ps.operating_point(ps.StudyCase(), P=0.9, Vt=1.0,
                            wind_speed=torch.tensor([8.0, 12.0, 18.0], dtype=torch.float64))
    return ps.linearize(None, op)


STRONG = dict(K=150.0, T1=0.12, T3=0.09, limits=(-0.15, 0.15))  # GA-LL-like, strong gain


def _names(plant):
    return plant.state_names + tuple(f"tcsc.{n}" for n in ps.LeadLag.state_names)


def test_swing_mode_is_the_continuation_of_the_open_loop_mode(plant):
    tcsc = ps.LeadLag(**STRONG)
    sw = track_swing_mode(plant, tcsc=tcsc)
    assert isinstance(sw, SwingMode) and sw.batch_shape == (3,)
    # alpha = 0: the open-loop EM mode (delta/omega participation unambiguous there)
    ol = modal_analysis(plant.A, plant.state_names)
    np.testing.assert_allclose(sw.open_loop.numpy(), ol.em_eigenvalue.numpy(), atol=1e-10)
    # alpha = 1: both tracked values are eigenvalues of the closed loop
    with torch.no_grad():
        A1 = closed_loop_matrix(plant, None, tcsc)
    lam1 = torch.linalg.eigvals(A1)
    for j in range(2):
        gap = (lam1 - sw.path.eigenvalue[..., j : j + 1]).abs().amin(dim=-1)
        assert float(gap.max()) < 1e-10
    # a coarse and a fine continuation agree (the matches were not luck of the step size)
    fine = track_swing_mode(plant, tcsc=tcsc, initial_step=0.005, max_step=0.01)
    np.testing.assert_allclose(fine.path.eigenvalue.numpy(), sw.path.eigenvalue.numpy(),
                               atol=1e-10)
    # the delta/omega participation along the fine path is continuous
    em_rows = [0, 1]
    prev = None
    worst = 0.0
    for s, a in enumerate(fine.path.alpha.tolist()):
        A = closed_loop_matrix(dataclasses.replace(plant, B=a * plant.B), None, tcsc).detach()
        res = modal_analysis(A, _names(plant)) if 0 < s else None
        if res is None:
            continue
        idx = (res.eigenvalues - fine.path.path[..., s, :1]).abs().argmin(dim=-1, keepdim=True)
        p = torch.gather(res.participation[..., em_rows, :].sum(dim=-2), -1, idx).squeeze(-1)
        if prev is not None:
            worst = max(worst, float((p - prev).abs().max()))
        prev = p
    assert worst < 0.1


def test_strong_controller_overdamped_swing_and_the_participation_mis_pick(plant):
    tcsc = ps.LeadLag(**STRONG)
    sw = track_swing_mode(plant, tcsc=tcsc)
    with torch.no_grad():
        res = modal_analysis(closed_loop_matrix(plant, None, tcsc), _names(plant))
    # the largest-participation pick is a fast (> 3 Hz) control mode, not the swing mode
    assert bool((res.em_frequency_hz > 3.0).all())
    # the tracked pair has become two real modes at every wind speed
    assert sw.overdamped.tolist() == [True, True, True] and bool(sw.coalesced.all())
    lam = res.eigenvalues
    for b in range(3):
        reals = sw.real_modes[b].numpy()
        assert reals[0] > reals[1]
        for r in reals:
            assert float((lam[b] - r).abs().min()) < 1e-10  # real closed-loop eigenvalues
    np.testing.assert_allclose(sw.eigenvalue.real.numpy(), sw.real_modes[:, 0].numpy())
    np.testing.assert_allclose(sw.zeta.numpy(), 1.0)
    np.testing.assert_allclose(sw.freq_hz.numpy(), 0.0)
    assert re.fullmatch(r"overdamped: real modes -\d+\.\d\d, -\d+\.\d\d", sw.describe(1))
    # labels: the tracked pair is "swing", the participation pick is "exciter/control"
    labels = label_modes(res, sw.indices_in(res))
    for b in range(3):
        assert (labels[b] == "swing").sum() == 2
        assert labels[b][int(res.em_index[b])] == "exciter/control"


def test_swing_mode_oscillatory_describe_and_float32(plant):
    tcsc = ps.LeadLag(K=70.0, T1=0.12, T3=0.09, limits=(-0.15, 0.15))
    sw = track_swing_mode(plant, tcsc=tcsc)
    assert not bool(sw.overdamped.any()) and bool(torch.isnan(sw.real_modes).all())
    z = complex(sw.eigenvalue[1])
    assert z.imag > 0
    assert sw.describe(1) == (f"{z.real:.2f} ± j{z.imag:.2f} (ζ {float(sw.zeta[1]):.2f}, "
                              f"{z.imag / (2 * math.pi):.2f} Hz)")
    np.testing.assert_allclose(sw.zeta.numpy(), (-sw.eigenvalue.real / sw.eigenvalue.abs()).numpy())
    with pytest.raises(ValueError, match="index"):
        sw.describe()
    # the same in float32
    p32 = dataclasses.replace(plant, A=plant.A.float(), B=plant.B.float(), C=plant.C.float(),
                              D=plant.D.float(), x0=plant.x0.float())
    sw32 = track_swing_mode(p32, tcsc=ps.LeadLag(K=torch.tensor(70.0), T1=0.12, T3=0.09))
    assert sw32.eigenvalue.dtype == torch.complex64
    np.testing.assert_allclose(sw32.eigenvalue.numpy(), sw.eigenvalue.numpy(), atol=2e-3)


def test_swing_mode_of_an_unbatched_plant(plant):
    one = dataclasses.replace(plant, A=plant.A[1], B=plant.B[1], C=plant.C[1], D=plant.D[1],
                              x0=plant.x0[1])
    tcsc = ps.LeadLag(**STRONG)
    sw = track_swing_mode(one, tcsc=tcsc)
    assert sw.batch_shape == () and sw.path.path.ndim == 2
    assert sw.describe() == track_swing_mode(plant, tcsc=tcsc).describe(1)
    assert bool(sw.overdamped) and float(sw.zeta) == 1.0


def test_swing_mode_batched_over_controllers(plant):
    K = torch.tensor([[30.0], [150.0]], dtype=torch.float64)  # (2, 1) x plant (3,)
    sw = track_swing_mode(plant, tcsc=ps.LeadLag(K=K, T1=0.12, T3=0.09))
    assert sw.batch_shape == (2, 3) and sw.path.path.shape[:2] == (2, 3)
    for i, k in enumerate((30.0, 150.0)):
        one = track_swing_mode(plant, tcsc=ps.LeadLag(K=k, T1=0.12, T3=0.09))
        np.testing.assert_allclose(sw.path.eigenvalue[i].numpy(), one.path.eigenvalue.numpy(),
                                   atol=1e-9)
    with pytest.raises(TypeError, match="plant must be"):
        track_swing_mode(plant.A)


# --------------------------------------------------------------------------------------------
# residues
# --------------------------------------------------------------------------------------------
def random_system(dtype=torch.float64, batch=()):
    g = torch.Generator().manual_seed(7)
    eye = torch.eye(5, dtype=torch.float64)
    A = torch.randn(*batch, 5, 5, generator=g, dtype=torch.float64) - 2 * eye
    B = torch.randn(*batch, 5, 2, generator=g, dtype=torch.float64)
    C = torch.randn(*batch, 3, 5, generator=g, dtype=torch.float64)
    return A.to(dtype), B.to(dtype), C.to(dtype)


def test_residues_match_the_frequency_response_limit():
    A, B, C = random_system()
    lam = torch.linalg.eigvals(A)
    eye = torch.eye(5, dtype=torch.complex128)
    for m in lam:
        R = residues(A, B, C, m)
        assert R.shape == (3, 2)
        errs = []
        for eps in (1e-4, 1e-5):
            s = m + eps * (1 + 1j)
            G = C.to(torch.complex128) @ torch.linalg.solve(s * eye - A.to(torch.complex128),
                                                            B.to(torch.complex128))
            errs.append(float(((s - m) * G - R).abs().max()))
        assert errs[1] < 1e-4 * (1 + float(R.abs().max()))
        assert errs[1] < errs[0] / 5  # the limit converges as eps -> 0 (error O(eps))


def test_residue_is_the_eigenvalue_sensitivity_to_static_feedback():
    A, B, C = random_system()
    lam = torch.linalg.eigvals(A)
    m = lam[torch.argmax(lam.imag)]
    R = residues(A, B, C, m)
    h = 1e-6
    for i in range(3):
        for j in range(2):
            E = B[:, j : j + 1] @ C[i : i + 1, :]  # u_j = k y_i
            lp = torch.linalg.eigvals(A + h * E)
            lm = torch.linalg.eigvals(A - h * E)
            dl = (lp[(lp - m).abs().argmin()] - lm[(lm - m).abs().argmin()]) / (2 * h)
            assert abs(complex(dl) - complex(R[i, j])) < 1e-6 * (1 + abs(complex(R[i, j])))


@pytest.mark.parametrize("dtype", DTYPES)
def test_residues_batched_and_dtype(dtype):
    A, B, C = random_system(dtype, batch=(2, 3))
    lam = torch.linalg.eigvals(A)
    m = lam[..., 0]
    R = residues(A, B, C, m)
    assert R.shape == (2, 3, 3, 2)
    assert R.dtype == (torch.complex64 if dtype == torch.float32 else torch.complex128)
    for idx in ((0, 0), (1, 2)):
        A64 = A[idx].double()
        lam64 = torch.linalg.eigvals(A64)  # the float64 eigenvalue nearest the float32 one
        m64 = lam64[(lam64 - m[idx].to(torch.complex128)).abs().argmin()]
        one = residues(A64, B[idx].double(), C[idx].double(), m64)
        tol = 1e-3 if dtype == torch.float32 else 1e-10
        np.testing.assert_allclose(R[idx].to(torch.complex128).numpy(), one.numpy(),
                                   atol=tol * (1 + float(one.abs().max())))


def test_residue_angle_convention_and_errors():
    R = torch.tensor([1.0 + 0j, -1.0 + 0j, complex(math.cos(0.5), math.sin(0.5)), 1j, -1j])
    got = residue_angle(R).numpy()
    np.testing.assert_allclose(got, [180.0, 0.0, 180.0 - math.degrees(0.5), 90.0, -90.0],
                               atol=1e-5)
    # the compensation rotates the residue onto the negative real axis: R e^{j phi} < 0
    z = R * torch.exp(1j * torch.deg2rad(residue_angle(R)))
    np.testing.assert_allclose(z.imag.numpy(), 0.0, atol=1e-6)
    assert bool((z.real < 0).all())
    A, B, C = random_system()
    with pytest.raises(ValueError, match="B must have shape"):
        residues(A, B[:4], C, torch.linalg.eigvals(A)[0])
    with pytest.raises(ValueError, match="C must have shape"):
        residues(A, B, C[:, :4], torch.linalg.eigvals(A)[0])
    with pytest.raises(ValueError, match="not an eigenvalue"):
        residues(A, B, C, torch.tensor(100.0 + 0j, dtype=torch.complex128))
    with pytest.raises(TypeError, match="complex"):
        residue_angle(torch.ones(2))


# --------------------------------------------------------------------------------------------
# plots
# --------------------------------------------------------------------------------------------
def test_plot_root_locus_and_mode_loci():
    k, c = torch.tensor(4.0, dtype=torch.float64), torch.tensor(8.0, dtype=torch.float64)
    tr = track_modes(msd_fn(k, c, torch.float64), torch.tensor([2j, -2j]))
    fig = plot_root_locus(tr, labels=["upper", "lower"], title="msd", max_freq_hz=5.0)
    assert isinstance(fig, Figure)
    ax = fig.axes[0]
    assert ax.get_title() == "msd"
    np.testing.assert_allclose(ax.get_ylim(), [-10 * math.pi, 10 * math.pi])
    (up,) = [ln for ln in ax.lines if ln.get_label() == "upper"]
    np.testing.assert_allclose(up.get_ydata(), tr.path[:, 0].imag.numpy())
    (ol,) = [ln for ln in ax.lines if "open loop" in ln.get_label()]
    np.testing.assert_allclose(ol.get_xdata(), [0.0, 0.0])
    (cl,) = [ln for ln in ax.lines if "closed loop" in ln.get_label()]
    np.testing.assert_allclose(np.sort(cl.get_xdata()), [-4 - 12**0.5, -4 + 12**0.5])
    assert len(fig.axes) == 2  # the colour bar for alpha
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    assert buf.getvalue()[:4] == b"\x89PNG"
    with pytest.raises(ValueError, match="labels"):
        plot_root_locus(tr, labels=["one"])
    with pytest.raises(TypeError, match="ModeTrack or SwingMode"):
        plot_root_locus(tr.path)
    # the same locus tracked back from the closed loop: the open-loop marker still at alpha = 0
    back = track_modes(msd_fn(k, c, torch.float64), torch.tensor([-4 + 12**0.5, -4 - 12**0.5]),
                       alpha=(1.0, 0.0))
    ax3 = plot_root_locus(back, labels=["a", "b"]).axes[0]
    (ol,) = [ln for ln in ax3.lines if "open loop" in ln.get_label()]
    np.testing.assert_allclose(np.sort(ol.get_ydata()), [-2.0, 2.0], atol=1e-9)
    assert ol.get_label() == "α = 0 (open loop)"
    # the constant-damping rays are labelled inside the view
    texts = {t.get_text(): t.get_position() for t in ax.texts}
    assert set(texts) >= {"ζ = 0.1", "ζ = 0.3"}
    (x_lo, x_hi), (y_lo, y_hi) = ax.get_xlim(), ax.get_ylim()
    for x, y in texts.values():
        assert x_lo <= x <= x_hi and y_lo <= y <= y_hi

    lam = torch.tensor([[-1 + 5j, -2 + 6j], [-1.5 + 5.5j, -2.5 + 6.5j], [-2 + 6j, -3 + 7j]])
    fig2 = plot_mode_loci(lam, [8.0, 12.0, 18.0], parameter_name="wind speed [m/s]",
                          labels=["GA-LL", "CPSS"])
    ax2 = fig2.axes[0]
    (line,) = [ln for ln in ax2.lines if ln.get_label() == "CPSS"]
    np.testing.assert_allclose(line.get_xdata(), [-2, -2.5, -3])
    assert fig2.axes[1].get_ylabel() == "wind speed [m/s]"
    with pytest.raises(ValueError, match="parameter must have shape"):
        plot_mode_loci(lam, [1.0, 2.0])


# --------------------------------------------------------------------------------------------
# continuation across the points of a sweep (track_sweep, track_swing_sweep)
# --------------------------------------------------------------------------------------------
def _nearest_neighbour_path(A: torch.Tensor, start: complex) -> np.ndarray:
    """The naive rule the continuation replaces: at each point, the eigenvalue nearest the
    previous one."""
    cur, out = start, []
    for M in A:
        cand = torch.linalg.eigvals(M).to(torch.complex128).numpy()
        cur = cand[np.argmin(np.abs(cand - cur))]
        out.append(cur)
    return np.array(out)


def crossing_sweep(dtype):
    """A(p) = Q blockdiag(R(-0.50, 1 + 2p^2), R(-0.52, 3 - 2p^2)) Q^T with R(s, w) = [[s, w],
    [-w, s]] (eigenvalues s +- jw, eigenvectors Q (1, +-j)/sqrt2 fixed): the frequencies cross
    at p = sqrt(1/2)."""
    q, _ = torch.linalg.qr(torch.randn(4, 4, generator=torch.Generator().manual_seed(3),
                                       dtype=torch.float64))
    p = torch.linspace(0.0, 1.0, 6, dtype=torch.float64)
    w1, w2 = 1.0 + 2.0 * p**2, 3.0 - 2.0 * p**2
    B = torch.zeros(6, 4, 4, dtype=torch.float64)
    B[:, 0, 0] = B[:, 1, 1] = -0.50
    B[:, 2, 2] = B[:, 3, 3] = -0.52
    B[:, 0, 1], B[:, 1, 0], B[:, 2, 3], B[:, 3, 2] = w1, -w1, w2, -w2
    return (q @ B @ q.T).to(dtype), p, q, w1, w2


@pytest.mark.parametrize("dtype", DTYPES)
def test_sweep_keeps_modes_through_a_frequency_crossing(dtype):
    A, p, q, w1, w2 = crossing_sweep(dtype)
    start = torch.tensor([-0.50 + 1j, -0.52 + 3j])
    names = ["delta", "omega", "x", "y"]
    tr = track_sweep(A, p, start, state_names=names)
    assert isinstance(tr, SweepTrack) and tr.eigenvalue.shape == (6, 2)
    cdt = torch.complex64 if dtype == torch.float32 else torch.complex128
    assert tr.eigenvalue.dtype == cdt and tr.mac.dtype == dtype
    tol = 1e-4 if dtype == torch.float32 else 1e-12
    expected = np.stack([-0.50 + 1j * w1.numpy(), -0.52 + 1j * w2.numpy()], axis=-1)
    np.testing.assert_allclose(tr.eigenvalue.to(torch.complex128).numpy(), expected, atol=tol)
    # the eigenvectors are fixed, so every neighbour matched directly (MAC 1, no refinement)
    assert tr.n_steps.tolist() == [0, 1, 1, 1, 1, 1]
    np.testing.assert_allclose(tr.mac.double().numpy(), 1.0, atol=10 * tol)
    assert not bool(tr.ambiguous.any()) and tr.ambiguous_points() == []
    np.testing.assert_allclose(tr.frequency_hz.double().numpy(),
                               np.abs(expected.imag) / (2 * np.pi), atol=tol)
    np.testing.assert_allclose(tr.damping.double().numpy(),
                               -expected.real / np.abs(expected), atol=tol)
    # the naive nearest-eigenvalue rule swaps the modes between 0.6 and 0.8 (the test is not
    # trivial), and exactly there the sweep says a nearest-eigenvalue tracker would jump
    naive = _nearest_neighbour_path(A, -0.50 + 1j)
    assert abs(naive[-1] - (-0.52 + 1j)) < 1e-3 and abs(naive[4] - expected[4, 0]) > 0.5
    assert tr.crossed.any(dim=-1).tolist() == [False, False, False, False, True, False]
    # participation in closed form: A is normal, so W = V^H and p_ki = |v_ki|^2 with v = Q u,
    # u = (1, j)/sqrt2 in the mode's block
    u = torch.zeros(4, 2, dtype=torch.complex128)
    u[0, 0], u[1, 0], u[2, 1], u[3, 1] = 1, 1j, 1, 1j
    v = q.to(torch.complex128) @ u / math.sqrt(2)
    rotor = (v[:2].abs() ** 2).sum(dim=0).numpy()  # delta + omega
    assert tr.rotor_states == ("delta", "omega")
    np.testing.assert_allclose(tr.rotor_participation.double().numpy(),
                               np.broadcast_to(rotor, (6, 2)), atol=10 * tol)
    # the callable form gives the same continuation; so does every mode at once
    fn = lambda s: A[int(round(float(s) * 5))]  # noqa: E731 - the sweep points only
    again = track_sweep(fn, p.tolist(), start)
    np.testing.assert_allclose(again.eigenvalue.to(torch.complex128).numpy(),
                               tr.eigenvalue.to(torch.complex128).numpy(), atol=tol)
    every = track_sweep(A, p)
    assert every.eigenvalue.shape == (6, 4) and not bool(every.ambiguous.any())
    first = (every.eigenvalue[0] - (-0.50 + 1j)).abs().argmin()
    np.testing.assert_allclose(every.eigenvalue[:, first].to(torch.complex128).numpy(),
                               expected[:, 0], atol=tol)


def test_sweep_anchor_in_the_middle_batched_and_raw_states():
    A, p, _, w1, w2 = crossing_sweep(torch.float64)
    batch = torch.stack([A, A.flip(0)])  # (2, 6, 4, 4): the second sweep runs backwards
    start = torch.tensor([[-0.50 + 1j * float(w1[3])], [-0.50 + 1j * float(w1[2])]])
    tr = track_sweep(batch, p, start, anchor=3, state_scale=None)
    assert tr.batch_shape == (2,) and tr.anchor == 3 and tr.n_steps[3] == 0
    expected = -0.50 + 1j * w1.numpy()
    np.testing.assert_allclose(tr.eigenvalue[0, :, 0].numpy(), expected, atol=1e-12)
    np.testing.assert_allclose(tr.eigenvalue[1, :, 0].numpy(), expected[::-1], atol=1e-12)
    assert float(tr.mac[0, 3, 0]) == 1.0
    # the refined path runs in the order of the points through the anchor
    np.testing.assert_allclose(tr.path.alpha.numpy(), p.numpy())
    np.testing.assert_allclose(tr.path.path[0, :, 0].numpy(), expected, atol=1e-12)
    last = track_sweep(A, p, torch.tensor([-0.50 + 1j * float(w1[-1])]), anchor=-1)
    assert last.anchor == 5
    np.testing.assert_allclose(last.eigenvalue[:, 0].numpy(), expected, atol=1e-12)


def avoided_crossing(eps: float):
    """Two oscillators R(-0.5, 1 + 2p), R(-0.5, 3 - 2p) coupled by J = [[0, -eps], [eps, 0]]
    both ways, rotated by a fixed Q. In complex form the pair block is [[a1, j eps], [j eps,
    a2]], so the eigenvalues are -0.5 + j(2 -+ sqrt((2p - 1)^2 + eps^2)) and conjugates: the
    frequencies repel (gap >= 2 eps) instead of crossing at p = 1/2."""
    q, _ = torch.linalg.qr(torch.randn(4, 4, generator=torch.Generator().manual_seed(5),
                                       dtype=torch.float64))

    def fn(p: float) -> torch.Tensor:
        w1, w2 = 1.0 + 2.0 * p, 3.0 - 2.0 * p
        A = torch.zeros(4, 4, dtype=torch.float64)
        A[:2, :2] = torch.tensor([[-0.5, w1], [-w1, -0.5]])
        A[2:, 2:] = torch.tensor([[-0.5, w2], [-w2, -0.5]])
        J = torch.tensor([[0.0, -eps], [eps, 0.0]])
        A[:2, 2:], A[2:, :2] = J, J
        return q @ A @ q.T

    def branches(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r = np.sqrt((2 * p - 1) ** 2 + eps**2)
        return -0.5 + 1j * (2 - r), -0.5 + 1j * (2 + r)

    return fn, branches, q


def test_sweep_follows_a_resolved_avoided_crossing_continuously():
    fn, branches, q = avoided_crossing(0.2)
    p = np.linspace(0.0, 1.0, 6)
    for s in p:  # the closed form is right
        lam = torch.linalg.eigvals(fn(float(s))).numpy()
        lo, hi = branches(s)
        np.testing.assert_allclose(np.sort(lam.imag), np.sort([-hi.imag, -lo.imag, lo.imag,
                                                               hi.imag]), atol=1e-12)
    lower, upper = branches(p)
    tr = track_sweep(fn, p, torch.tensor([complex(lower[0])]))
    # between 0.4 and 0.6 the eigenvectors rotate by 45 degrees (direct MAC 1/2: ambiguous),
    # so that interval is refined and the continuous (lower) branch is followed throughout
    np.testing.assert_allclose(tr.eigenvalue[:, 0].numpy(), lower, atol=1e-12)
    assert float(tr.mac[3, 0]) == pytest.approx(0.5, abs=1e-6)
    assert int(tr.n_steps[3]) > 1 and tr.n_steps.tolist()[:3] == [0, 1, 1]
    assert not bool(tr.ambiguous.any()) and not bool(tr.crossed.any())
    # ... and the mode has exchanged character: at p = 1 it lives in the second oscillator
    v = q.T.to(torch.complex128) @ tr.vectors[-1, :, 0]
    assert float((v[2:].abs() ** 2).sum() / (v.abs() ** 2).sum()) > 0.98


def test_sweep_passes_an_avoided_crossing_narrower_than_the_step_by_character():
    fn, branches, q = avoided_crossing(0.005)
    p = np.linspace(0.0, 1.0, 6)
    lower, upper = branches(p)
    tr = track_sweep(fn, p, torch.tensor([complex(lower[0])]))
    # the neighbours' eigenvectors match clearly (MAC ~ 1): the mode keeps its character and
    # moves across the gap (2 sqrt(0.2^2 + eps^2) at 0.6), which `crossed` reports
    expected = np.where(p < 0.5, lower, upper)
    np.testing.assert_allclose(tr.eigenvalue[:, 0].numpy(), expected, atol=1e-12)
    assert tr.n_steps.tolist() == [0, 1, 1, 1, 1, 1] and not bool(tr.ambiguous.any())
    assert tr.crossed[:, 0].tolist() == [False, False, False, True, False, False]
    v = q.T.to(torch.complex128) @ tr.vectors[-1, :, 0]
    assert float((v[:2].abs() ** 2).sum() / (v.abs() ** 2).sum()) > 0.999


def test_sweep_flags_a_jump_it_cannot_resolve(caplog):
    def fn(p: float) -> torch.Tensor:
        theta = 0.0 if p < 0.5 else math.pi / 4  # eigenvectors jump by 45 degrees at 0.5
        r = torch.tensor([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]],
                         dtype=torch.float64)
        return r @ torch.diag(torch.tensor([-1.0 - p, -1.05 - p], dtype=torch.float64)) @ r.T

    p = [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]
    with caplog.at_level("WARNING", logger="powersys.tracking"):
        tr = track_sweep(fn, p, max_halvings=6)  # no exception, unlike track_modes
    assert tr.ambiguous.any(dim=-1).tolist() == [False, False, False, True, False, False]
    assert tr.ambiguous_points() == [0.6]
    assert int(tr.n_steps[3]) > 1  # refined down to 0.2 / 2**6 before giving up
    assert "ambiguous" in caplog.text and "0.6" in caplog.text
    # both modes are still reported (a one-to-one assignment), on their eigenvalues
    np.testing.assert_allclose(np.sort(tr.eigenvalue[3].real.numpy()), [-1.65, -1.6])


def test_sweep_of_a_repeated_eigenvalue_is_not_ambiguous():
    """Two identical lags (eigenvalue -2 - p twice, driven by an oscillator): within their
    eigenspace the eigenvectors are an arbitrary basis, so no single MAC is high; the match to
    the eigenspace (MAC with the subspace) decides."""
    S = torch.eye(5, dtype=torch.float64) + 0.3 * torch.randn(
        5, 5, generator=torch.Generator().manual_seed(1), dtype=torch.float64)

    def fn(p: float) -> torch.Tensor:
        A = torch.zeros(5, 5, dtype=torch.float64)
        A[0, 0] = A[1, 1] = -2.0 - p
        A[0, 2], A[1, 3], A[1, 4] = 1.0 + p, 0.5 - p, 2.0 * p
        A[2:4, 2:4] = torch.tensor([[-0.3, 3.0 + p], [-3.0 - p, -0.3]])
        A[4, 4] = -5.0
        return S @ A @ torch.linalg.inv(S)

    p = [0.0, 0.25, 0.5, 0.75, 1.0]
    tr = track_sweep(fn, p)
    assert not bool(tr.ambiguous.any()) and tr.n_steps.tolist() == [0, 1, 1, 1, 1]
    for i, s in enumerate(p):
        expected = [-5.0, -2.0 - s, -2.0 - s, -0.3 + 1j * (3 + s), -0.3 - 1j * (3 + s)]
        got = tr.eigenvalue[i].numpy()
        np.testing.assert_allclose(got[np.lexsort((got.imag, got.real))],
                                   np.array(expected)[np.lexsort((np.imag(expected),
                                                                  np.real(expected)))],
                                   atol=1e-9)


def test_sweep_bad_inputs_are_named():
    A, p, _, _, _ = crossing_sweep(torch.float64)
    with pytest.raises(ValueError, match="matrices must have shape"):
        track_sweep(A[..., :3], p)
    with pytest.raises(ValueError, match="matrices must hold at least 2"):
        track_sweep(A[:1], p[:1])
    with pytest.raises(ValueError, match="matrices must be finite"):
        track_sweep(torch.full_like(A, math.nan), p)
    with pytest.raises(TypeError, match="matrices must be a torch.Tensor"):
        track_sweep(A.numpy(), p)
    with pytest.raises(TypeError, match="matrices must be a real floating"):
        track_sweep(A.to(torch.complex128), p)
    with pytest.raises(ValueError, match=r"points must have shape \(n_points,\)"):
        track_sweep(A, p[:4])
    with pytest.raises(ValueError, match="points must be strictly"):
        track_sweep(A, torch.tensor([0.0, 0.2, 0.2, 0.6, 0.8, 1.0]))
    with pytest.raises(ValueError, match="points must be finite"):
        track_sweep(A, torch.tensor([0.0, 0.2, math.nan, 0.6, 0.8, 1.0]))
    with pytest.raises(ValueError, match="points must be given"):
        track_sweep(lambda s: A[0])
    with pytest.raises(ValueError, match=r"matrices\(0.2\) returned shape"):
        track_sweep(lambda s: A[0] if s == 0 else A[0, :3, :3], [0.0, 0.2])
    with pytest.raises(ValueError, match="anchor must be"):
        track_sweep(A, p, anchor=6)
    with pytest.raises(ValueError, match="max_halvings must be"):
        track_sweep(A, p, max_halvings=-1)
    with pytest.raises(ValueError, match="state_names has 3 names"):
        track_sweep(A, p, state_names=["delta", "omega", "x"])
    with pytest.raises(ValueError, match="rotor_states"):
        track_sweep(A, p, state_names=["a", "b", "c", "d"])
    with pytest.raises(ValueError, match="state_scale must be"):
        track_sweep(A, p, state_scale="balance")
    with pytest.raises(ValueError, match="state_scale must be finite and positive"):
        track_sweep(A, p, state_scale=torch.tensor([1.0, 0.0, 1.0, 1.0]))
    with pytest.raises(ValueError, match=r"state_scale must have shape \(\.\.\., N = 4\)"):
        track_sweep(A, p, state_scale=torch.ones(3))
    with pytest.raises(ValueError, match="start indices"):
        track_sweep(A, p, torch.tensor([7]))
    with pytest.raises(ValueError, match="mac_min"):
        track_sweep(A, p, mac_min=1.0)
    fn, _, _ = avoided_crossing(0.2)  # needs a refinement between 0.4 and 0.6
    mats = torch.stack([fn(s) for s in np.linspace(0.0, 1.0, 6)])
    with pytest.raises(ValueError, match=r"matrix_fn\(0.5\) returned shape \(3, 3\)"):
        track_sweep(mats, np.linspace(0.0, 1.0, 6),
                    matrix_fn=lambda s: torch.zeros(3, 3, dtype=torch.float64))
    with pytest.raises(ValueError, match="matrix_fn must be a callable"):
        track_sweep(mats, np.linspace(0.0, 1.0, 6), matrix_fn=mats)


# --- the study plant over a wind-speed sweep -------------------------------------------------
#: the study's linearised ANFIS-PSS (results/controllers.json, "ANFIS-PSS (linearised)"):
#: its loop-gain swing mode jumps branches between 8.5 and 9 m/s
LINEARISED_ANFIS = dict(g_omega=28.145204567223683, g_rate=2.1054594959410116,
                        limits=(-0.1, 0.1), rate_time_constant=0.02)
#: the documented continuity bound of the swing mode along this sweep: |d lambda| per m/s
SWING_RATE_BOUND = 1.0


@pytest.fixture(scope="module")
def wind_sweep():
    v = torch.arange(8.0, 18.01, 0.5, dtype=torch.float64)
    op = ps.operating_point(ps.StudyCase(), P=0.9, Vt=1.0, wind_speed=v)
    return v, ps.linearize(None, op)


def test_swing_sweep_is_continuous_where_the_loop_gain_pick_jumps(wind_sweep):
    v, plant = wind_sweep
    pss = ps.LinearFeedback(**LINEARISED_ANFIS)
    sw = track_swing_sweep(plant, v, pss=pss)
    assert isinstance(sw, SwingSweep) and sw.eigenvalue.shape == (21,)
    step = float(v[1] - v[0])
    jumps = (sw.eigenvalue[1:] - sw.eigenvalue[:-1]).abs()
    assert float(jumps.max()) <= SWING_RATE_BOUND * step
    # the per-point loop-gain continuation jumps by about 9.5 /s between 8.5 and 9 m/s (the
    # referee's finding): the bound is violated there, so it separates the two definitions
    gain = sw.gain_track.eigenvalue
    gain_jumps = (gain[1:] - gain[:-1]).abs()
    assert float(gain_jumps[1]) > 10 * SWING_RATE_BOUND * step
    assert sw.branch_switch.tolist() == [False, False] + [True] * 19
    # at the anchor (8 m/s) both agree; every reported value is a closed-loop eigenvalue
    assert complex(sw.eigenvalue[0]) == pytest.approx(complex(gain[0]), abs=1e-10)
    loop = close_loop(plant, pss, None)
    res = modal_analysis(loop.A.detach(), loop.state_names)
    gap = (res.eigenvalues - sw.eigenvalue.unsqueeze(-1)).abs().amin(dim=-1)
    assert float(gap.max()) < 1e-9
    # the rotor participation is that of modal_analysis for the same eigenvalue
    idx = (res.eigenvalues - sw.eigenvalue.unsqueeze(-1)).abs().argmin(dim=-1, keepdim=True)
    rotor = torch.gather(res.participation[..., :2, :].sum(dim=-2), -1, idx).squeeze(-1)
    np.testing.assert_allclose(sw.rotor_participation.numpy(), rotor.numpy(), atol=1e-9)
    assert not bool(sw.ambiguous.any()) and not bool(sw.overdamped.any())
    np.testing.assert_allclose(sw.zeta.numpy(), (-sw.eigenvalue.real / sw.eigenvalue.abs()).numpy())
    text = sw.describe(4)
    z = complex(sw.eigenvalue[4])
    assert text == (f"{z.real:.2f} ± j{z.imag:.2f} (ζ {float(sw.zeta[4]):.2f}, "
                    f"{float(sw.freq_hz[4]):.2f} Hz, rotor {float(sw.rotor_participation[4]):.2f})")


def test_swing_sweep_does_not_depend_on_the_grid_and_float32(wind_sweep):
    v, plant = wind_sweep
    pss = ps.LinearFeedback(**LINEARISED_ANFIS)
    coarse = track_swing_sweep(plant, v, pss=pss)
    fine_v = torch.arange(8.0, 18.01, 0.25, dtype=torch.float64)
    fine_plant = ps.linearize(None, ps.operating_point(ps.StudyCase(), P=0.9, Vt=1.0,
                                                       wind_speed=fine_v))
    fine = track_swing_sweep(fine_plant, fine_v, pss=pss)
    np.testing.assert_allclose(fine.eigenvalue[::2].numpy(), coarse.eigenvalue.numpy(),
                               atol=1e-10)
    p32 = dataclasses.replace(plant, A=plant.A.float(), B=plant.B.float(), C=plant.C.float(),
                              D=plant.D.float(), x0=plant.x0.float())
    sw32 = track_swing_sweep(p32, v.float(), pss=ps.LinearFeedback(**LINEARISED_ANFIS))
    assert sw32.eigenvalue.dtype == torch.complex64
    np.testing.assert_allclose(sw32.eigenvalue.to(torch.complex128).numpy(),
                               coarse.eigenvalue.numpy(), atol=2e-3)


def test_swing_sweep_batched_anchor_and_errors(wind_sweep):
    v, plant = wind_sweep
    sub = dataclasses.replace(plant, A=plant.A[::4], B=plant.B[::4], C=plant.C[::4],
                              D=plant.D[::4], x0=plant.x0[::4])  # 8, 10, ..., 18 m/s
    K = torch.tensor([[30.0], [70.0]], dtype=torch.float64)
    tcsc = ps.LeadLag(K=K, T1=0.12, T3=0.09)
    sw = track_swing_sweep(sub, v[::4], tcsc=tcsc, anchor=-1)
    assert sw.batch_shape == (2,) and sw.eigenvalue.shape == (2, 6)
    for i, k in enumerate((30.0, 70.0)):
        one = track_swing_sweep(sub, v[::4], tcsc=ps.LeadLag(K=k, T1=0.12, T3=0.09),
                                anchor=5)
        np.testing.assert_allclose(sw.eigenvalue[i].numpy(), one.eigenvalue.numpy(), atol=1e-10)
    # at the anchor the sweep starts from the loop-gain swing mode
    np.testing.assert_allclose(sw.eigenvalue[:, -1].numpy(), sw.gain_track.eigenvalue[:, -1]
                               .numpy(), atol=1e-10)
    with pytest.raises(ValueError, match="index"):
        sw.describe(0)
    with pytest.raises(ValueError, match="plant must have the sweep"):
        track_swing_sweep(sub, v, tcsc=tcsc)
    with pytest.raises(ValueError, match="anchor must be"):
        track_swing_sweep(sub, v[::4], tcsc=tcsc, anchor=6)
    with pytest.raises(ValueError, match="start is set by track_swing_sweep"):
        track_swing_sweep(sub, v[::4], tcsc=tcsc, start=[0])
    with pytest.raises(TypeError, match="plant must be"):
        track_swing_sweep(sub.A, v[::4])
