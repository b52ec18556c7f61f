"""railhunt: critical hunting speed of a high-speed railway vehicle on curved track.

The public API is imported lazily, so that light modules (``railhunt.sourcehash``)
can be used without loading numba.
"""

from __future__ import annotations

__all__ = ["critical_speed", "scan", "equilibrium", "stability", "Parameters"]


def __getattr__(name):
    if name in ("critical_speed", "scan"):
        from railhunt import critical
        return getattr(critical, name)
    if name in ("equilibrium", "stability"):
        from railhunt import analysis
        return getattr(analysis, name)
    if name == "Parameters":
        from railhunt.params import Parameters
        return Parameters
    raise AttributeError(f"module 'railhunt' has no attribute {name!r}")
