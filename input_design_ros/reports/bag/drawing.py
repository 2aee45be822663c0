"""Drawing helpers shared by the figures: colours, the blue/orange flight line, legends, epoch
and limit lines, grids of axes.  matplotlib is imported when a figure is drawn, not before."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

DPI = 110
BLUE, ORANGE, GREY = "tab:blue", "tab:orange", "0.55"

_BOX = {"boxstyle": "round,pad=0.2", "fc": "white", "ec": "none", "alpha": 0.8}


def _runs(flag: np.ndarray):
    if flag.size == 0:
        return
    edges = np.flatnonzero(np.diff(flag.astype(np.int8))) + 1
    bounds = np.concatenate([[0], edges, [flag.size]])
    for a, b in zip(bounds[:-1], bounds[1:]):
        yield int(a), int(b), bool(flag[a])


def _two_colour(ax, t: np.ndarray, y: np.ndarray, flag: np.ndarray, step: bool = False, lw: float = 1.0) -> None:
    """y over t, each segment from sample i to i+1 blue or orange as flag[i]."""
    for a, b, designed in _runs(flag):
        stop = min(b + 1, t.size)
        ax.plot(t[a:stop], y[a:stop], color=ORANGE if designed else BLUE, lw=lw,
                drawstyle="steps-post" if step else "default")


def _flag_handles(flag: np.ndarray, initial: str, designed: str, lw: float) -> list:
    """Legend entries for the colours that occur."""
    from matplotlib.lines import Line2D

    out = []
    if not np.all(flag):
        out.append(Line2D([], [], color=BLUE, lw=lw, label=initial))
    if np.any(flag):
        out.append(Line2D([], [], color=ORANGE, lw=lw, label=designed))
    return out


def _epoch_lines(ax, times) -> None:
    if len(times):
        ax.vlines(times, 0, 1, transform=ax.get_xaxis_transform(), colors=GREY, lw=0.6, linestyles="--", zorder=0)


def _limit_lines(ax, bounds: tuple, i: int) -> None:
    """The i-th signal's lower and upper bound, where known."""
    for b in bounds:
        if b is not None and math.isfinite(b[i]):
            ax.axhline(b[i], color="tab:red", lw=0.7, ls=":")


def _positive(y: np.ndarray) -> np.ndarray:
    # NaN, not clipping: a log axis shows a gap where the value is not positive.
    y = np.asarray(y, float).copy()
    y[~(y > 0)] = np.nan
    return y


def _steps(t: np.ndarray, u: np.ndarray, dt_ns: int) -> tuple[np.ndarray, np.ndarray]:
    """Samples held over their period, for a steps-post line: each run of consecutive samples
    gets its end point, and a NaN row where the next sample does not follow at once."""
    if not t.size:
        return t, u
    times, rows = [], []
    breaks = np.flatnonzero(np.diff(t) != dt_ns) + 1
    for a, b in zip(np.concatenate([[0], breaks]), np.concatenate([breaks, [t.size]])):
        times += [t[a:b], t[b - 1:b] + dt_ns, t[b - 1:b] + dt_ns]
        rows += [u[a:b], u[b - 1:b], np.full((1, u.shape[1]), np.nan)]
    return np.concatenate(times), np.vstack(rows)


def _figure(size):
    from matplotlib.figure import Figure

    return Figure(figsize=size, layout="constrained")


def _save(fig, path: Path) -> None:
    fig.savefig(path, dpi=DPI)


def _message_figure(path: Path, text: str) -> None:
    fig = _figure((7, 2.2))
    ax = fig.add_subplot()
    ax.axis("off")
    ax.text(0.5, 0.5, text, ha="center", va="center", wrap=True)
    _save(fig, path)


def _label(name: str, unit: str | None) -> str:
    return f"{name} [{unit}]" if unit else name


def _grid(fig, k: int, ncols: int):
    """k axes in a column-major grid sharing x; the bottom one of each column gets tick labels."""
    nrows = math.ceil(k / ncols)
    axes = fig.subplots(nrows, ncols, sharex=True, squeeze=False)
    used = []
    for i in range(nrows * ncols):
        r, c = i % nrows, i // nrows
        ax = axes[r, c]
        if i < k:
            used.append(ax)
            if r == nrows - 1 or i == k - 1:
                ax.tick_params(labelbottom=True)
                ax.set_xlabel("time [s]")
        else:
            ax.set_visible(False)
    return used


def _style(ax) -> None:
    ax.tick_params(labelsize=7)
    ax.grid(alpha=0.25)
