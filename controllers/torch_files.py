"""Reading the torch files a user points at (policies, training checkpoints) without running code.

`torch.load(weights_only=False)` unpickles arbitrary objects, and unpickling can execute code: a
checkpoint from a colleague or a download must not be able to do that. Every torch file locobench
reads from a user goes through `load_weights` (tensors, numbers, strings, lists, dicts only; a
TorchScript policy, which is a program, loads only when the user says to trust it), and every
failure is one line that names the file and what it was expected to be.
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import IO, Any

import torch

SB3_MEMBERS = ("data", "policy.pth")  # what every stable-baselines3 save zip holds


def is_sb3_zip(path: str | Path | IO[bytes]) -> bool:
    """A stable-baselines3 save (a zip with `data` and `policy.pth`); torch's own files are zips too,
    so the suffix alone does not tell."""
    try:
        with zipfile.ZipFile(path) as zf:
            names = set(zf.namelist())
    except (OSError, zipfile.BadZipFile):
        return False
    return all(m in names for m in SB3_MEMBERS)


def load_weights(path: str | Path, expected: str) -> Any:
    """torch.load with weights_only=True; any failure is a ValueError naming `path` and `expected`
    (e.g. "an rsl-rl checkpoint"). A missing file is a FileNotFoundError."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no file at {path} (expected {expected})")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # pickle.UnpicklingError, RuntimeError (not a zip/pickle), EOFError, ...
        raise ValueError(f"{path} is not {expected}: {_reason(exc)}") from exc


def _reason(exc: Exception) -> str:
    text = str(exc)
    if "weights_only" in text or "Weights only load failed" in text:
        return ("it holds pickled objects other than tensors and plain values, and locobench does not "
                "unpickle code from files (torch.load weights_only=True)")
    if not text.strip():
        return f"torch.load failed ({type(exc).__name__}: an empty or cut-short file?)"
    return f"torch.load failed ({type(exc).__name__}: {text.strip().splitlines()[0][:160]})"


def require_keys(data: Any, keys: tuple[str, ...], path: str | Path, expected: str) -> dict:
    """`data` as a dict holding `keys`, else a ValueError naming the file and the first missing key."""
    if not isinstance(data, dict):
        raise ValueError(f"{path} is not {expected}: it holds a {type(data).__name__}, not a dict")
    missing = [k for k in keys if k not in data]
    if missing:
        raise ValueError(f"{path} is not {expected}: no {missing[0]!r} entry")
    return data
