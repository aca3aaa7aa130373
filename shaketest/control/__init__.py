"""Inner-loop controllers: PID, backstepping integral (ERRATA B), three-variable control."""

from ..plant.jit_cache import configure as _configure_jit_cache

_configure_jit_cache()
