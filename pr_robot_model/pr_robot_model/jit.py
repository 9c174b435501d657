"""
The suite's fast kernels are its plain definitions compiled: :func:`kernel` (issue 12).

Each equation is written once, as a plain Python function of floats: eq. (9)-(10) in
:mod:`pr_robot_model.dynamics` (``derivative``, ``drift_gain``), eq. (13) and (21) in
:mod:`pr_robot_model.feedback`, eq. (4)-(7) in :mod:`pr_robot_planner.sech_trajectory`. The
controller, the simulator and the tests call those functions as they are. A kernel (the
planners' inner loops) is a plain function too, written in terms of them; ``kernel(fn)``
compiles it with numba (nopython, ``nogil``, on-disk cache, no fastmath) and every plain
function of this suite's packages that it calls by a global name, transitively, is compiled
into it (``numba.extending.register_jitable``). So the machine code runs the very functions
the rest of the suite runs; without numba ``kernel(fn)`` is ``fn`` (same results, slower).

numba's disk cache checks only the source file of the compiled function itself: a kernel in
one file that calls a definition in another would load stale machine code after an edit of
the definition. The cache here is also keyed on the contents of every file that the
kernel's callees come from, so such an edit recompiles the kernel.

Kernels use numba's ``error_model='numpy'``: a division by zero gives inf or NaN instead of
raising ZeroDivisionError (the planners test their results for finiteness). Free of those
exception paths, the compiled definitions also run as fast as the hand-merged copies they
replaced (measured: with numba's default model the direct planner's loop, which evaluates
eq. 10 once for the law and once for the model at each RK4 stage, was ~30 % slower).

No ROS import; numba is optional.
"""

from __future__ import annotations

import hashlib
import marshal
import types

try:  # numba is optional: without it kernel(fn) is fn
    import numba
    from numba.core.caching import FunctionCache
    from numba.extending import register_jitable
    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only where numba is missing
    numba = None
    FunctionCache = object
    HAVE_NUMBA = False

#: Callees from modules with this prefix are compiled into a kernel (others must be numba's).
PACKAGE_PREFIX = 'pr_robot_'

_KERNELS: dict = {}     # plain function -> its compiled kernel (one per function)
_JITABLE: set = set()   # plain functions registered with numba for calls from kernels


def callees(fn) -> list:
    """
    Return ``fn`` and the plain functions of this suite it calls by global name, transitively.

    A global that is a compiled kernel counts as its plain function. Names reached only
    through a module attribute (``mod.f``) are not followed: kernels import what they call.
    """
    found: dict = {}
    stack = [getattr(fn, 'py_func', fn)]
    while stack:
        func = stack.pop()
        if func in found:
            continue
        found[func] = None
        codes = [func.__code__]
        while codes:
            code = codes.pop()
            codes.extend(c for c in code.co_consts if isinstance(c, types.CodeType))
            for name in code.co_names:
                obj = func.__globals__.get(name)
                obj = getattr(obj, 'py_func', obj)
                if (isinstance(obj, types.FunctionType)
                        and obj.__module__.startswith(PACKAGE_PREFIX)):
                    stack.append(obj)
    return list(found)


def sources_digest(fn) -> str:
    """Return a SHA-256 over the source files of :func:`callees` of ``fn`` (their code if none)."""
    digest = hashlib.sha256()
    for path, code in sorted({f.__code__.co_filename: f.__code__ for f in callees(fn)}.items()):
        digest.update(path.encode())
        try:
            with open(path, 'rb') as stream:
                digest.update(stream.read())
        except OSError:   # no source file (a zip, a frozen module): the bytecode then
            digest.update(marshal.dumps(code))
    return digest.hexdigest()


class _SourcesCache(FunctionCache):
    """numba's disk cache of one kernel, its index key extended by :func:`sources_digest`."""

    def __init__(self, py_func) -> None:
        super().__init__(py_func)
        self._sources = None

    def _index_key(self, sig, codegen):
        if self._sources is None:   # once per process, at the first load or save
            self._sources = sources_digest(self._py_func)
        return super()._index_key(sig, codegen) + (self._sources,)


def kernel(fn):
    """
    Return ``fn`` compiled by numba, or ``fn`` itself without numba.

    nopython, ``nogil`` (planner threads run kernels in parallel), ``error_model='numpy'``, no
    fastmath, disk-cached (:class:`_SourcesCache`).

    The plain functions of this suite that ``fn`` calls (:func:`callees`) are compiled into it;
    they stay plain functions for every other caller. Call this after ``fn``'s callees are
    defined (at the end of the module). The same ``fn`` always gives the same kernel.
    """
    if not HAVE_NUMBA:  # pragma: no cover - exercised only where numba is missing
        return fn
    compiled = _KERNELS.get(fn)
    if compiled is None:
        for callee in callees(fn)[1:]:
            if callee not in _JITABLE:
                register_jitable(callee)
                _JITABLE.add(callee)
        compiled = numba.njit(nogil=True, error_model='numpy')(fn)
        if hasattr(compiled, 'py_func'):   # not NUMBA_DISABLE_JIT: give it the disk cache
            compiled._cache = _SourcesCache(fn)
        _KERNELS[fn] = compiled
    return compiled
