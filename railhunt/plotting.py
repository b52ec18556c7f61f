"""Figures: matplotlib on the Agg backend, written atomically."""

from __future__ import annotations

import os
from pathlib import Path


def subplots(*args, **kwargs):
    """``matplotlib.pyplot.subplots`` on the non-interactive Agg backend."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt.subplots(*args, **kwargs)


def save(fig, path: Path, dpi: int = 120) -> None:
    """Write ``fig`` to ``path`` through a temporary file, then close it."""
    import matplotlib.pyplot as plt
    path = Path(path)
    tmp = path.with_name(path.stem + ".tmp" + path.suffix)
    fig.savefig(tmp, dpi=dpi)
    plt.close(fig)
    os.replace(tmp, path)
