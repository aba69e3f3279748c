"""Premise initialisation: k-means and subtractive clustering (Chiu 1994)."""

import math

import numpy as np
import pytest
import torch

from torchanfis import kmeans, subtractive_clustering
from torchanfis.init import cluster_spreads, uniform_partition

D = torch.float64
CENTRES = torch.tensor([[-4.0, 0.0], [0.0, 4.0], [4.0, -2.0], [1.0, -4.0]], dtype=D)


def _blobs(n=50, sd=0.3, seed=0):
    g = torch.Generator().manual_seed(seed)
    return torch.cat([c + sd * torch.randn(n, 2, generator=g, dtype=D) for c in CENTRES])


def test_kmeans_recovers_separated_blobs_and_is_deterministic():
    X = _blobs()
    c, lab = kmeans(X, 4, seed=0)
    assert c.shape == (4, 2) and lab.shape == (200,)
    d = torch.cdist(c, CENTRES)
    assert d.min(0).values.max() < 0.15
    # labels are the nearest centres and centres are the means of their members
    torch.testing.assert_close(lab, torch.cdist(X, c).argmin(1), rtol=0, atol=0)
    for k in range(4):
        torch.testing.assert_close(c[k], X[lab == k].mean(0))
    c2, lab2 = kmeans(X, 4, seed=0)
    assert torch.equal(c, c2) and torch.equal(lab, lab2)
    s = cluster_spreads(X, c, lab)
    torch.testing.assert_close(s, torch.full_like(s, 0.3), rtol=0.3, atol=0)


def test_kmeans_validation():
    with pytest.raises(ValueError, match="n_clusters"):
        kmeans(torch.zeros(3, 2), 5)
    with pytest.raises(ValueError, match="X contains NaN"):
        kmeans(torch.full((3, 2), float("nan")), 1)


def _subclust_reference(X, ra, squash=1.25, accept=0.5, reject=0.15):
    """Independent numpy transcription of Chiu's method (MATLAB subclust acceptance rules)."""
    lo, hi = X.min(0), X.max(0)
    U = (X - lo) / (hi - lo)
    d2 = ((U[:, None, :] - U[None, :, :]) ** 2).sum(-1)
    pot = np.exp(-4.0 / ra**2 * d2).sum(1)
    ref_pot = pot.max()
    centres = []
    while True:
        k = int(np.argmax(pot))
        p = pot[k]
        if p > accept * ref_pot:
            ok = True
        elif p > reject * ref_pot:
            dmin = min(np.linalg.norm(U[k] - c) for c in centres)
            ok = dmin / ra + p / ref_pot >= 1
            if not ok:
                pot[k] = 0.0
                continue
        else:
            break
        centres.append(U[k].copy())
        pot = np.maximum(pot - p * np.exp(-4.0 / (squash * ra) ** 2 * ((U - U[k]) ** 2).sum(1)), 0)
    return np.array(centres) * (hi - lo) + lo


@pytest.mark.parametrize("radius", [0.3, 0.5])
def test_subtractive_clustering_matches_reference_and_finds_blobs(radius):
    X = _blobs(30)
    c, spread = subtractive_clustering(X, radius)
    ref = _subclust_reference(X.numpy(), radius)
    np.testing.assert_allclose(c.numpy(), ref, rtol=1e-12)
    np.testing.assert_allclose(
        spread.numpy(), radius * (X.max(0).values - X.min(0).values).numpy() / math.sqrt(8)
    )
    if radius == 0.5:
        assert c.shape[0] == 4
        assert torch.cdist(c, CENTRES).min(0).values.max() < 0.5
    c2, _ = subtractive_clustering(X, radius, max_clusters=2, chunk_size=7)
    np.testing.assert_allclose(c2.numpy(), ref[:2], rtol=1e-12)


def test_uniform_partition_spacing():
    c, s = uniform_partition(
        torch.tensor([0.0, -1.0], dtype=D), torch.tensor([4.0, 1.0], dtype=D), [5, 1]
    )
    torch.testing.assert_close(c[0], torch.linspace(0, 4, 5, dtype=D))
    assert c[1].tolist() == [0.0] * 5
    # adjacent Gaussians cross at 0.5: sigma = spacing / (2 sqrt(2 ln 2))
    assert s[0, 0].item() == pytest.approx(1.0 / (2 * math.sqrt(2 * math.log(2))))
