"""The simulated table: parameters, presets, LuGre friction, the numba kernel, analytic FRFs."""

from .jit_cache import configure as _configure_jit_cache

_configure_jit_cache()
