"""Inner-loop controllers: PID, backstepping integral, three-variable (docs/theory.md §3)."""

from ..plant.jit_cache import configure as _configure_jit_cache

_configure_jit_cache()
