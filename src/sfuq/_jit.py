"""The compiler of the compiled modules, or the interpreter: one source, two ways to run it.

A compiled module (:mod:`sfuq._kernel`) takes its decorators from here::

    from ._jit import compiler
    nb, intrinsic, types = compiler(__name__)     # nb.njit, nb.carray

Imported normally, ``compiler`` returns numba's, and the module is compiled (and cached) as
always. :func:`interpreted` executes the same source file again, as a second module object
whose ``compiler`` returns :data:`PYTHON`: ``njit`` leaves every function as it is, so the very
statements of the compiled kernel run in the interpreter, without numba (whose import and
start-up take most of a second, far longer than a handful of vehicles take to solve
interpreted). The two give the same numbers where the compiled code does what the Python
source says; see :func:`interpreted` for where they part.
"""

from __future__ import annotations

import functools
import importlib.util
import sys
import threading
from contextlib import contextmanager
from types import ModuleType, SimpleNamespace

_INTERPRETED: set[str] = set()
"""Names of the modules being executed by :func:`interpreted` (their ``compiler`` is PYTHON)."""
_LOCK = threading.Lock()
SUFFIX = "__interpreted"
"""Appended to a module's name for its interpreted twin (``sfuq._kernel__interpreted``)."""


class OverBudget(RuntimeError):
    """More calls of an interpreted module's functions than :func:`budget` allowed."""


_STEPS = threading.local()
"""``left``: the calls of interpreted functions still allowed in this thread (None: any)."""


@contextmanager
def budget(steps: int | None):
    """Allow at most ``steps`` calls of the functions of interpreted modules in this thread
    (None: any number) until the block ends; one more raises :class:`OverBudget`. A call is
    the interpreter's unit of work here (a stage sizing is a few), so a caller can stop a
    computation that would take longer interpreted than loading the compiled code, and run
    that instead: the count never changes a result."""
    outer = getattr(_STEPS, "left", None)
    _STEPS.left = steps
    try:
        yield
    finally:
        _STEPS.left = outer


def _counted(function):
    """``function`` with each call counted against :func:`budget`."""
    @functools.wraps(function)
    def counted(*args, **kwargs):
        left = getattr(_STEPS, "left", None)
        if left is not None:
            if left <= 0:
                raise OverBudget(f"{function.__qualname__}: over the interpreter's budget")
            _STEPS.left = left - 1
        return function(*args, **kwargs)

    return counted


def _njit(*args, **options):
    """``numba.njit`` that compiles nothing: ``@njit``, ``@njit(**options)`` and
    ``njit(**options)(function)`` all give back the function itself, its calls counted
    (:func:`budget`)."""
    if len(args) == 1 and callable(args[0]) and not options:
        return _counted(args[0])
    return _counted


def _intrinsic(function):
    """``numba.extending.intrinsic`` for the one intrinsic of the kernel, a pointer at an
    address: in Python the pointer is the integer address itself."""
    return lambda address: address


def _carray(address, shape):
    """``numba.carray``: a float64 array of ``shape`` over the memory at ``address``, without
    a reference to its owner (the caller keeps that alive, as in the compiled kernel)."""
    import ctypes

    import numpy as np

    size = 1
    for n in shape:
        size *= int(n)
    buffer = (ctypes.c_double * size).from_address(int(address))
    return np.ctypeslib.as_array(buffer).reshape(tuple(int(n) for n in shape))


PYTHON = SimpleNamespace(njit=_njit, carray=_carray)
"""The interpreter's stand-ins for the attributes of numba that the kernel uses."""


def compiler(module_name: str):
    """(numba, ``numba.extending.intrinsic``, ``numba.core.types``) for a module compiled as
    usual (numba types module globals, so it gets the module itself); (:data:`PYTHON`, a
    stand-in for ``intrinsic``, None) for its interpreted twin (:func:`interpreted`), where
    ``types`` is not used at run time."""
    if module_name in _INTERPRETED:
        return PYTHON, _intrinsic, None
    import numba
    from numba.core import types
    from numba.extending import intrinsic

    return numba, intrinsic, types


def interpreted(name: str = "sfuq._kernel") -> ModuleType:
    """The module ``name`` executed from its own source with :data:`PYTHON` for numba.

    A separate module object (``name + SUFFIX`` in ``sys.modules``), made once per process;
    the compiled module, if imported, is untouched. The same statements run on float64 scalars
    of numpy arrays and Python floats instead of machine doubles, so every +, -, *, / and every
    ``math`` function (the C library's in both) gives the same bits, except:

    - where the compiled code fuses a multiply and an add (``fastmath={"contract"}``), which
      rounds once instead of twice: in the kernel only the lower bounds of the stage search
      (which decide with a margin of 1e-10) and the increments of its Taylor step (far below an
      ulp of the objective they are added to), so the outputs came out the same bits in every
      case tested (``tests/test_interpreted.py``), though a CPU could round one differently;
    - where numba returns inf, NaN or a wrapped integer and Python raises (``math.exp``
      overflow, ``math.log(0)``, a division of Python floats by zero, ``int(inf)``):
      :class:`ArithmeticError` or :class:`ValueError`, for the caller to run the compiled
      kernel instead.

    Its functions are the source's, each wrapped to count its calls (:func:`budget`).
    """
    twin = name + SUFFIX
    module = sys.modules.get(twin)
    if module is not None:
        return module
    with _LOCK:
        module = sys.modules.get(twin)
        if module is not None:
            return module
        origin = importlib.util.find_spec(name).origin
        spec = importlib.util.spec_from_file_location(twin, origin)
        module = importlib.util.module_from_spec(spec)
        _INTERPRETED.add(twin)
        sys.modules[twin] = module
        try:
            spec.loader.exec_module(module)
        except BaseException:
            del sys.modules[twin]
            raise
        finally:
            _INTERPRETED.discard(twin)
    return module
