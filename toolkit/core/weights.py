"""Reading and checking weights files, for every learned plug-in: ``torch.load`` with
``weights_only=True`` (no pickled code ever runs), one-line errors that never quote the file,
refusal of non-float or non-finite tensors, strict loading into a module, and the resolution of a
plug-in's default weights from its environment variable and candidate files."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Optional

import torch
from torch import nn

from toolkit.core.errors import ToolkitError

DENORMAL_FLUSH = 1e-30  # the released checkpoints hold ~20 K denormal weights (dead filters)


def read_tensors(path: str | os.PathLike, what: str = "a torch weights file") -> dict:
    """The checked state dict in ``path`` (bare or ``{'state_dict': ...}``), keys as saved; ``what``
    names the expected file in the one-line errors."""
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise ToolkitError("weights file not found", path) from None
    except Exception as exc:
        raise ToolkitError(load_failure(exc, what), path) from None
    if isinstance(data, dict) and isinstance(data.get("state_dict"), dict):
        data = data["state_dict"]
    if not isinstance(data, dict) or not all(isinstance(v, torch.Tensor) for v in data.values()):
        raise ToolkitError(f"expected {what}: a state dict (or {{'state_dict': ...}}) of tensors", path)
    check_weight_values(data, path)
    return data


def read_state_dict(path: str | os.PathLike) -> dict:
    """:func:`read_tensors` without DataParallel's ``module.`` prefix."""
    return {k.removeprefix("module."): v for k, v in read_tensors(path).items()}


def load_failure(exc: Exception, what: str) -> str:
    """One line saying why ``torch.load(weights_only=True)`` refused a file, without echoing its bytes
    (torch's own messages run over many lines and may quote the file's content)."""
    text = str(exc)
    if "Weights only load failed" in text and "GLOBAL" in text:
        return (f"not loaded: the file holds pickled objects besides tensors, which weights-only loading never "
                f"runs; save {what} as a plain state dict of tensors")
    if isinstance(exc, IsADirectoryError):
        return f"is a folder, not {what}"
    return f"not {what} ({type(exc).__name__}: empty, truncated or another format)"


def check_weight_values(state: dict, path: str | os.PathLike) -> None:
    """Refuse integer, bool or complex tensors and NaN/inf values: loaded, they give black images or
    NaN boxes without a word. Integer buffers such as BatchNorm's ``num_batches_tracked`` are allowed."""
    for key, value in state.items():
        if key.endswith("num_batches_tracked"):
            continue
        if not value.is_floating_point():
            raise ToolkitError(f"weights must be floating point, but {key} is {str(value.dtype).removeprefix('torch.')}",
                               path)
    bad = [k for k, v in state.items() if v.is_floating_point() and not bool(torch.isfinite(v).all())]
    if bad:
        raise ToolkitError(f"weights hold NaN or inf values in {len(bad)} tensor(s), first {bad[0]}", path)


def load_weights(model: nn.Module, path: str | os.PathLike, flush_denormals: bool = True) -> int:
    """Load ``path`` strictly into ``model``; return how many tiny weights were flushed to zero.

    Flushing |w| < 1e-30 leaves the authors' golden outputs bit-identical and makes the CPU forward
    ~20–50× faster: denormal arithmetic is microcoded on x86 (``../shared/reference/README.md`` B.2).
    """
    state = read_state_dict(path)
    own = model.state_dict()
    missing = sorted(set(own) - set(state))
    unexpected = sorted(set(state) - set(own))
    wrong = [f"{k} {tuple(state[k].shape)} vs {tuple(own[k].shape)}" for k in own
             if k in state and state[k].shape != own[k].shape]
    if missing or unexpected or wrong:
        parts = []
        if missing:
            parts.append(f"missing {', '.join(missing[:4])}{' ...' if len(missing) > 4 else ''}")
        if unexpected:
            parts.append(f"unexpected {', '.join(unexpected[:4])}{' ...' if len(unexpected) > 4 else ''}")
        if wrong:
            parts.append(f"shape {', '.join(wrong[:2])}")
        raise ToolkitError(f"weights do not fit {type(model).__name__}: {'; '.join(parts)}", path)
    flushed = 0
    state = {k: v.float() for k, v in state.items()}
    if flush_denormals:
        for k, v in state.items():
            tiny = v.abs() < DENORMAL_FLUSH
            flushed += int(tiny.sum())
            state[k] = torch.where(tiny, torch.zeros_like(v), v)
    model.load_state_dict(state, strict=True)
    return flushed



def find_weights(env_var: str, *candidates: Path) -> Optional[str]:
    """``$env_var``, else the first of ``candidates`` that exists (our committed weights, then the
    authors' checkpoint in ../shared). A variable naming no file is an error: falling back silently
    would run other weights than the user chose."""
    if os.environ.get(env_var):
        chosen = Path(os.environ[env_var]).expanduser()
        if not chosen.is_file():
            raise ToolkitError(f"${env_var} names no weights file", chosen)
        return str(chosen)
    for path in candidates:
        if path.is_file():
            return str(path)
    return None
