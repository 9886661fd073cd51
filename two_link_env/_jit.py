"""Optional Numba compilation of the scalar physics, written once.

The physics is plain Python on scalars (``np.sin``/``np.cos`` and arithmetic), so the same source
runs three ways: broadcast over NumPy arrays (the public batch functions in
:mod:`two_link_env.dynamics`), compiled by Numba on scalars inside the batched step kernel, or
interpreted when Numba is missing or disabled (``NUMBA_DISABLE_JIT=1``, Numba's own switch).

:func:`jit_family` compiles a group of such functions so that calls between them resolve to the
compiled versions, while the module-level Python functions stay untouched for NumPy use.
"""

from __future__ import annotations

import types
from collections.abc import Callable
from typing import Any

try:  # pragma: no cover - depends on the installation, not on a branch
    import numba as _numba
except ImportError:  # pragma: no cover
    _numba = None

HAVE_NUMBA = _numba is not None


def jit_family(*funcs: Callable[..., Any]) -> types.SimpleNamespace:
    """Compile ``funcs`` (callees before callers) so that they call each other compiled.

    Each function is rebuilt over a copy of its module's globals in which the earlier functions of
    the family are replaced by their compiled versions, then passed to ``numba.njit(cache=True)``.
    Without Numba the functions are returned as they are.

    Returns:
        A namespace with one attribute per function name.
    """
    out = types.SimpleNamespace()
    if _numba is None:  # pragma: no cover
        for f in funcs:
            setattr(out, f.__name__, f)
        return out
    compiled: dict[str, Any] = {}
    for f in funcs:
        namespace = dict(f.__globals__)
        namespace.update(compiled)
        clone = types.FunctionType(f.__code__, namespace, f.__name__, f.__defaults__, f.__closure__)
        clone.__module__ = f.__module__
        clone.__qualname__ = f.__qualname__
        clone.__doc__ = f.__doc__
        compiled[f.__name__] = _numba.njit(cache=True, error_model="numpy")(clone)
        setattr(out, f.__name__, compiled[f.__name__])
    return out
