"""Calling a compiled kernel directly, on arrays its owner never rebinds.

A numba dispatcher resolves the types of its arguments at every call (about 0.5 µs for a
step kernel's 18 arguments). A caller that passes the very same arrays every time can look up
the compiled entry point once (`compiled_entry`) and call it; `fixed_array` makes the arrays
such a call reads attributes that cannot be rebound, so that the call always steps its owner's
own data.
"""

from __future__ import annotations

from operator import attrgetter

from numba import typeof
from numba.core.typing.typeof import Purpose

__all__ = ["compiled_entry", "fixed_array"]


def compiled_entry(kernel, args: tuple):
    """The compiled entry point of the numba ``kernel`` for the types of ``args``, or None if no call compiled it.

    Calling it with arguments of those very types skips the dispatcher's resolution of the
    types (about 0.5 µs for a step kernel's 18 arguments): for a caller that passes the same
    arrays every time, which it checks by identity (see `fixed_array`). The types are those
    the dispatcher itself would resolve, so the entry point is the one an ordinary call runs.
    """
    try:
        signature = tuple(typeof(a, Purpose.argument) for a in args)
    except ValueError:  # a value numba has no type for: an ordinary call would raise, not run
        return None
    result = kernel.overloads.get(signature)
    return None if result is None else result.entry_point


def fixed_array(name: str, doc: str) -> property:
    """A read-only attribute over ``_<name>``: an array that its owner allocates once and never rebinds.

    Code writes into it (``sim.states[:] = ...``) but cannot assign another array to it, so a
    compiled call bound to it (`compiled_entry`) always steps the owner's own data.
    """
    return property(attrgetter("_" + name), doc=doc)
