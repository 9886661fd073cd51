"""Optional Numba compilation of the scalar physics, written once.

The physics is plain Python on scalars (arithmetic, and ``sincos`` from
:mod:`two_link_env.trig`), so the same source runs three ways: broadcast over NumPy arrays (the
public batch functions in :mod:`two_link_env.dynamics`, libm's sin/cos), compiled by Numba on
scalars inside the batched step kernel (with the polynomial sin/cos swapped in), or interpreted
when Numba is missing or disabled (``NUMBA_DISABLE_JIT=1``, Numba's own switch; the same swap).

:func:`jit_family` compiles a group of such functions so that calls between them resolve to the
compiled versions, while the module-level Python functions stay untouched for NumPy use.
"""

from __future__ import annotations

import hashlib
import types
from collections.abc import Callable, Iterable, Mapping
from typing import Any

try:  # pragma: no cover - depends on the installation, not on a branch
    import numba as _numba
except ImportError:  # pragma: no cover
    _numba = None

HAVE_NUMBA = _numba is not None


def _hash_code(h: Any, code: types.CodeType, globals_: dict[str, Any]) -> None:
    h.update(code.co_code)
    h.update(repr(code.co_names).encode())
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            _hash_code(h, const, globals_)
        else:
            h.update(repr(const).encode())
    for name in code.co_names:  # numeric globals (and tuples of them) are frozen into the code
        value = globals_.get(name)
        if isinstance(value, (bool, int, float)) or (
            isinstance(value, tuple) and all(isinstance(v, (bool, int, float)) for v in value)
        ):
            h.update(f"{name}={value!r}".encode())


def family_digest(funcs: Iterable[Callable[..., Any]]) -> str:
    """A short hash of the code (and numeric globals) of ``funcs``.

    Numba's on-disk cache is keyed by the file of each function only, so a compiled caller would
    keep an edited callee from another module. The digest goes into every compiled function's
    cache name: any change in the family compiles it anew.
    """
    h = hashlib.sha1()
    for f in funcs:
        _hash_code(h, f.__code__, f.__globals__)
    return h.hexdigest()[:12]


def compile_over(
    func: Callable[..., Any], compiled: dict[str, Any], digest: str, **options: Any
) -> Any:
    """``numba.njit(cache=True, **options)`` of ``func`` rebuilt to call the ``compiled`` functions.

    The clone runs over a copy of ``func``'s module globals updated with ``compiled``; ``digest``
    (see :func:`family_digest`) goes into its cache name. Without Numba, the clone itself (same
    name resolution, interpreted).
    """
    namespace = dict(func.__globals__)
    namespace.update(compiled)
    clone = types.FunctionType(
        func.__code__, namespace, func.__name__, func.__defaults__, func.__closure__
    )
    clone.__module__ = func.__module__
    clone.__qualname__ = f"{func.__qualname__}_{digest}"  # the cache file's name
    clone.__doc__ = func.__doc__
    if _numba is None:  # pragma: no cover
        return clone
    return _numba.njit(cache=True, error_model="numpy", **options)(clone)


def jit_family(
    *funcs: Callable[..., Any],
    over: Mapping[str, Any] | None = None,
    replace: Mapping[str, Callable[..., Any]] | None = None,
    inline: bool = False,
    **options: Any,
) -> types.SimpleNamespace:
    """Compile ``funcs`` (callees before callers) so that they call each other compiled.

    Each function is rebuilt over a copy of its module's globals in which the earlier functions of
    the family (and those of ``over``) are replaced by their compiled versions, then passed to
    ``numba.njit(cache=True)``. Without Numba the rebuilt functions are returned uncompiled, so
    that ``replace`` holds there too.

    Args:
        funcs: The functions, callees first.
        over: Compiled functions (an earlier family's ``vars``) that ``funcs`` may call.
        replace: ``{name: function}``: compile ``function`` under the name of the family member
            ``name`` (same signature), e.g. a vectorizable ``sincos`` for libm's.
        inline: Compile with Numba's ``inline="always"``, so that callers get the bodies inlined
            (what lets a compiled loop over arms run as SIMD).
        options: Further ``numba.njit`` options for every member (``parallel=True``).

    Returns:
        A namespace with one attribute per function name.
    """
    replace = replace or {}
    unknown = set(replace) - {f.__name__ for f in funcs}
    if unknown:
        raise ValueError(f"replace names no function of the family: {sorted(unknown)}")
    members = [(f.__name__, replace.get(f.__name__, f)) for f in funcs]
    out = types.SimpleNamespace()
    compiled: dict[str, Any] = dict(over or {})
    callees = [d.py_func for d in compiled.values() if hasattr(d, "py_func")]
    digest = family_digest([*(f for _, f in members), *callees])
    if inline:
        options["inline"] = "always"
    for name, f in members:
        compiled[name] = compile_over(f, compiled, digest, **options)
        setattr(out, name, compiled[name])
    return out
