"""The paper's Figures 4 to 11, computed, plotted and set beside the paper's claims
(``python -m railhunt.figures``; the options are in :mod:`railhunt.figures.command`).

One module per job: ``cases`` (the figures, their grids, computing every point),
``claims`` (the paper's claims decided from the points), ``tables`` (figN.csv),
``plots`` (figN.png), ``report`` (report.md and its record), ``nonlinear`` (the page
for the nonlinear critical speed: its cases' bifurcation diagrams, table and plots),
``models`` (the page beyond the paper: the creep laws, friction and profiles of
railhunt's options) and ``command`` (the command line).
"""

from railhunt.figures.cases import ALL, FIGURES
from railhunt.figures.command import main

__all__ = ["ALL", "FIGURES", "main"]
