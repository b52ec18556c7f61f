"""railhunt: critical hunting speed of a high-speed railway vehicle on curved track.

The public API is imported lazily, so that light modules (``railhunt.sourcehash``)
can be used without loading numba.
"""

from __future__ import annotations

__all__ = ["critical_speed", "Parameters"]


def __getattr__(name):
    if name == "critical_speed":
        from railhunt.critical import critical_speed
        return critical_speed
    if name == "Parameters":
        from railhunt.params import Parameters
        return Parameters
    raise AttributeError(f"module 'railhunt' has no attribute {name!r}")
