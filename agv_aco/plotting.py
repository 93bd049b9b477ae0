"""Matplotlib figures: the map with paths (like the paper's Figure 7) and convergence curves."""

from __future__ import annotations

import os
import warnings
from collections.abc import Mapping, Sequence

import matplotlib

matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from agv_aco.core.grid import Cell, GridMap  # noqa: E402


def draw_map(ax, grid: GridMap, grid_lines: bool = True) -> None:
    """Obstacles black, free cells white, in the paper's frame (origin lower-left, y up)."""
    l = grid.cell_size
    ax.imshow(grid.occupancy, cmap="Greys", vmin=0, vmax=1, origin="upper", interpolation="nearest",
              extent=(0, grid.width * l, 0, grid.height * l))
    if grid_lines and max(grid.shape) <= 64:
        ax.set_xticks(np.arange(0, grid.width * l + 1e-9, l), minor=True)
        ax.set_yticks(np.arange(0, grid.height * l + 1e-9, l), minor=True)
        ax.grid(which="minor", color="0.8", linewidth=0.4)
        ax.tick_params(which="minor", length=0)
    ax.set_aspect("equal")
    ax.set_xlim(0, grid.width * l)
    ax.set_ylim(0, grid.height * l)


def plot_paths(grid: GridMap, paths: Mapping[str, Sequence[Cell]], start: Cell | None = None,
               goal: Cell | None = None, title: str | None = None, ax=None, out: str | os.PathLike | None = None):
    """Draw the map and each labelled path through its cell centres; save to ``out`` if given."""
    own = ax is None
    if own:
        fig, ax = plt.subplots(figsize=(6, 6))
    draw_map(ax, grid)
    styles = ["-", "--", "-.", ":"]
    for n, (label, path) in enumerate(paths.items()):
        if len(path) == 0:
            continue
        xy = grid.centres(list(path))
        ax.plot(xy[:, 0], xy[:, 1], styles[n % len(styles)], linewidth=2, label=label)
    for cell, marker, colour, label in ((start, "o", "tab:green", "start"), (goal, "*", "tab:red", "goal")):
        if cell is not None:
            x, y = grid.centre(cell)
            ax.plot([x], [y], marker, color=colour, markersize=12, label=label)
    if title:
        ax.set_title(title)
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)
    if own:
        fig.tight_layout()
        if out is not None:
            fig.savefig(out, dpi=120)
            plt.close(fig)
        return fig
    return ax.figure


def plot_convergence(series: Mapping[str, np.ndarray], title: str | None = None, optimum: Mapping[str, float] | None = None,
                     ylabel: str = "best-so-far path length", out: str | os.PathLike | None = None):
    """Mean over runs of each (runs, iterations) array with a +-1 std band; optional dashed A* optima."""
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for n, (label, arr) in enumerate(series.items()):
        a = np.asarray(arr, dtype=float)
        a = np.where(np.isfinite(a), a, np.nan)
        it = np.arange(1, a.shape[1] + 1)
        with warnings.catch_warnings():  # iterations before any ant arrived are all-nan columns
            warnings.simplefilter("ignore", RuntimeWarning)
            m, s = np.nanmean(a, axis=0), np.nanstd(a, axis=0)
        colour = f"C{n}"
        ax.plot(it, m, color=colour, linewidth=2, label=f"{label} (mean of {a.shape[0]})")
        ax.fill_between(it, m - s, m + s, color=colour, alpha=0.2, linewidth=0)
    for n, (label, value) in enumerate((optimum or {}).items()):
        ax.axhline(value, color=f"C{n}", linestyle="--", linewidth=1, label=label)
    ax.set_xlabel("iteration")
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    if out is not None:
        fig.savefig(out, dpi=120)
        plt.close(fig)
    return fig


def plot_path_panels(grid: GridMap, panels: Mapping[str, Sequence[Cell]], start: Cell | None = None,
                     goal: Cell | None = None, out: str | os.PathLike | None = None):
    """One map panel per labelled path, side by side (like the paper's Figure 7 (a) and (b))."""
    n = max(1, len(panels))
    fig, axes = plt.subplots(1, n, figsize=(5.2 * n, 5.4), squeeze=False)
    for ax, (label, path) in zip(axes[0], panels.items(), strict=False):
        draw_map(ax, grid)
        if len(path):
            xy = grid.centres(list(path))
            ax.plot(xy[:, 0], xy[:, 1], "-", color="tab:blue", linewidth=2)
        for cell, marker, colour in ((start, "o", "tab:green"), (goal, "*", "tab:red")):
            if cell is not None:
                x, y = grid.centre(cell)
                ax.plot([x], [y], marker, color=colour, markersize=12)
        ax.set_title(label, fontsize=9)
    fig.tight_layout()
    if out is not None:
        fig.savefig(out, dpi=120)
        plt.close(fig)
    return fig


def plot_initial_pheromone(grid: GridMap, tau: np.ndarray, vertices: Sequence[Cell] = (), start: Cell | None = None,
                           goal: Cell | None = None, title: str | None = None, out: str | os.PathLike | None = None):
    """Heat map of each cell's largest outgoing initial pheromone (eq. 6) with the sub-optimal path's polyline."""
    fig, ax = plt.subplots(figsize=(6.4, 5.6))
    l = grid.cell_size
    per_cell = np.where(grid.occupancy.ravel(), np.nan, np.max(tau, axis=1)).reshape(grid.shape)
    im = ax.imshow(per_cell, cmap="viridis", origin="upper", interpolation="nearest",
                   extent=(0, grid.width * l, 0, grid.height * l))
    ax.imshow(np.where(grid.occupancy, 1.0, np.nan), cmap="Greys", vmin=0, vmax=1, origin="upper",
              interpolation="nearest", extent=(0, grid.width * l, 0, grid.height * l))
    if len(vertices):
        xy = grid.centres(list(vertices))
        ax.plot(xy[:, 0], xy[:, 1], "o-", color="tab:red", linewidth=2, markersize=4, label="sub-optimal path")
    for cell, marker, colour in ((start, "o", "tab:green"), (goal, "*", "tab:red")):
        if cell is not None:
            x, y = grid.centre(cell)
            ax.plot([x], [y], marker, color=colour, markersize=12)
    fig.colorbar(im, ax=ax, label="initial pheromone (max over a cell's moves)")
    ax.set_aspect("equal")
    if title:
        ax.set_title(title, fontsize=9)
    if len(vertices):
        ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    if out is not None:
        fig.savefig(out, dpi=120)
        plt.close(fig)
    return fig
