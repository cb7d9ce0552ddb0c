"""Low-overhead evaluation of CasADi functions from Python.

Calling a ``casadi.Function`` with NumPy arguments converts every argument and result to a
``DM``; on the 2-core target machine that costs about 50 us per call, two orders of magnitude
more than evaluating the small kinematic expressions themselves.  ``FunctionBuffer`` binds
preallocated NumPy arrays to the function's inputs and outputs once, so an evaluation is a
single C call (about 1 us).  The NMPC and the LM estimator evaluate their functions dozens of
times per control step, so this is where their real-time budget is won.

Arrays are stored column-major (CasADi's layout); :meth:`FastFunction.set` and
:meth:`FastFunction.out` convert shapes.
"""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
import threading
from enum import Enum
from pathlib import Path

import casadi as ca
import numpy as np
import numpy.typing as npt

__all__ = ["FastFunction", "JitMode", "compile_function", "jit_available"]

_LOG = logging.getLogger(__name__)


class JitMode(str, Enum):
    """Whether to compile CasADi functions to machine code with the system C compiler."""

    AUTO = "auto"  # compile when a C compiler is found, else fall back to the virtual machine
    ON = "on"  # compile; fall back (with a warning) if compilation fails
    OFF = "off"  # always use CasADi's virtual machine


def jit_available() -> bool:
    """True when a C compiler usable by CasADi's ``shell`` JIT is on the PATH.

    The environment variable ``TRACKMPC_JIT=off`` disables JIT everywhere (for example on a
    vehicle computer without a compiler, or to compare timings).
    """
    if os.environ.get("TRACKMPC_JIT", "").lower() in ("0", "off", "false", "no"):
        return False
    return _compiler() is not None


def _cache_dir() -> Path:
    """Where compiled functions are kept: ``$TRACKMPC_CACHE_DIR`` or ``~/.cache/trackmpc/jit``."""
    root = os.environ.get("TRACKMPC_CACHE_DIR")
    if root:
        return Path(root)
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "trackmpc" / "jit"


def _compiler() -> str | None:
    for name in (os.environ.get("CC", ""), "gcc", "cc"):
        if name and shutil.which(name):
            return name
    return None


def _build_library(
    function: ca.Function, flags: tuple[str, ...] = ("-O1", "-ffp-contract=off")
) -> Path:
    """Generate C code for ``function``, compile it into the cache once, return the library.

    The library's name carries a hash of the generated source and the flags, so a changed model
    never loads a stale binary; compilation writes to a temporary name and renames (atomic), so
    concurrent processes (campaign workers) can share the cache safely.  ``-ffp-contract=off``:
    no fused multiply-adds, so that an expression compiled here rounds as the same expression
    evaluated on Python floats (the dead reckoning relies on it to be bit for bit the float
    path's).
    """
    cache = _cache_dir()
    cache.mkdir(parents=True, exist_ok=True)
    name = function.name()
    with tempfile.TemporaryDirectory(prefix="trackmpc-jit-") as tmp:
        gen = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        gen.add(function)
        source = Path(gen.generate(tmp + os.sep))
        digest = hashlib.sha256(source.read_bytes() + " ".join(flags).encode()).hexdigest()[:16]
        library = cache / f"{name}_{digest}.so"
        if library.exists():
            return library
        compiler = _compiler()
        if compiler is None:
            raise RuntimeError("no C compiler found")
        partial = Path(tmp) / library.name
        subprocess.run(
            [compiler, *flags, "-fPIC", "-shared", str(source), "-o", str(partial)],
            check=True,
            capture_output=True,
            timeout=300,
        )
        # unique per process and thread: Dask workers may compile the same function in threads
        temporary = cache / f".{library.name}.{os.getpid()}.{threading.get_ident()}.tmp"
        shutil.copyfile(partial, temporary)
        os.replace(temporary, library)
    return library


def compile_function(function: ca.Function, mode: JitMode | str = JitMode.AUTO) -> ca.Function:
    """Return a compiled copy of an SX ``function`` (dense I/O), or the function itself.

    Compilation of the NMPC and estimator functions takes a few seconds once per machine (the
    shared library is cached, see :func:`_build_library`) and makes each evaluation 10-20 times
    faster (measured: 136 us -> 7 us for the 20-sample LM window with its Jacobian).  Any
    failure - no compiler, a compile error, an unwritable cache - falls back to CasADi's
    virtual machine with a logged warning; results are the same, only slower.
    """
    mode = JitMode(mode)
    function = _densified(function)
    if mode is JitMode.OFF or not function.is_a("SXFunction") or not jit_available():
        return function
    try:
        library = _build_library(function)
        return ca.external(function.name(), str(library))
    except (RuntimeError, OSError, subprocess.SubprocessError) as exc:
        _LOG.warning("compiling %s failed, using the CasADi VM: %s", function.name(), exc)
        return function


def _densified(function: ca.Function) -> ca.Function:
    """The same function with dense inputs and outputs (buffers are flat dense arrays)."""
    dense = all(function.sparsity_in(i).is_dense() for i in range(function.n_in())) and all(
        function.sparsity_out(i).is_dense() for i in range(function.n_out())
    )
    if dense:
        return function
    if function.is_a("SXFunction"):
        sx_in = function.sx_in()
        return ca.Function(
            function.name() + "_dense", sx_in, [ca.densify(o) for o in function.call(sx_in)]
        )
    mx_in = function.mx_in()
    return ca.Function(
        function.name() + "_dense", mx_in, [ca.densify(o) for o in function.call(mx_in)]
    )


class FastFunction:
    """A CasADi function bound to preallocated input and output buffers.

    Parameters
    ----------
    function : casadi.Function
        Any function with dense inputs and outputs.

    Notes
    -----
    Not thread-safe: one instance owns one set of buffers.  Results returned by :meth:`out`
    are views into the buffers and are overwritten by the next :meth:`eval`; copy them to keep.
    """

    def __init__(self, function: ca.Function) -> None:
        function = _densified(function)
        self.function = function
        self._in = [np.zeros(function.nnz_in(i)) for i in range(function.n_in())]
        self._out = [np.zeros(function.nnz_out(i)) for i in range(function.n_out())]
        self._in_shape = [function.size_in(i) for i in range(function.n_in())]
        self._out_shape = [function.size_out(i) for i in range(function.n_out())]
        self._buffer, self._eval = function.buffer()
        # casadi's stubs declare (i, memoryview, size); the binding takes a float64 array alone
        for i, arr in enumerate(self._in):
            self._buffer.set_arg(i, arr)  # type: ignore[call-arg, arg-type]
        for i, arr in enumerate(self._out):
            self._buffer.set_res(i, arr)  # type: ignore[call-arg, arg-type]

    def set(self, index: int, value: npt.ArrayLike) -> None:
        """Copy ``value`` (any shape with the input's number of elements) into input ``index``."""
        arr = np.asarray(value, dtype=float)
        rows, cols = self._in_shape[index]
        if arr.ndim == 2 and arr.shape == (rows, cols) and cols > 1:
            self._in[index][:] = arr.ravel(order="F")
        else:
            self._in[index][:] = arr.ravel()

    def input_buffer(self, index: int) -> np.ndarray:
        """The flat array bound to input ``index`` (column-major); writing into it sets the
        input without :meth:`set`'s conversions (for per-step hot paths)."""
        return self._in[index]

    def eval(self) -> None:
        """Evaluate with the current inputs; results land in the output buffers."""
        self._eval()

    def out(self, index: int) -> np.ndarray:
        """Output ``index`` reshaped to its (rows, cols); a view for vectors."""
        rows, cols = self._out_shape[index]
        flat = self._out[index]
        if cols == 1 or rows == 1:
            return flat
        return flat.reshape((rows, cols), order="F")

    def __call__(self, *args: np.ndarray | float) -> tuple[np.ndarray, ...]:
        """Set all inputs, evaluate and return copies of all outputs."""
        for i, value in enumerate(args):
            self.set(i, value)
        self._eval()
        return tuple(np.array(self.out(i)) for i in range(len(self._out)))
