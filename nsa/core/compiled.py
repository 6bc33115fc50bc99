"""How the package compiles its per-point code (numba), and what it says while it does.

Every compiled function is cached on disk: next to its source where that folder is
writable, else in the user's cache folder (numba's own fallback, e.g. ~/.cache/numba, for
a wheel installed into a read-only site-packages), so only the first run after an install
or an update compiles. That run says so on stderr, once, when compiling starts, and
at exit it says how long it took; a run that loads everything from the cache says nothing.

Processes that build the same generalized ufunc at once (the workers of a sweep on a fresh
install) take turns (`build_lock`): numba writes a gufunc's cache as two files, each
naming the other's code by a tag that depends on the order each process compiled in, so
two interleaved writes leave a cache whose every later load crashes (numba issue 10128).
"""

from __future__ import annotations

import atexit
import contextlib
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

import numba
from numba import types
from numba.core import cgutils, event
from numba.extending import intrinsic


def jit(fn=None, **options):
    """numba.njit, cached on disk, with numpy's floating-point semantics (a division by zero
    gives inf or NaN, as in the kernels, instead of raising): the decorator of the
    per-point helpers."""
    options = {"cache": True, "error_model": "numpy", **options}
    if fn is None:
        return lambda f: numba.njit(**options)(f)
    return numba.njit(**options)(fn)


def kernel(signature: str, layout: str):
    """The decorator of a per-point function whose outputs are its last arguments, written
    in place: it becomes that function compiled (`jit`), which other compiled code calls,
    and gains `.batch`, the same function as a generalized ufunc of one float64
    `signature` and `layout` (numpy's core-dimension notation), which runs it over stacks
    of points (leading axes broadcast, as numpy's own functions do) and returns the
    outputs. `.batch` is built at its first call, from the cache but for the first run, so a
    process loads only the kernels it runs batched."""

    def decorate(fn):
        point = jit(fn)
        point.batch = _Batched(fn, signature, layout)
        return point

    return decorate


def _stack_array(dtype):
    """An intrinsic that makes an uninitialised array of `dtype` on the caller's stack."""

    def make(typingctx, shape):
        dims = (shape,) if isinstance(shape, types.Integer) else shape
        if not isinstance(dims, (tuple, types.BaseTuple)) or not all(
            isinstance(d, types.Integer) for d in dims
        ):
            return None
        array = types.Array(dtype, len(dims), "C")

        def codegen(context, builder, signature, args):
            if isinstance(shape, types.Integer):
                values = [args[0]]
            else:
                values = cgutils.unpack_tuple(builder, args[0])
            sizes = [context.cast(builder, v, t, types.intp) for v, t in zip(values, dims)]
            count = context.get_constant(types.intp, 1)
            for size in sizes:
                count = builder.mul(count, size)
            data = builder.alloca(context.get_data_type(dtype), size=count)
            itemsize = context.get_constant(
                types.intp, context.get_abi_sizeof(context.get_data_type(dtype))
            )
            strides, stride = [], itemsize
            for size in reversed(sizes):
                strides.insert(0, stride)
                stride = builder.mul(stride, size)
            out = context.make_array(array)(context, builder)
            context.populate_array(
                out, data=data, shape=sizes, strides=strides, itemsize=itemsize, meminfo=None
            )
            return out._getvalue()

        return array(shape), codegen

    return make


@intrinsic
def scratch(typingctx, shape):
    """An uninitialised float64 array of `shape` (an int, or a tuple of ints), C-ordered,
    on the stack of the compiled function that calls it: a per-point kernel's temporaries
    without the heap. A heap array costs an allocation and a free, and atomic reference
    counts wherever it is passed on: more, per point, than a small kernel's maths. It lives
    until that function returns, so a function never returns one, and never calls it
    inside a loop (each call takes more stack until the return)."""
    return _stack_array(types.float64)(typingctx, shape)


@intrinsic
def index_scratch(typingctx, shape):
    """`scratch` for indices: an uninitialised intp array of `shape` on the caller's stack."""
    return _stack_array(types.intp)(typingctx, shape)


@intrinsic
def flag_scratch(typingctx, shape):
    """`scratch` for flags: an uninitialised boolean array of `shape` on the caller's stack."""
    return _stack_array(types.boolean)(typingctx, shape)


try:
    import fcntl
except ImportError:  # Windows: the processes' turns are not enforced there
    fcntl = None

BUILD_LOCK = Path(tempfile.gettempdir()) / f"nsa-compile-{os.getuid() if fcntl else 0}.lock"
_THREADS = threading.Lock()  # flock orders processes; this, the threads of one


@contextlib.contextmanager
def build_lock():
    """Held while building (compiling or loading from the cache) a generalized ufunc: one
    process of this user at a time, one thread of this process."""
    with _THREADS:
        if fcntl is None:
            yield
            return
        with open(BUILD_LOCK, "a") as f:
            fcntl.flock(f, fcntl.LOCK_EX)
            try:
                yield
            finally:
                fcntl.flock(f, fcntl.LOCK_UN)


class _Batched:
    """A per-point function's generalized ufunc, built when first called."""

    def __init__(self, fn, signature: str, layout: str):
        self.fn, self.signature, self.layout = fn, signature, layout
        self.ufunc = None
        self.__doc__ = fn.__doc__

    def __call__(self, *args, **kwargs):
        if self.ufunc is None:
            with build_lock(), NOTICE.build():
                if self.ufunc is None:
                    self.ufunc = numba.guvectorize(
                        [self.signature], self.layout, nopython=True, cache=True
                    )(self.fn)
        return self.ufunc(*args, **kwargs)


class CompileNotice(event.Listener):
    """Times the compiles numba runs in this process (not what it loads from its cache) and
    says, at the first, that compiling has begun. Compiles nest (a function compiles what it
    calls) and run one at a time under numba's lock: the outermost ones are timed. numba
    compiles a generalized ufunc's own kernel without its compile event (only the helpers
    the kernel calls fire one), so a gufunc's build is a span of its own (`build`), timed
    as a compile where numba compiled anything inside it: a build from the cache is not."""

    def __init__(self):
        self.depth = 0  # open compiles and builds
        self.seconds = 0.0
        self.started = 0.0
        self.compiled = False  # whether the outermost open span compiled
        self.announced = False

    def on_start(self, ev) -> None:
        if not self.announced:
            print(
                "nsa: compiling the control laws and kernels, once after an install or "
                "an update (cached for later runs) ...",
                file=sys.stderr,
                flush=True,
            )
            self.announced = True
        self._enter()
        self.compiled = True

    def on_end(self, ev) -> None:
        self._leave()

    @contextlib.contextmanager
    def build(self):
        """A generalized ufunc's build, compiled or loaded from the cache."""
        self._enter()
        try:
            yield
        finally:
            self._leave()

    def _enter(self) -> None:
        if self.depth == 0:
            self.started, self.compiled = time.perf_counter(), False
        self.depth += 1

    def _leave(self) -> None:
        self.depth -= 1
        if self.depth == 0 and self.compiled:
            self.seconds += max(time.perf_counter() - self.started, 1e-9)


NOTICE = CompileNotice()
event.register("numba:compile", NOTICE)


@atexit.register
def report() -> None:
    """Say on stderr how long this process spent compiling, if it compiled anything."""
    if NOTICE.seconds:
        print(f"nsa: compiled in {NOTICE.seconds:.1f} s", file=sys.stderr, flush=True)
