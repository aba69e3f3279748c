"""Premise initialisation: grid placement, k-means, subtractive clustering (Chiu 1994) and
fuzzy c-means (Bezdek 1981).

All routines are pure torch, follow the dtype and device of their inputs and never touch the
global random state (k-means takes a ``seed`` for its own ``torch.Generator``).

Spreads
-------
The clustering routines return a *spread* per centre and input: the standard deviation of a
Gaussian MF that would describe the cluster. :meth:`MembershipFunction.from_centers_spreads`
turns it into the parameters of any MF family with the same half-maximum width.

Every spread is at least ``min_rel`` (default :data:`MIN_SPREAD_REL` = 1e-3) times the standard
deviation of its feature over all the data: a cluster whose members share one value of a
feature (a binary feature, or a cluster of one sample) would otherwise get a width of
``1e-16`` (rounding noise) and, as a Gaussian, a firing strength that is an indicator function.
"""

from __future__ import annotations

import logging
import math
import warnings
from collections.abc import Sequence
from typing import Any

import torch
from torch import Tensor

from . import _checks
from .lstsq import _mean_scale

logger = logging.getLogger(__name__)

__all__ = [
    "uniform_partition",
    "kmeans",
    "subtractive_clustering",
    "cluster_spreads",
    "check_radius",
    "fcm",
    "fuzzy_spreads",
    "MIN_SPREAD_REL",
]

#: ratio between the half width at half maximum and the standard deviation of a Gaussian
HWHM_PER_SIGMA = math.sqrt(2.0 * math.log(2.0))

#: smallest cluster spread, as a fraction of the feature's standard deviation over the data
MIN_SPREAD_REL = 1e-3

#: allowed influence radii of subtractive clustering (``4 / r^2`` finite in float64)
_RADIUS_RANGE = (1e-150, 1e150)


def _spread_floor(X: Tensor, min_rel: float) -> Tensor:
    """``min_rel * std`` per feature (``min_rel`` for a constant feature), shape (n_features,)."""
    sd = X.std(0, correction=0) if X.shape[0] > 1 else torch.zeros_like(X[0])
    return min_rel * torch.where(sd > 0, sd, torch.ones_like(sd))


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
    lows, highs = _checks.check_ranges((lows, highs), ("lows", "highs"))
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


def _generator(seed: Any) -> torch.Generator:
    """A private CPU generator seeded with ``seed`` (validated; ``None``: non-deterministic)."""
    seed = _checks.check_seed(seed)
    gen = torch.Generator(device="cpu")
    if seed is None:
        gen.seed()
    else:
        gen.manual_seed(seed)
    return gen


def _sq_dists(a: Tensor, b: Tensor) -> Tensor:
    """Squared Euclidean distances, shape (len(a), len(b)), clamped at zero."""
    d = (a * a).sum(-1, keepdim=True) - 2.0 * a @ b.mT + (b * b).sum(-1).unsqueeze(-2)
    return d.clamp_min_(0.0)


#: elements of the (samples x centres) score block of one k-means assignment step
_ASSIGN_BLOCK = 2**18
#: A Lloyd step in which more than ``n_samples // _FULL_UPDATE_FRACTION`` samples change cluster
#: recomputes the cluster sums from scratch; in the others only the samples that moved are
#: subtracted from their old cluster's sum and added to their new one's (the late iterations
#: move a few samples, and this skips a pass over the data).
_FULL_UPDATE_FRACTION = 4


def _assign(XT1: Tensor, centers: Tensor) -> Tensor:
    """Index of the nearest centre of every sample, shape (n_samples,), int64.

    ``XT1`` is the transposed data with a row of ones below it (n_features + 1, n_samples),
    contiguous. The index maximises ``x . c_j - ||c_j||^2 / 2`` (half of ``-||x - c_j||^2``
    without the sample's own ``||x||^2``), so one ``mm`` of the centres with ``-||c_j||^2 / 2``
    appended against ``XT1`` gives every score (no broadcast copy of a bias term), per block of
    at most :data:`_ASSIGN_BLOCK` scores, laid out (k, block) so that the maximum runs over the
    short axis (about twice the speed of the (block, k) layout at k = 8).
    """
    scored = torch.cat([centers, (centers * centers).sum(-1, keepdim=True).mul_(-0.5)], 1)
    cols = max(1, _ASSIGN_BLOCK // max(1, centers.shape[0]))
    return torch.cat([
        torch.mm(scored, XT1[:, s : s + cols]).max(0).indices
        for s in range(0, XT1.shape[1], cols)
    ])


def _cluster_sums(X: Tensor, labels: Tensor, k: int) -> tuple[Tensor, Tensor]:
    """Member counts (k,), int64, and per-cluster sums of the samples (k, n_features)."""
    sums = X.new_zeros(k, X.shape[1]).index_add_(0, labels, X)
    return torch.bincount(labels, minlength=k), sums


def _residuals(X: Tensor, centers: Tensor, labels: Tensor) -> Tensor:
    """Squared distance of every sample to its centre, computed directly (no cancellation)."""
    return (X - centers[labels]).pow(2).sum(-1)


def _sample_indices(weights: Tensor, size: int, gen: torch.Generator) -> Tensor:
    """``size`` indices drawn independently with probability ``weights / weights.sum()``
    (inverse CDF in float64, uniforms from the private CPU generator); uniform where every
    weight is 0. An index of weight 0 is never drawn otherwise. Shape (size,), int64."""
    n = weights.shape[0]
    cum = weights.to(torch.float64).cumsum(0)
    total = float(cum[-1])
    if not total > 0.0:
        return torch.randint(n, (size,), generator=gen).to(weights.device)
    u = (torch.rand(size, generator=gen, dtype=torch.float64) * total).to(cum.device)
    return torch.searchsorted(cum, u, right=True).clamp_max_(n - 1)


def _kmeanspp(X: Tensor, XT: Tensor, xn: Tensor, k: int, gen: torch.Generator) -> Tensor:
    """Greedy k-means++ seeding: each new centre is the best, by the resulting potential
    ``sum_i min_j ||x_i - c_j||^2``, of ``2 + floor(ln k)`` candidates drawn with probability
    proportional to the current potential (Arthur & Vassilvitskii 2007, sec. 6; scikit-learn's
    default). ``XT``: ``X.T`` contiguous, ``xn``: ``||x_i||^2`` (n_samples,). Returns
    (k, n_features)."""
    n = X.shape[0]
    trials = 2 + int(math.log(k))
    first = int(torch.randint(n, (1,), generator=gen))
    chosen = [first]
    d2 = (X - X[first]).pow(2).sum(-1)
    for _ in range(1, k):
        cand = _sample_indices(d2, trials, gen)
        c = X[cand]  # (trials, n_features); distances expanded as scikit-learn's, clamped
        dc = torch.addmm(xn.unsqueeze(0) + xn[cand].unsqueeze(1), c, XT, alpha=-2.0)
        pot = torch.minimum(d2.unsqueeze(0), dc.clamp_min_(0.0))
        best = int(pot.sum(-1).argmin())
        chosen.append(int(cand[best]))
        d2 = pot[best]
    return X[chosen].clone()


def kmeans(
    X: Tensor,
    n_clusters: int,
    *,
    n_iter: int = 100,
    n_init: int = 3,
    seed: int | None = 0,
) -> tuple[Tensor, Tensor]:
    """Lloyd's k-means with greedy k-means++ seeding, vectorised in torch.

    Each restart seeds by greedy k-means++ (:func:`_kmeanspp`, as scikit-learn's
    ``init="k-means++"``) and runs Lloyd iterations until the labels stop changing (the
    "strict convergence" of scikit-learn's ``tol=0``) or ``n_iter`` iterations; an emptied
    cluster is re-seeded at the worst-explained samples. Memory ``O(n_samples)`` beyond ``X``.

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

    Raises
    ------
    TypeError
        A count or ``seed`` that is not an int (a bool, float or string).
    ValueError
        ``X`` not 2-D or not finite, ``n_clusters > n_samples``, or a negative seed.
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
    gen = _generator(seed)
    XT = X.mT.contiguous()
    xn = (X * X).sum(-1)
    XT1 = torch.cat([XT, XT.new_ones(1, n)])

    best: tuple[float, Tensor, Tensor] | None = None
    for _ in range(n_init):
        centers = _kmeanspp(X, XT, xn, k, gen)
        labels = _assign(XT1, centers)
        counts, sums = _cluster_sums(X, labels, k)
        for _it in range(n_iter):
            empty = counts == 0
            centers = torch.where(
                empty.unsqueeze(-1), centers, sums / counts.clamp_min(1).unsqueeze(-1)
            )
            if bool(empty.any()):  # re-seed empty clusters at the worst-explained samples
                worst = _residuals(X, centers, labels).argsort(descending=True)
                centers[empty] = X[worst[: int(empty.sum())]]
            new_labels = _assign(XT1, centers)
            moved = (new_labels != labels).nonzero().squeeze(1)
            if moved.numel() == 0:
                break
            if moved.numel() > n // _FULL_UPDATE_FRACTION:
                counts, sums = _cluster_sums(X, new_labels, k)
            else:  # move only the samples that changed cluster
                src, dst, Xm = labels[moved], new_labels[moved], X[moved]
                counts += torch.bincount(dst, minlength=k) - torch.bincount(src, minlength=k)
                sums.index_add_(0, dst, Xm).index_add_(0, src, Xm, alpha=-1)
            labels = new_labels
        inertia = float(_residuals(X, centers, labels).sum())
        if best is None or inertia < best[0]:
            best = (inertia, centers, labels)
    assert best is not None
    return best[1], best[2]


def cluster_spreads(
    X: Tensor, centers: Tensor, labels: Tensor, *, min_rel: float = MIN_SPREAD_REL
) -> Tensor:
    """Per-cluster, per-feature standard deviation of the members about their centre.

    Clusters with fewer than two members, or a spread along a feature of at most
    ``min_rel * std(feature)``, get the mean spread of the other clusters along that feature
    (or ``range / (2 k)`` if there is none); every spread is then at least
    ``min_rel * std(feature)``.

    Parameters
    ----------
    X : Tensor, shape (n_samples, n_features)
    centers : Tensor, shape (k, n_features)
    labels : Tensor, shape (n_samples,)
    min_rel : float
        Floor relative to each feature's standard deviation over ``X`` (``> 0``).

    Returns
    -------
    Tensor, shape (k, n_features)
        Positive spreads.
    """
    min_rel = _checks.check_float(min_rel, "min_rel", minimum=0.0, strict_min=True)
    floor = _spread_floor(X, min_rel)
    k = centers.shape[0]
    counts = torch.bincount(labels, minlength=k).to(X.dtype).unsqueeze(-1)
    sq = torch.zeros_like(centers).index_add_(0, labels, (X - centers[labels]) ** 2)
    std = (sq / counts.clamp_min(1)).sqrt()
    valid = (counts >= 2) & (std > floor)
    rng = X.max(0).values - X.min(0).values
    fallback_default = rng / (2.0 * k)
    n_valid = valid.sum(0)
    mean_valid = torch.where(valid, std, torch.zeros_like(std)).sum(0) / n_valid.clamp_min(1)
    fallback = torch.where(n_valid > 0, mean_valid, fallback_default)
    return torch.maximum(torch.where(valid, std, fallback.expand_as(std)), floor)


def check_radius(radius: Any, n_features: int | None = None) -> float | tuple[float, ...]:
    """Validate an influence radius of subtractive clustering.

    Parameters
    ----------
    radius : float or sequence of float
        One radius for every dimension, or one per dimension (MATLAB ``subclust``'s vector
        form), each positive and finite.
    n_features : int, optional
        Dimensions of the data; a sequence must have this length.

    Returns
    -------
    float or tuple of float

    Raises
    ------
    TypeError
        A radius that is not a real number (a string, a bool), or a mapping.
    ValueError
        A radius ``<= 0`` or not finite, an empty sequence or one of the wrong length.
    """
    if isinstance(radius, (str, bytes, dict)) or not hasattr(radius, "__len__"):
        if isinstance(radius, Tensor) and radius.ndim > 0:
            return check_radius(radius.tolist(), n_features)
        return _checks.check_float(radius, "radius", minimum=0.0, strict_min=True)
    values = tuple(
        _checks.check_float(r, f"radius[{i}]", minimum=0.0, strict_min=True)
        for i, r in enumerate(radius)
    )
    if not values:
        raise ValueError("radius must be a positive float or a non-empty sequence of them")
    if n_features is not None and len(values) != n_features:
        raise ValueError(
            f"radius has {len(values)} entries for data of {n_features} dimensions: give one "
            "radius, or one per dimension (inputs, then outputs when the outputs are clustered)"
        )
    return values


#: samples from which subtractive clustering warns about its O(N^2) work
SUBTRACTIVE_WARN_SAMPLES = 20_000

#: kernels per second of that warning's time estimate (measured: 1.25e9 in 7.4 s, 1 thread)
_KERNELS_PER_SECOND = 1.5e8


def _potentials(Us: Tensor, alpha: float, block: int) -> Tensor:
    """``P_i = sum_j exp(-alpha ||u_i - u_j||^2)``, shape (n,), by square blocks of side
    ``block``: memory ``O(block^2 + n)``; the kernel matrix is symmetric, so each block above
    the diagonal is evaluated once and summed along both axes (half the kernels)."""
    n = Us.shape[0]
    Us = Us - Us.mean(0)  # distances unchanged, less cancellation in the expansion below
    sq = (Us * Us).sum(-1)
    # -alpha d^2 = [u_i, |u_i|^2, 1] . [2 alpha u_j, -alpha, -alpha |u_j|^2], one product
    left = torch.cat([Us, sq.unsqueeze(-1), torch.ones_like(sq).unsqueeze(-1)], -1)
    right = torch.cat([2.0 * alpha * Us, torch.full_like(sq, -alpha).unsqueeze(-1),
                       (-alpha * sq).unsqueeze(-1)], -1)
    pot = torch.zeros_like(sq)
    starts = range(0, n, block)
    report = max(1, len(starts) // 10)
    for bi, a in enumerate(starts):
        b = min(a + block, n)
        for c in range(a, n, block):  # the blocks on and right of the diagonal
            e = min(c + block, n)
            E = (left[a:b] @ right[c:e].mT).clamp_max_(0.0).exp_()  # (b - a, e - c)
            pot[a:b] += E.sum(-1)
            if c != a:
                pot[c:e] += E.sum(0)  # its mirror below the diagonal
        if len(starts) > 1 and (bi + 1) % report == 0:
            logger.info("subtractive clustering: potentials of %d of %d samples", b, n)
    return pot


def subtractive_clustering(
    X: Tensor,
    radius: float | Sequence[float] = 0.5,
    *,
    squash: float = 1.25,
    accept: float = 0.5,
    reject: float = 0.15,
    max_clusters: int | None = None,
    chunk_size: int = 2048,
) -> tuple[Tensor, Tensor]:
    """Subtractive clustering (Chiu 1994), with the acceptance rules of MATLAB ``subclust``.

    The data are scaled to the unit hypercube and each dimension ``d`` divided by its radius
    ``r_d`` (MATLAB's vector ``radii``; one radius ``r`` for all: ``r_d = r``). Each sample's
    potential is ``P_i = sum_j exp(-4 ||u_i - u_j||^2)`` in these units. The sample of
    highest potential becomes a centre and every potential is reduced by
    ``P* exp(-4 ||u_i - c||^2 / squash^2)``. A candidate with potential ``P`` is accepted when
    ``P > accept * P1`` (``P1`` the first centre's potential), rejected and the search ends when
    ``P < reject * P1``, and otherwise accepted only if ``d_min + P / P1 >= 1`` (``d_min`` the
    distance to the nearest centre in the same units); a refused candidate's potential is set
    to zero.

    The potentials cost ``N^2 / 2`` Gaussian kernels (symmetric blocks of ``chunk_size``
    samples, memory ``O(chunk_size^2 + N)``: 32 MiB for the default 2048 in float64,
    whatever ``N``); from :data:`SUBTRACTIVE_WARN_SAMPLES` samples on a ``UserWarning``
    gives the count and a time estimate, and the progress is logged (INFO, logger
    ``torchanfis.init``) every tenth of the samples.

    Parameters
    ----------
    X : Tensor, shape (n_samples, n_features)
    radius : float or sequence of float
        Range of influence ``r_a`` in the unit hypercube, MATLAB default 0.5; one per
        feature (MATLAB ``subclust``'s vector form) or one for all. Each radius and
        ``squash`` times it must lie in ``[1e-150, 1e150]`` (``4 / r^2`` must be finite).
    squash, accept, reject : float
        Chiu's squash factor and acceptance / rejection ratios (MATLAB defaults).
    max_clusters : int or None
        Stop after this many centres (the strongest ones: centres are found in decreasing
        order of potential). Callers that must bound the rule count pass their limit + 1 and
        refuse a result of that size (as ``ANFIS.from_data`` does) so that a too-small radius
        fails after ``limit + 1`` centres, not after clustering every sample.
    chunk_size : int
        Side of the square blocks of kernels evaluated at once (memory, not the result:
        the potentials agree to rounding for every block size).

    Returns
    -------
    centers : Tensor, shape (n_clusters, n_features)
        In the units of ``X``.
    spreads : Tensor, shape (n_features,)
        ``r_d * (max - min) / sqrt(8)`` per feature (MATLAB's Gaussian sigma for genfis2).

    Raises
    ------
    TypeError
        A number given as a string or bool.
    ValueError
        ``X`` not 2-D or not finite, a parameter out of its range, or a radius sequence whose
        length is not ``n_features``.
    """
    X = _checks.as_tensor(X, "X")
    if X.ndim != 2:
        raise ValueError(f"X must be 2-D (n_samples, n_features), got shape {tuple(X.shape)}")
    _checks.check_finite(X, "X")
    radius = check_radius(radius, X.shape[1])
    squash = _checks.check_float(squash, "squash", minimum=0.0, strict_min=True)
    accept = _checks.check_float(accept, "accept", minimum=0.0, maximum=1.0)
    reject = _checks.check_float(reject, "reject", minimum=0.0, maximum=accept)
    max_clusters = _checks.check_optional_int(max_clusters, "max_clusters", minimum=1)
    chunk_size = _checks.check_int(chunk_size, "chunk_size", minimum=1)
    radii = (radius,) if isinstance(radius, float) else radius
    for value, what in [(r, "radius") for r in radii] + [
        (squash * r, "squash * radius") for r in radii
    ]:
        if not _RADIUS_RANGE[0] <= value <= _RADIUS_RANGE[1]:
            raise ValueError(
                f"{what} must lie in [{_RADIUS_RANGE[0]:g}, {_RADIUS_RANGE[1]:g}] (4 / r^2 must "
                f"be finite; the radius is a fraction of each input's range, MATLAB's default "
                f"0.5), got {value:g}"
            )
    n = X.shape[0]
    if n >= SUBTRACTIVE_WARN_SAMPLES:
        kernels = n * (n + 1) / 2
        warnings.warn(
            f"subtractive clustering of {n} samples evaluates {kernels:.3g} Gaussian kernels "
            f"(O(N^2): about {kernels / _KERNELS_PER_SECOND:.0f} s on one CPU thread; memory "
            f"stays O(N)); subsample the data, or use init='kmeans' / 'fcm' (O(N) per "
            "iteration), for faster rules",
            UserWarning,
            stacklevel=2,
        )

    lo = X.min(0).values
    span = X.max(0).values - lo
    span = torch.where(span > 0, span, torch.ones_like(span))
    U = (X - lo) / span  # unit hypercube
    if isinstance(radius, float):
        r_eff, Us = radius, U
    else:  # distances in units of each dimension's radius
        r_eff, Us = 1.0, U / torch.tensor(radius, dtype=U.dtype, device=U.device)
    alpha = 4.0 / r_eff**2
    beta = 4.0 / (squash * r_eff) ** 2
    pot = _potentials(Us, alpha, chunk_size)
    centers: list[Tensor] = []
    stacked = Us[:0]  # accepted centres, (n_centres, n_features)
    ref = None
    limit = max_clusters if max_clusters is not None else n
    while len(centers) < limit:
        p_max, idx = pot.max(0)
        p_max_f = float(p_max)
        if ref is None:
            ref = p_max_f
        if p_max_f <= 0.0:
            break
        ratio = p_max_f / ref
        cand = Us[idx]
        if ratio <= reject:
            break
        if ratio <= accept and centers:
            d_min = float((stacked - cand).norm(dim=-1).min())
            if d_min / r_eff + ratio < 1.0:
                pot[idx] = 0.0  # refused: too weak and too close to an existing centre
                continue
        centers.append(idx)
        stacked = torch.cat([stacked, cand.unsqueeze(0)], 0)
        pot = (pot - p_max * torch.exp(-beta * ((Us - cand) ** 2).sum(-1))).clamp_min_(0.0)
    C = X[torch.stack(centers)]
    r_vec = torch.as_tensor(radii, dtype=X.dtype, device=X.device)
    spreads = r_vec * (X.max(0).values - lo) / math.sqrt(8.0)
    spreads = torch.where(spreads > 0, spreads, (r_vec / math.sqrt(8.0)).expand_as(spreads))
    return C, spreads


# --------------------------------------------------------------------------- fuzzy c-means
def _fcm_memberships(X: Tensor, V: Tensor, m: float) -> Tensor:
    """``u_ij = 1 / sum_k (d_ij / d_ik)^(2 / (m - 1))`` as a softmax of ``-log d^2 / (m - 1)``.

    A sample on a centre (``d = 0``) gets membership 1 there (distances floored at ``tiny``).
    """
    d2 = _sq_dists(X, V).clamp_min(torch.finfo(X.dtype).tiny)
    return torch.softmax(-torch.log(d2) / (m - 1.0), dim=-1)


def _fcm_weights(U: Tensor, m: float) -> Tensor:
    """``u_ij^m`` divided by the largest one of each cluster (``max_i u_ij^m``).

    The FCM formulas only use ratios of these weights within a cluster, so the scaling changes
    nothing but the range: without it every ``u_ij^m`` of a cluster underflows to 0 for a
    large ``m`` (``(1/3)^1000 = 0``) and the centre becomes ``0 / 0``. A cluster that is
    nobody's (every ``u_ij = 0``, possible for ``m`` near 1) keeps zero weights.
    """
    top = U.amax(0, keepdim=True)
    return (U / torch.where(top > 0, top, torch.ones_like(top))).pow(m)


def _fcm_centers(X: Tensor, U: Tensor, m: float, previous: Tensor | None = None) -> Tensor:
    """``v_j = sum_i u_ij^m x_i / sum_i u_ij^m``; a cluster without members keeps its
    ``previous`` centre."""
    W = _fcm_weights(U, m)
    total = W.sum(0).unsqueeze(-1)
    V = (W.mT @ X) / torch.where(total > 0, total, torch.ones_like(total))
    return V if previous is None else torch.where(total > 0, V, previous)


def fcm(
    X: Tensor,
    n_clusters: int,
    m: float = 2.0,
    *,
    max_iter: int = 300,
    tol: float = 1e-6,
    seed: int | None = 0,
) -> tuple[Tensor, Tensor]:
    """Fuzzy c-means (Bezdek 1981), the clustering behind MATLAB's ``genfis3``.

    Minimises ``J = sum_i sum_j u_ij^m ||x_i - v_j||^2`` subject to ``sum_j u_ij = 1`` by
    alternating the two necessary conditions
    ``v_j = sum_i u_ij^m x_i / sum_i u_ij^m`` and
    ``u_ij = 1 / sum_k (||x_i - v_j|| / ||x_i - v_k||)^(2 / (m - 1))``, from a random fuzzy
    partition (rows of uniform random numbers normalised to sum 1, as MATLAB's ``initfcm``),
    until the largest change of a membership is below ``tol`` (Bezdek's termination test).
    The computation runs on data centred on their mean (fewer cancellations in the squared
    distances).

    Parameters
    ----------
    X : Tensor, shape (n_samples, n_features)
    n_clusters : int
        ``1 <= n_clusters <= n_samples``.
    m : float
        Fuzzifier, ``> 1`` (2 is Bezdek's and MATLAB's default).
    max_iter : int
    tol : float
        Termination threshold on ``max |U_new - U|``.
    seed : int or None
        Seed of the private generator of the initial partition (``None``: non-deterministic).

    Returns
    -------
    centers : Tensor, shape (n_clusters, n_features)
    memberships : Tensor, shape (n_samples, n_clusters)
        Rows sum to 1; the memberships of ``centers`` (one final update).

    Raises
    ------
    TypeError
        A number given as a string or bool, or a non-int ``seed``.
    ValueError
        ``X`` not 2-D or not finite, ``n_clusters > n_samples``, ``m <= 1`` or another
        parameter out of its range.

    Notes
    -----
    Finite for any ``m > 1``: the weights ``u_ij^m`` are taken relative to the largest one of
    their cluster (only their ratios enter the formulas), so a large ``m`` cannot underflow them
    all to 0, and a cluster that loses every member (possible for ``m`` near 1) keeps its
    previous centre.
    """
    X = _checks.as_tensor(X, "X")
    if X.ndim != 2:
        raise ValueError(f"X must be 2-D (n_samples, n_features), got shape {tuple(X.shape)}")
    _checks.check_finite(X, "X")
    n = X.shape[0]
    k = _checks.check_int(n_clusters, "n_clusters", minimum=1)
    if k > n:
        raise ValueError(f"n_clusters={k} exceeds the number of samples {n}")
    m = _checks.check_float(m, "m", minimum=1.0, strict_min=True)
    max_iter = _checks.check_int(max_iter, "max_iter", minimum=1)
    tol = _checks.check_float(tol, "tol", minimum=0.0, strict_min=True)
    gen = _generator(seed)
    mean = X.mean(0)
    Xc = X - mean
    U = torch.rand(n, k, generator=gen, dtype=torch.float64).to(X.dtype).to(X.device)
    U = U / U.sum(-1, keepdim=True)
    V = _fcm_centers(Xc, U, m)  # every cluster of the random partition has members
    for _ in range(max_iter):
        U_new = _fcm_memberships(Xc, V, m)
        change = float((U_new - U).abs().max())
        U = U_new
        V = _fcm_centers(Xc, U, m, V)
        if change < tol:
            break
    return V + mean, _fcm_memberships(Xc, V, m)


def fuzzy_spreads(
    X: Tensor,
    centers: Tensor,
    memberships: Tensor,
    m: float = 2.0,
    *,
    min_rel: float = MIN_SPREAD_REL,
) -> Tensor:
    """Membership-weighted standard deviation of the data about each fuzzy cluster centre.

    ``s_jd = sqrt(sum_i u_ij^m (x_id - v_jd)^2 / sum_i u_ij^m)`` (the fuzzy analogue of
    :func:`cluster_spreads`, with the weights of the FCM centre update), floored at
    ``min_rel * std(feature)``.

    Parameters
    ----------
    X : Tensor, shape (n_samples, n_features)
    centers : Tensor, shape (k, n_features)
    memberships : Tensor, shape (n_samples, k)
    m : float
        The fuzzifier used by :func:`fcm`, ``> 1``.
    min_rel : float

    Returns
    -------
    Tensor, shape (k, n_features)
        A cluster without members (all its memberships 0) gets the mean spread of the others
        (the floor if there is none).

    Raises
    ------
    TypeError, ValueError
        Bad ``m`` or ``min_rel``.
    """
    m = _checks.check_float(m, "m", minimum=1.0, strict_min=True)
    min_rel = _checks.check_float(min_rel, "min_rel", minimum=0.0, strict_min=True)
    W = _fcm_weights(memberships, m)  # (n, k)
    mean = X.mean(0)
    Xc, Vc = X - mean, centers - mean
    total = W.sum(0).unsqueeze(-1)  # (k, 1)
    second = W.mT @ (Xc * Xc) - 2.0 * Vc * (W.mT @ Xc) + Vc * Vc * total
    valid = (total > 0).expand_as(second)
    sd = (second / torch.where(total > 0, total, torch.ones_like(total))).clamp_min(0.0).sqrt()
    n_valid = valid.sum(0)
    fallback = torch.where(valid, sd, torch.zeros_like(sd)).sum(0) / n_valid.clamp_min(1)
    sd = torch.where(valid, sd, fallback.expand_as(sd))
    return torch.maximum(sd, _spread_floor(X, min_rel))


# --------------------------------------------------------------------------- ANFIS.from_data
def column_stats(X: Tensor) -> tuple[Tensor, Tensor]:
    """Overflow-safe per-column mean and standard deviation, shapes (1, n_columns)."""
    mean, scale = _mean_scale(X.T)
    return mean.T, scale.T


def data_ranges(X: Tensor) -> tuple[Tensor, Tensor]:
    """``[min, max]`` per input; a constant input gets ``v -+ 0.5 max(1, |v|)``."""
    lows = X.min(0).values
    highs = X.max(0).values
    if not bool(torch.isfinite(highs - lows).all()):
        raise ValueError(
            "the range of X (max - min of a column) overflows "
            f"{X.dtype}; rescale X (e.g. standardise it)"
        )
    flat = highs <= lows
    half = 0.5 * lows.abs().clamp_min(1.0)
    return torch.where(flat, lows - half, lows), torch.where(flat, highs + half, highs)


def _subtractive_cap(
    n_samples: int, n_inputs: int, order: int, max_rules: int, budget: int, itemsize: int
) -> tuple[int, str]:
    """Largest rule count subtractive clustering may produce unasked, and why."""
    per_rule = n_inputs + 1 if order == 1 else 1
    caps = [
        (max(1, n_samples // per_rule), f"n_samples // {per_rule} consequent parameters per rule"),
        (max_rules, "max_rules"),
        (max(1, math.isqrt(budget // itemsize) // per_rule), "the memory budget"),
    ]
    return min(caps)


def scatter_premises(
    D: Tensor,
    init: str,
    n_mfs: Any,
    n_rules: int | None,
    *,
    seed: int | None,
    radius: float | Sequence[float],
    fcm_exponent: float,
    order: int,
    n_inputs: int,
    max_rules: int,
    budget: int,
) -> tuple[Tensor, Tensor]:
    """Cluster standardised data for scatter rules (``ANFIS.from_data``).

    Parameters
    ----------
    D : Tensor, shape (n_samples, n_features)
        Standardised inputs (and outputs, for input-output clustering).
    init : {"kmeans", "subtractive", "fcm"}
    n_mfs, n_rules, seed, radius, fcm_exponent, order, max_rules :
        As for ``ANFIS.from_data``; a radius sequence has one entry per column of ``D``.
    n_inputs : int
        Inputs of the model (``<= n_features``).
    budget : int
        Memory budget in bytes of the least-squares system.

    Returns
    -------
    centers, spreads : Tensor, shape (n_rules, n_features)
    """
    n_samples = D.shape[0]
    if init == "subtractive":
        radius = check_radius(radius, D.shape[1])
        if n_rules is not None:
            limit = _checks.check_int(n_rules, "n_rules", minimum=1)
            centers, spread = subtractive_clustering(D, radius, max_clusters=limit)
        else:
            itemsize = torch.empty((), dtype=torch.float64).element_size()
            cap, why = _subtractive_cap(n_samples, n_inputs, order, max_rules, budget, itemsize)
            centers, spread = subtractive_clustering(D, radius, max_clusters=cap + 1)
            if centers.shape[0] > cap:
                larger = (f"{2 * radius:g}" if isinstance(radius, float)
                          else str([2 * r for r in radius]))
                raise ValueError(
                    f"subtractive clustering with radius={radius!r} finds more than {cap} "
                    f"clusters in {D.shape[1]} dimensions ({n_samples} samples; the cap is "
                    f"{why}): raise the radius (e.g. radius={larger}; the radius is a "
                    "fraction of each input's range and sparse high-dimensional data need a "
                    "larger one) or pass n_rules=... to keep the strongest clusters"
                )
        return centers, spread.unsqueeze(0).expand_as(centers)
    if n_rules is None:
        n_rules = _checks.check_int(n_mfs, "n_mfs", minimum=1)
    n_rules = _checks.check_int(n_rules, "n_rules", minimum=1)
    if n_rules > n_samples:
        raise ValueError(f"n_rules={n_rules} exceeds the number of samples {n_samples}")
    if init == "fcm":
        centers, U = fcm(D, n_rules, fcm_exponent, seed=seed)
        return centers, fuzzy_spreads(D, centers, U, fcm_exponent)
    centers, labels = kmeans(D, n_rules, seed=seed)
    return centers, cluster_spreads(D, centers, labels)


def grid_kmeans(
    X: Tensor, Z: Tensor, n_mfs: tuple[int, ...], seed: int | None
) -> tuple[Tensor, Tensor]:
    """Per-input 1-D k-means on the standardised ``Z``: sorted centres and spreads, padded to
    ``(n_inputs, max(n_mfs))`` like :func:`~torchanfis.init.uniform_partition`."""
    n_inputs = X.shape[1]
    width = max(n_mfs)
    C = torch.empty(n_inputs, width, dtype=X.dtype, device=X.device)
    S = torch.empty_like(C)
    for i, n in enumerate(n_mfs):
        n_eff = min(n, int(torch.unique(X[:, i]).numel()))
        if n_eff < n:
            raise ValueError(
                f"input {i} has only {n_eff} distinct values, fewer than n_mfs[{i}]={n}"
            )
        col = Z[:, i : i + 1]
        c, lab = kmeans(col, n, seed=seed)
        sp = cluster_spreads(col, c, lab)
        idx = c[:, 0].argsort()
        C[i, :n], S[i, :n] = c[idx, 0], sp[idx, 0]
        C[i, n:], S[i, n:] = C[i, n - 1], S[i, n - 1]
    return C, S
