"""Saving and loading models: constructor config + state_dict in one ``torch.save`` file.

The file holds a plain dict (format tag, version, config, CPU copies of the state_dict), so it
loads with ``torch.load(weights_only=True)``. Writes are atomic: the payload goes to a temporary
file in the target directory, is flushed and fsync'ed, and then ``os.replace``-d over the target,
so a crash or error while saving never destroys an existing file.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

import torch

from .model import ANFIS

__all__ = ["save", "load", "FORMAT", "VERSION"]

FORMAT = "torchanfis.ANFIS"
VERSION = 1


def save(model: ANFIS, path: str | os.PathLike) -> Path:
    """Write ``model`` to ``path`` atomically.

    Parameters
    ----------
    model : ANFIS
    path : str or PathLike
        Target file. Its directory must exist; an existing file is replaced atomically.

    Returns
    -------
    Path
        The written path.

    Raises
    ------
    IsADirectoryError
        If ``path`` is an existing directory (never replaced).
    TypeError
        If ``model`` is not an :class:`ANFIS`.
    """
    if not isinstance(model, ANFIS):
        raise TypeError(f"model must be an ANFIS, got {type(model).__name__}")
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path must be a str or os.PathLike, got {type(path).__name__}")
    target = Path(path)
    if target.is_dir():
        raise IsADirectoryError(f"path {str(target)!r} is a directory; give a file name")
    directory = target.parent if str(target.parent) else Path(".")
    if not directory.is_dir():
        raise FileNotFoundError(f"directory of path {str(target)!r} does not exist")
    payload: dict[str, Any] = {
        "format": FORMAT,
        "version": VERSION,
        "config": model.config,
        "state_dict": {k: v.detach().cpu().clone() for k, v in model.state_dict().items()},
    }
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=directory)
    try:
        with os.fdopen(fd, "wb") as fh:
            torch.save(payload, fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return target


def load(path: str | os.PathLike, map_location: Any = None) -> ANFIS:
    """Read a model written by :func:`save` (``weights_only=True``: no code is unpickled).

    Parameters
    ----------
    path : str or PathLike
    map_location : optional
        Device for the model (default CPU), as for ``torch.load``.

    Returns
    -------
    ANFIS
        Same architecture and parameters; predictions match the saved model bit for bit on the
        same device.
    """
    target = Path(path)
    if target.is_dir():
        raise IsADirectoryError(f"path {str(target)!r} is a directory, not a saved model")
    payload = torch.load(target, map_location="cpu", weights_only=True)
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise ValueError(f"{str(target)!r} is not a torchanfis model file")
    if payload.get("version") != VERSION:
        raise ValueError(
            f"unsupported torchanfis file version {payload.get('version')!r} (expected {VERSION})"
        )
    config = dict(payload["config"])
    device = torch.device(map_location) if map_location is not None else torch.device("cpu")
    model = ANFIS(**config, device=device)
    model.load_state_dict(payload["state_dict"])
    return model
