"""One eval writes into an output directory at a time.

Two evals appending to one results.jsonl would each run every episode the other is running, and
interleave run.json. `output_lock(dir)` holds an advisory lock (`flock` on DIR/.lock, the call
filelock's Unix backend makes; the kernel releases it when the process ends, however it ends) for
the whole command; a second eval on the same directory refuses at once with a one-line error that
names the holder. The lock is re-entrant within a process (an eval's sweeps take it again).
"""

from __future__ import annotations

import fcntl
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

LOCK_FILE = ".lock"
_held: dict[Path, int] = {}  # directory -> depth, for this process


@contextmanager
def output_lock(out_dir: Path) -> Iterator[None]:
    """Hold `out_dir`'s lock for the block; a ValueError names the process holding it."""
    out_dir.mkdir(parents=True, exist_ok=True)
    key = out_dir.resolve()
    if key in _held:
        _held[key] += 1
        try:
            yield
        finally:
            _held[key] -= 1
        return
    path = out_dir / LOCK_FILE
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 512, 0).decode(errors="replace").strip() or "another process"
            raise ValueError(f"{out_dir} is in use by another locobench command ({holder}); wait for it to "
                             f"finish, or give another --out") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"pid {os.getpid()}: {' '.join(sys.argv)[:300]}".encode(), 0)
        _held[key] = 1
        try:
            yield
        finally:
            del _held[key]
            os.ftruncate(fd, 0)
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)
