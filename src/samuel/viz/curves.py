"""Learning curves: the extracted plan's test success against generation (paper section 3.1).

Drawn with matplotlib's non-interactive Agg backend, so it works on a machine without a
screen. The format follows the file name (PNG, SVG, PDF).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from samuel.spread import sample_sd


def plot_learning_curve(generations: Sequence[int], runs: Sequence[Sequence[float]],
                        out: Path, *, initial: float | None = None, title: str = "",
                        ylabel: str = "success of the extracted plan",
                        paper: tuple[int, float] | None = None) -> Path:
    """Mean and spread (one standard deviation, and min-max) over runs; ``initial`` marked.

    ``runs[i][j]`` is run i's test success at ``generations[j]``, as a fraction.
    ``initial`` is the starting plan tested before any learning, which is not the curve's
    generation-0 point: that is the plan extracted after generation 0's evaluation, its
    strengths already updated once. ``paper`` = (generation, fraction): the paper's figure,
    drawn as a star when the curve reaches that generation.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    g = np.asarray(generations, dtype=float)
    y = np.asarray(runs, dtype=float) * 100.0
    mean, sd = y.mean(axis=0), sample_sd(y, axis=0)
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=110)
    if len(y) > 1:
        ax.fill_between(g, y.min(axis=0), y.max(axis=0), color="tab:blue", alpha=0.12,
                        label="min-max over runs")
        ax.fill_between(g, mean - sd, mean + sd, color="tab:blue", alpha=0.25,
                        label="mean ± 1 sd")
    ax.plot(g, mean, color="tab:blue", marker="o", lw=2,
            label=f"mean of {len(y)} run{'s' if len(y) != 1 else ''}")
    if initial is not None:
        ax.axhline(initial * 100.0, color="tab:red", ls="--", lw=1.2,
                   label=f"starting plan before learning ({initial:.0%})")
    if paper is not None and len(g) and g.max() >= paper[0]:
        ax.plot([paper[0]], [paper[1] * 100.0], marker="*", ms=13, color="black", ls="none",
                clip_on=False,  # at the last generation, the axes' edge: drawn whole
                label=f"the paper: {paper[1]:.0%} at generation {paper[0]}")
    ax.set_xlabel("generation")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))  # no generation 0.5
    ax.set_ylabel(f"{ylabel} (%)")
    ax.set_ylim(0, 100)
    lo = g.min() if len(g) else 0
    ax.set_xlim(lo, max(g.max() if len(g) else 1, lo + 1))  # one generation: a width of 1
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out
