"""The project's one numba shim: ``njit`` compiles when numba is installed, else is a no-op.

The planner's and the physics' kernels (``usdfight/plan/kernels.py``,
``usdfight/physics/kernels.py``) are plain Python over arrays written for numba; without it
they run unchanged, identically but far slower.
"""

from __future__ import annotations

try:
    from numba import njit
except ImportError:  # numba is optional: the same code runs uncompiled
    def njit(*_args, **_kwargs):
        """Stand-in for :func:`numba.njit` that returns the function unchanged."""
        def wrap(function):
            return function
        return wrap

HAVE_NUMBA = njit.__module__.startswith("numba")
"""Whether the kernels are compiled."""

__all__ = ["HAVE_NUMBA", "njit"]
