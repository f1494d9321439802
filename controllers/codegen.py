"""CasADi functions as compiled C, built once per machine and kept in a cache.

CasADi's virtual machine evaluates the centroidal model's RK4 step and Jacobians over 12 nodes in
3.1 ms here; the same function generated as C and compiled with `gcc -O1` takes 0.37 ms (8x). The
compile takes about 10 s, so the library is cached under the SHA-256 of its C source (which holds
the robot's mass and inertia as constants), the flags, the compiler's version, CasADi's version
and the machine: each robot variant compiles once, and every later process loads it. Where no C
compiler is found, or the build or the load fails, the function runs in the virtual machine, as
before, with a warning.

The cache is `$LOCOBENCH_CACHE/casadi` (default `~/.cache/locobench/casadi`).

`BufferedFunction` calls a function through CasADi's buffer interface, on numpy arrays bound once:
turning a DM result into numpy costs about 0.1 us per entry (1.4 ms for the 14,400 of a 100-node
Jacobian), more than the compiled function itself.
"""

from __future__ import annotations

import hashlib
import os
import platform
import shlex
import shutil
import subprocess
import tempfile
import warnings
from pathlib import Path

import casadi as ca
import numpy as np

COMPILER_FLAGS = ("-O1", "-shared", "-fPIC")


def cache_dir() -> Path:
    root = os.environ.get("LOCOBENCH_CACHE") or Path.home() / ".cache" / "locobench"
    return Path(root) / "casadi"


def compiled(fn: ca.Function) -> ca.Function:
    """`fn` loaded from a compiled shared library (built on first use), or `fn` itself where C
    cannot be built or loaded here (with a warning)."""
    command = shlex.split(os.environ.get("CC", "gcc"))  # e.g. CC="ccache gcc"
    compiler = shutil.which(command[0]) if command else None
    if compiler is None:
        warnings.warn(f"no C compiler found (CC={os.environ.get('CC', 'gcc')!r}): {fn.name()} runs in CasADi's "
                      f"virtual machine (about 8x slower)", RuntimeWarning, stacklevel=2)
        return fn
    command = [compiler, *command[1:]]
    generator = ca.CodeGenerator(f"{fn.name()}.c", {"with_header": False})
    generator.add(fn)
    text = generator.dump().encode()
    # what makes a library loadable and right: its source, flags, compiler, CasADi and the machine
    identity = [" ".join(COMPILER_FLAGS), _compiler_version(command), ca.__version__, platform.machine(),
                platform.system()]
    digest = hashlib.sha256(text + "\n".join(identity).encode()).hexdigest()[:20]
    library = cache_dir() / f"{fn.name()}_{digest}.so"
    for attempt in range(2):
        if not library.exists():
            try:
                _build(command, text, library)
            except (OSError, subprocess.SubprocessError) as exc:
                detail = getattr(exc, "stderr", b"") or b""
                warnings.warn(f"compiling {fn.name()} failed ({exc}; {detail.decode(errors='replace')[-500:]}); "
                              f"it runs in CasADi's virtual machine", RuntimeWarning, stacklevel=2)
                return fn
        try:
            return ca.external(fn.name(), str(library))
        except RuntimeError as exc:  # a damaged cache file: build it again once, then give up
            if attempt == 0:
                library.unlink(missing_ok=True)
                continue
            warnings.warn(f"loading {library} failed ({exc}); {fn.name()} runs in CasADi's virtual machine",
                          RuntimeWarning, stacklevel=2)
    return fn


class BufferedFunction:
    """`fn` called on numpy arrays through its buffer: dense inputs (scalars broadcast), dense
    outputs (column-major, as CasADi stores them; sparse outputs scattered into zeros). A sparse
    input is set by its nonzeros, in CasADi's (column-major) order."""

    def __init__(self, fn: ca.Function):
        self.fn = fn
        self._buf, self._eval = fn.buffer()
        self._inputs, self._flat = [], []
        for i in range(fn.n_in()):
            sp = fn.sparsity_in(i)
            if sp.is_dense():
                self._inputs.append(np.zeros(sp.shape, order="F"))
                self._flat.append(self._inputs[-1].T.reshape(-1))  # the transpose: C-contiguous, same bytes
            else:
                self._inputs.append(np.zeros(sp.nnz()))
                self._flat.append(self._inputs[-1])
            self._buf.set_arg(i, memoryview(self._flat[-1]))
        self._outputs, self._scatter = [], []
        self._shapes = [fn.sparsity_out(i).shape for i in range(fn.n_out())]
        for i in range(fn.n_out()):
            sp = fn.sparsity_out(i)
            self._outputs.append(np.zeros(sp.nnz()))
            self._buf.set_res(i, memoryview(self._outputs[-1]))
            rows, cols = np.array(sp.row(), dtype=np.intp), np.array(sp.get_col(), dtype=np.intp)
            self._scatter.append(None if sp.is_dense() else np.ravel_multi_index((rows, cols), sp.shape, order="F"))

    def __call__(self, *args: np.ndarray | float) -> list[np.ndarray]:
        if len(args) != len(self._inputs):
            raise TypeError(f"{self.fn.name()} takes {len(self._inputs)} inputs, got {len(args)}")
        for i, value in enumerate(args):
            self.set(i, value)
        return self.run()

    def set(self, i: int, value: np.ndarray | float) -> None:
        """Input i, kept for every later run() until set again (a loop that changes a few inputs
        of many sets the others once)."""
        dst = self._inputs[i]
        value = np.asarray(value, dtype=np.float64)
        if value.shape == dst.shape or value.size == 1:
            dst[...] = value
        elif value.ndim == 1 and value.size == dst.size and 1 in dst.shape:  # a vector for a column or row
            dst[...] = value.reshape(dst.shape)
        else:
            what = "" if self.fn.sparsity_in(i).is_dense() else " (its nonzeros)"
            raise ValueError(f"{self.fn.name()}: input {i} has shape {value.shape}, expected {dst.shape}{what}")

    def buffer(self, i: int) -> np.ndarray:
        """Input i's storage as CasADi reads it (its nonzeros, column-major), to be written in place:
        `np.take(x, index, out=f.buffer(i))` gathers an input without a temporary."""
        return self._flat[i]

    def run(self, outputs: tuple[int, ...] | None = None) -> list[np.ndarray]:
        """Evaluate on the inputs set; the outputs (those listed, or all) as dense numpy arrays."""
        self._eval()
        if self._buf.ret() != 0:
            raise RuntimeError(f"{self.fn.name()} failed (return code {self._buf.ret()})")
        out = []
        for i in range(len(self._outputs)) if outputs is None else outputs:
            values, where, shape = self._outputs[i], self._scatter[i], self._shapes[i]
            if where is None:
                flat = values.copy()
            else:
                flat = np.zeros(shape[0] * shape[1])
                flat[where] = values
            out.append(np.ascontiguousarray(flat.reshape(shape, order="F")))  # row-major, as DM.full() gives
        return out


def _compiler_version(command: list[str]) -> str:
    try:
        out = subprocess.run([*command, "--version"], capture_output=True, text=True, timeout=60)
        return out.stdout.splitlines()[0] if out.stdout else command[0]
    except (OSError, subprocess.SubprocessError):
        return command[0]


def _build(command: list[str], source: bytes, library: Path) -> None:
    """Compile into a temporary file beside the target, then rename: parallel workers building the
    same library never load a half-written one."""
    library.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=library.parent) as tmp:
        c_file, so_file = Path(tmp) / "f.c", Path(tmp) / "f.so"
        c_file.write_bytes(source)
        subprocess.run([*command, *COMPILER_FLAGS, str(c_file), "-o", str(so_file), "-lm"], check=True,
                       capture_output=True, timeout=600)
        os.replace(so_file, library)
