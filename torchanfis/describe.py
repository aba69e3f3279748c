"""Human-readable views of a model: rule text and membership-function plots."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch

from .model import ANFIS

__all__ = ["rule_strings", "plot_membership"]


def _names(names: Sequence[str] | None, n: int, prefix: str, what: str) -> list[str]:
    if names is None:
        return [prefix] if (n == 1 and prefix == "y") else [f"{prefix}{i + 1}" for i in range(n)]
    names = list(names)
    if len(names) != n or not all(isinstance(s, str) for s in names):
        raise ValueError(f"{what} must be {n} strings, got {names!r}")
    return names


def _fmt(v: float, precision: int) -> str:
    return f"{v:.{precision}g}"


def _linear(coefs: Sequence[float], names: Sequence[str], precision: int) -> str:
    """``0.12 x1 - 0.5 x2 + 0.3`` from coefficients (last one the bias)."""
    terms = [(c, n) for c, n in zip(coefs[:-1], names, strict=True)] + [(coefs[-1], "")]
    out = ""
    for k, (c, n) in enumerate(terms):
        mag = _fmt(abs(c), precision) if k else _fmt(c, precision)
        body = f"{mag} {n}" if n else mag
        if k == 0:
            out = body
        else:
            out += f" - {body}" if c < 0 else f" + {body}"
    return out


def rule_strings(
    model: ANFIS,
    input_names: Sequence[str] | None = None,
    output_names: Sequence[str] | None = None,
    precision: int = 3,
) -> list[str]:
    """One line of text per rule.

    Example: ``IF x1 is MF1_3 AND x2 is MF2_1 THEN y = 0.12 x1 - 0.5 x2 + 0.3``, where
    ``MFi_j`` is the j-th MF (1-based) of input i. Several outputs are joined by ``"; "``.

    Parameters
    ----------
    model : ANFIS
    input_names : sequence of str, optional
        Default ``x1, x2, ...``.
    output_names : sequence of str, optional
        Default ``y`` (one output) or ``y1, y2, ...``.
    precision : int
        Significant digits of the coefficients.

    Returns
    -------
    list of str, length n_rules
    """
    if not isinstance(model, ANFIS):
        raise TypeError(f"model must be an ANFIS, got {type(model).__name__}")
    if isinstance(precision, bool) or not isinstance(precision, int) or precision < 1:
        raise ValueError(f"precision must be an int >= 1, got {precision!r}")
    xs = _names(input_names, model.n_inputs, "x", "input_names")
    ys = _names(output_names, model.n_outputs, "y", "output_names")
    index = model.rules.index.tolist()
    coefs = model.consequents.coefficients.detach().cpu().tolist()  # (R, width, O)
    lines = []
    for r, combo in enumerate(index):
        premise = " AND ".join(f"{xs[i]} is MF{i + 1}_{j + 1}" for i, j in enumerate(combo))
        outs = []
        for o, yname in enumerate(ys):
            col = [coefs[r][j][o] for j in range(len(coefs[r]))]
            rhs = _fmt(col[0], precision) if model.order == 0 else _linear(col, xs, precision)
            outs.append(f"{yname} = {rhs}")
        lines.append(f"IF {premise} THEN {'; '.join(outs)}")
    return lines


def plot_membership(
    model: ANFIS,
    input_names: Sequence[str] | None = None,
    x_range: Any = None,
    *,
    n_points: int = 400,
):
    """Plot every input's membership functions, one panel per input.

    Pure: builds a :class:`matplotlib.figure.Figure` with the object-oriented API (no pyplot
    state); the caller saves or shows it.

    Parameters
    ----------
    model : ANFIS
    input_names : sequence of str, optional
    x_range : (low, high) or array-like of shape (n_inputs, 2), optional
        Plotting range (one for all inputs or per input). Default: each MF family's
        ``default_range()`` (e.g. centre +- 3 sigma for Gaussians).
    n_points : int
        Samples per curve.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    if not isinstance(model, ANFIS):
        raise TypeError(f"model must be an ANFIS, got {type(model).__name__}")
    names = _names(input_names, model.n_inputs, "x", "input_names")
    n_in = model.n_inputs
    mf = model.membership
    if x_range is None:
        ranges = mf.default_range().cpu().double()
    else:
        ranges = torch.as_tensor(x_range, dtype=torch.float64)
        if ranges.shape == (2,):
            ranges = ranges.expand(n_in, 2)
        if ranges.shape != (n_in, 2) or not bool((ranges[:, 1] > ranges[:, 0]).all()):
            raise ValueError(
                f"x_range must be (low, high) or of shape ({n_in}, 2) with low < high, "
                f"got {tuple(ranges.shape)}"
            )
    t = torch.linspace(0.0, 1.0, n_points, dtype=torch.float64)
    grid = ranges[:, :1].T + t.unsqueeze(-1) * (ranges[:, 1] - ranges[:, 0])  # (P, n_in)
    with torch.no_grad():
        mu = mf(grid.to(model.dtype).to(model.device)).double().cpu()  # (P, n_in, n_mfs)
    fig = Figure(figsize=(6.0, 2.2 * n_in), layout="constrained")
    axes = fig.subplots(n_in, 1, squeeze=False)[:, 0]
    for i, ax in enumerate(axes):
        for j in range(model.n_mfs[i]):
            ax.plot(grid[:, i].numpy(), mu[:, i, j].numpy(), label=f"MF{i + 1}_{j + 1}")
        ax.set_xlabel(names[i])
        ax.set_ylabel("degree")
        ax.set_ylim(-0.02, 1.05)
        if model.n_mfs[i] <= 10:
            ax.legend(loc="upper right", fontsize="small")
    return fig
