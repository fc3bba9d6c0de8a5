"""The names of the plan folder's PNG plots and of the background plot writer's files.

A module of names only (no numpy, no matplotlib), so that writing plan.json and checking a
folder need not import the plotting library.
"""

from __future__ import annotations

#: The plan plots (planner/output/plots.py), in the order they are written.
PLOT_FILES = ("tip_trace_top.png", "tip_trace_3d.png", "backbone_stopmotion.png",
              "tendon_lengths.png", "clearance.png")
#: The figures in the paper's style (planner/output/paper_figures.py).
PAPER_FILES = ("paper_fig8.png", "paper_fig5.png")
#: Every PNG of a plan folder.
PNG_FILES = PLOT_FILES + PAPER_FILES
#: Written by the background plot writer when every PNG is on disk (and report.html rewritten
#: with them): JSON with the files and the writer's timings (s).
PLOTS_DONE = "plots.done"
#: Written by the background plot writer instead of :data:`PLOTS_DONE` when it fails: what went wrong.
PLOTS_ERROR = "plots.error"
#: Hidden files of a running background writer (its input, its stderr); removed when it ends.
WRITER_PREFIX = ".plots-"
