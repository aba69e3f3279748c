"""Premise initialisation: grid placement, k-means and subtractive clustering (Chiu 1994).

All routines are pure torch, follow the dtype and device of their inputs and never touch the
global random state (k-means takes a ``seed`` for its own ``torch.Generator``).

Spreads
-------
The clustering routines return a *spread* per centre and input: the standard deviation of a
Gaussian MF that would describe the cluster. :meth:`MembershipFunction.from_centers_spreads`
turns it into the parameters of any MF family with the same half-maximum width.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import Tensor

from . import _checks

__all__ = ["uniform_partition", "kmeans", "subtractive_clustering", "cluster_spreads"]

#: ratio between the half width at half maximum and the standard deviation of a Gaussian
HWHM_PER_SIGMA = math.sqrt(2.0 * math.log(2.0))


def uniform_partition(
    lows: Tensor, highs: Tensor, n_mfs: int | Sequence[int]
) -> tuple[Tensor, Tensor]:
    """Evenly spaced centres with neighbours crossing at degree 0.5.

    Parameters
    ----------
    lows, highs : Tensor, shape (n_inputs,)
        Per-input ranges, ``lows < highs``.
    n_mfs : int or sequence of int
        MFs per input. With unequal counts the result is padded to ``max(n_mfs)`` columns by
        repeating each input's last MF; the padding is never referenced by the rules.

    Returns
    -------
    centers : Tensor, shape (n_inputs, max(n_mfs))
        ``linspace(low, high, n)`` per input (the midpoint when ``n == 1``).
    spreads : Tensor, shape (n_inputs, max(n_mfs))
        Gaussian-equivalent standard deviation ``spacing / (2 sqrt(2 ln 2))``, so adjacent
        Gaussians cross at 0.5 (MATLAB ``genfis1``); ``(high - low) / (2 sqrt(2 ln 2))`` for a
        single MF.
    """
    lows, highs = _checks.check_ranges(lows, highs)
    n_inputs = lows.numel()
    counts = _checks.check_n_mfs(n_mfs, n_inputs)
    width = max(counts)
    centers = torch.empty(n_inputs, width, dtype=lows.dtype, device=lows.device)
    spreads = torch.empty_like(centers)
    for i, n in enumerate(counts):
        lo, hi = lows[i], highs[i]
        if n == 1:
            c = ((lo + hi) / 2).reshape(1)
            spacing = hi - lo
        else:
            c = torch.linspace(0.0, 1.0, n, dtype=lows.dtype, device=lows.device) * (hi - lo) + lo
            spacing = (hi - lo) / (n - 1)
        centers[i, :n] = c
        centers[i, n:] = c[-1]
        spreads[i, :] = spacing / (2.0 * HWHM_PER_SIGMA)
    return centers, spreads


def _sq_dists(a: Tensor, b: Tensor) -> Tensor:
    """Squared Euclidean distances, shape (len(a), len(b)), clamped at zero."""
    d = (a * a).sum(-1, keepdim=True) - 2.0 * a @ b.mT + (b * b).sum(-1).unsqueeze(-2)
    return d.clamp_min_(0.0)


def _assign(X: Tensor, centers: Tensor, max_elems: int = 2**22) -> tuple[Tensor, Tensor]:
    """Nearest centre per sample and its squared distance, in row chunks of bounded memory."""
    rows = max(1, max_elems // max(1, centers.shape[0]))
    labels, d2 = [], []
    for s in range(0, X.shape[0], rows):
        dist = _sq_dists(X[s : s + rows], centers)
        m, idx = dist.min(-1)
        labels.append(idx)
        d2.append(m)
    return torch.cat(labels), torch.cat(d2)


def kmeans(
    X: Tensor,
    n_clusters: int,
    *,
    n_iter: int = 100,
    n_init: int = 3,
    seed: int | None = 0,
) -> tuple[Tensor, Tensor]:
    """Lloyd's k-means with k-means++ seeding, vectorised in torch.

    Parameters
    ----------
    X : Tensor, shape (n_samples, n_features)
    n_clusters : int
        ``1 <= n_clusters <= n_samples``.
    n_iter : int
        Maximum Lloyd iterations per restart (stops early when the labels stop changing).
    n_init : int
        Restarts; the run with the lowest inertia wins.
    seed : int or None
        Seed of a private ``torch.Generator`` (``None``: non-deterministic).

    Returns
    -------
    centers : Tensor, shape (n_clusters, n_features)
    labels : Tensor, shape (n_samples,), int64
        Index of the closest centre of each sample.
    """
    X = _checks.as_tensor(X, "X")
    if X.ndim != 2:
        raise ValueError(f"X must be 2-D (n_samples, n_features), got shape {tuple(X.shape)}")
    _checks.check_finite(X, "X")
    n = X.shape[0]
    k = _checks.check_int(n_clusters, "n_clusters", minimum=1)
    if k > n:
        raise ValueError(f"n_clusters={k} exceeds the number of samples {n}")
    n_iter = _checks.check_int(n_iter, "n_iter", minimum=1)
    n_init = _checks.check_int(n_init, "n_init", minimum=1)
    gen = torch.Generator(device="cpu")
    if seed is None:
        gen.seed()
    else:
        gen.manual_seed(int(seed))

    best: tuple[float, Tensor, Tensor] | None = None
    for _ in range(n_init):
        # k-means++ seeding (Arthur & Vassilvitskii 2007)
        first = int(torch.randint(n, (1,), generator=gen))
        centers = X[first : first + 1].clone()
        d2 = _sq_dists(X, centers).squeeze(-1)
        for _j in range(1, k):
            total = d2.sum()
            if float(total) <= 0.0:  # all points coincide with chosen centres
                idx = int(torch.randint(n, (1,), generator=gen))
            else:
                probs = (d2 / total).to("cpu", torch.float64)
                idx = int(torch.multinomial(probs, 1, generator=gen))
            centers = torch.cat([centers, X[idx : idx + 1]], 0)
            d2 = torch.minimum(d2, _sq_dists(X, X[idx : idx + 1]).squeeze(-1))
        labels = torch.full((n,), -1, dtype=torch.long, device=X.device)
        for _it in range(n_iter):
            new_labels, d2 = _assign(X, centers)
            if torch.equal(new_labels, labels):
                break
            labels = new_labels
            counts = torch.bincount(labels, minlength=k).to(X.dtype)
            sums = torch.zeros_like(centers).index_add_(0, labels, X)
            empty = counts == 0
            centers = torch.where(
                empty.unsqueeze(-1), centers, sums / counts.clamp_min(1).unsqueeze(-1)
            )
            if bool(empty.any()):  # re-seed empty clusters at the worst-explained samples
                worst = d2.argsort(descending=True)
                centers[empty] = X[worst[: int(empty.sum())]]
        labels, d2 = _assign(X, centers)
        inertia = float(d2.sum())
        if best is None or inertia < best[0]:
            best = (inertia, centers, labels)
    assert best is not None
    return best[1], best[2]


def cluster_spreads(X: Tensor, centers: Tensor, labels: Tensor) -> Tensor:
    """Per-cluster, per-feature standard deviation of the members about their centre.

    Clusters with fewer than two members, or zero spread along a feature, get the mean spread
    of the other clusters along that feature (or ``range / (2 k)`` if there is none).

    Parameters
    ----------
    X : Tensor, shape (n_samples, n_features)
    centers : Tensor, shape (k, n_features)
    labels : Tensor, shape (n_samples,)

    Returns
    -------
    Tensor, shape (k, n_features)
        Positive spreads.
    """
    k = centers.shape[0]
    counts = torch.bincount(labels, minlength=k).to(X.dtype).unsqueeze(-1)
    sq = torch.zeros_like(centers).index_add_(0, labels, (X - centers[labels]) ** 2)
    std = (sq / counts.clamp_min(1)).sqrt()
    valid = (counts >= 2) & (std > 0)
    rng = (X.max(0).values - X.min(0).values).clamp_min(torch.finfo(X.dtype).eps)
    fallback_default = rng / (2.0 * k)
    n_valid = valid.sum(0)
    mean_valid = torch.where(valid, std, torch.zeros_like(std)).sum(0) / n_valid.clamp_min(1)
    fallback = torch.where(n_valid > 0, mean_valid, fallback_default)
    return torch.where(valid, std, fallback.expand_as(std))


def subtractive_clustering(
    X: Tensor,
    radius: float = 0.5,
    *,
    squash: float = 1.25,
    accept: float = 0.5,
    reject: float = 0.15,
    max_clusters: int | None = None,
    chunk_size: int = 2048,
) -> tuple[Tensor, Tensor]:
    """Subtractive clustering (Chiu 1994), with the acceptance rules of MATLAB ``subclust``.

    The data are scaled to the unit hypercube. Each sample's potential is
    ``P_i = sum_j exp(-4 ||x_i - x_j||^2 / r_a^2)``. The sample of highest potential becomes a
    centre and every potential is reduced by ``P* exp(-4 ||x_i - c||^2 / r_b^2)``,
    ``r_b = squash * r_a``. A candidate with potential ``P`` is accepted when
    ``P > accept * P1`` (``P1`` the first centre's potential), rejected and the search ends when
    ``P < reject * P1``, and otherwise accepted only if ``d_min / r_a + P / P1 >= 1`` (``d_min``
    the distance to the nearest centre); a refused candidate's potential is set to zero.

    Parameters
    ----------
    X : Tensor, shape (n_samples, n_features)
    radius : float
        Range of influence ``r_a`` in the unit hypercube (``0 < radius``), MATLAB default 0.5.
    squash, accept, reject : float
        Chiu's squash factor and acceptance / rejection ratios (MATLAB defaults).
    max_clusters : int or None
        Stop after this many centres.
    chunk_size : int
        Rows per block when computing the initial potentials (memory ``O(chunk * n)``).

    Returns
    -------
    centers : Tensor, shape (n_clusters, n_features)
        In the units of ``X``.
    spreads : Tensor, shape (n_features,)
        ``radius * (max - min) / sqrt(8)`` per feature (MATLAB's Gaussian sigma for genfis2).
    """
    X = _checks.as_tensor(X, "X")
    if X.ndim != 2:
        raise ValueError(f"X must be 2-D (n_samples, n_features), got shape {tuple(X.shape)}")
    _checks.check_finite(X, "X")
    radius = _checks.check_float(radius, "radius", minimum=0.0, strict_min=True)
    squash = _checks.check_float(squash, "squash", minimum=0.0, strict_min=True)
    accept = _checks.check_float(accept, "accept", minimum=0.0, maximum=1.0)
    reject = _checks.check_float(reject, "reject", minimum=0.0, maximum=accept)
    max_clusters = _checks.check_optional_int(max_clusters, "max_clusters", minimum=1)
    chunk_size = _checks.check_int(chunk_size, "chunk_size", minimum=1)

    lo = X.min(0).values
    span = X.max(0).values - lo
    span = torch.where(span > 0, span, torch.ones_like(span))
    U = (X - lo) / span  # unit hypercube
    alpha = 4.0 / radius**2
    beta = 4.0 / (squash * radius) ** 2
    pot = torch.cat(
        [
            torch.exp(-alpha * _sq_dists(U[s : s + chunk_size], U)).sum(-1)
            for s in range(0, len(U), chunk_size)
        ]
    )
    centers: list[Tensor] = []
    ref = None
    limit = max_clusters if max_clusters is not None else len(U)
    while len(centers) < limit:
        p_max, idx = pot.max(0)
        p_max_f = float(p_max)
        if ref is None:
            ref = p_max_f
        if p_max_f <= 0.0:
            break
        ratio = p_max_f / ref
        cand = U[idx]
        if ratio <= reject:
            break
        if ratio <= accept and centers:
            d_min = float(torch.stack([(cand - c).norm() for c in centers]).min())
            if d_min / radius + ratio < 1.0:
                pot[idx] = 0.0  # refused: too weak and too close to an existing centre
                continue
        centers.append(cand)
        pot = (pot - p_max * torch.exp(-beta * ((U - cand) ** 2).sum(-1))).clamp_min_(0.0)
    C = torch.stack(centers) * span + lo
    spreads = radius * (X.max(0).values - lo) / math.sqrt(8.0)
    spreads = torch.where(spreads > 0, spreads, torch.full_like(spreads, radius / math.sqrt(8.0)))
    return C, spreads
