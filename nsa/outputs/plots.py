"""Figures rendered from a sweep's result files (matplotlib, no display needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402


def plane_trajectories(
    ax,
    trajectory: np.ndarray,
    target: np.ndarray,
    converged: np.ndarray,
    diverged: np.ndarray,
    null_line: tuple[np.ndarray, np.ndarray] | None,
    title: str,
    arrows: np.ndarray | None = None,
) -> None:
    """Paths in the plane of the first two state components, in the style of the seed's
    Figs. 1 and 2: starts as circles, terminal states as squares, the null-space line. A
    diverged run's path ends where it failed, marked apart: it reached no terminal state.
    `arrows` (A, 2, 2), tail and head in the plane (e.g. a current), are drawn behind."""
    if arrows is not None and len(arrows):
        tail, d = arrows[:, 0], arrows[:, 1] - arrows[:, 0]
        ax.quiver(
            tail[:, 0],
            tail[:, 1],
            d[:, 0],
            d[:, 1],
            angles="xy",
            scale_units="xy",
            scale=1.0,
            color="tab:cyan",
            alpha=0.5,
            width=0.004,
            zorder=0,
        )
    # one collection of every path: a line artist per run cost a millisecond each to draw
    paths = [path[np.isfinite(path[:, 0])] for path in trajectory]
    ax.add_collection(LineCollection(paths, colors="0.55", linewidths=0.5, alpha=0.7))
    start = trajectory[:, 0]
    end = np.array(
        [p[np.isfinite(p[:, 0])][-1] if np.isfinite(p[:, 0]).any() else p[0] for p in trajectory]
    )
    stalled = ~converged & ~diverged
    ax.plot(start[:, 0], start[:, 1], "o", mfc="none", mec="tab:red", ms=4, label="start")
    ax.plot(
        end[stalled, 0],
        end[stalled, 1],
        "s",
        color="tab:red",
        ms=4,
        label="terminal, not converged",
    )
    ax.plot(
        end[converged, 0],
        end[converged, 1],
        "s",
        color="tab:green",
        ms=4,
        label="terminal, converged",
    )
    if diverged.any():
        ax.plot(
            end[diverged, 0],
            end[diverged, 1],
            "^",
            color="k",
            ms=5,
            label=f"diverged here ({diverged.sum()})",
        )
    if null_line is not None:
        point, direction = null_line
        span = np.abs(trajectory[..., :2][np.isfinite(trajectory[..., 0])]).max() * 1.2
        s = np.array([-span, span])
        ax.plot(
            point[0] + s * direction[0],
            point[1] + s * direction[1],
            color="tab:blue",
            lw=1.5,
            label="null space of J+ at the target",
        )
        ax.set_xlim(-span / 1.1, span / 1.1)
        ax.set_ylim(-span / 1.1, span / 1.1)
    ax.plot(target[0], target[1], "*", color="k", ms=10, label="target")
    ax.set_aspect("equal")
    ax.set_title(title)
    ax.grid(alpha=0.3)


def panels_figure(
    path: Path, draw, panels: list[dict], xlabel: str, ylabel: str, title: str | None = None
) -> None:
    """One square panel per entry of `panels`, each drawn by `draw(ax, **entry)`."""
    fig, axes = plt.subplots(
        1, len(panels), figsize=(5.5 * len(panels), 5.5), dpi=110, squeeze=False
    )
    for ax, panel in zip(axes[0], panels):
        draw(ax, **panel)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        # Below the axes: a legend inside would hide states at the grid's corners.
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=3, fontsize=7)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def convergence_map(
    ax,
    initial: np.ndarray,
    time: np.ndarray,
    converged: np.ndarray,
    diverged: np.ndarray,
    vmax: float,
    title: str,
) -> None:
    """Initial states (N, 2) coloured by time to converge; the others marked apart, so that
    "not converged" never reads as "slow"."""
    s = max(8.0, 6000.0 / len(initial))
    trapped = ~converged & ~diverged
    sc = ax.scatter(
        initial[converged, 0],
        initial[converged, 1],
        c=time[converged],
        cmap="viridis",
        vmin=0.0,
        vmax=vmax,
        marker="s",
        s=s,
    )
    ax.scatter(
        initial[trapped, 0],
        initial[trapped, 1],
        marker="x",
        color="tab:red",
        s=s * 0.6,
        label=f"not converged ({trapped.sum()})",
    )
    ax.scatter(
        initial[diverged, 0],
        initial[diverged, 1],
        marker="^",
        color="k",
        s=s * 0.6,
        label=f"diverged ({diverged.sum()})",
    )
    ax.figure.colorbar(sc, ax=ax, shrink=0.8, label="time to converge [s]")
    ax.set_title(title)


def state_histories(
    path: Path,
    times: np.ndarray,
    thick: np.ndarray,
    thin: np.ndarray,
    labels: list[str],
    target: np.ndarray,
    title: str,
    legend: tuple[str, str],
    angular: list[bool] | None = None,
) -> None:
    """Every state component (T, n) over time from one start, as the seed's Figs. 4 and 5:
    one controller in thick coloured lines, another in thin black lines, the target
    dotted. Where the state mixes lengths and angles, the angles (degrees, which dwarf
    metres) go on a right-hand axis of their own."""
    fig, ax = plt.subplots(figsize=(9, 5.5), dpi=110)
    angular = [False] * len(labels) if angular is None else list(angular)
    right = ax.twinx() if any(angular) and not all(angular) else None
    colours = plt.get_cmap("tab10")(np.arange(thick.shape[1]) % 10)
    for i, label in enumerate(labels):
        on = right if right is not None and angular[i] else ax
        on.plot(times, thick[:, i], color=colours[i], lw=3.0, alpha=0.8)
        on.plot(times, thin[:, i], color="k", lw=0.9)
        on.axhline(target[i], color=colours[i], lw=0.6, ls=":")
        ax.plot([], [], color=colours[i], lw=3.0, label=label)  # one legend for both axes
    ax.plot([], [], color="grey", lw=3.0, label=f"{legend[0]} (thick)")
    ax.plot([], [], color="k", lw=0.9, label=f"{legend[1]} (thin)")
    ax.set_xlabel("time [s]")
    if right is not None:
        ax.set_ylabel(", ".join(lb for lb, a in zip(labels, angular) if not a))
        right.set_ylabel(", ".join(lb for lb, a in zip(labels, angular) if a))
    else:
        ax.set_ylabel("state (angles in deg)")
    ax.set_title(title, fontsize=9)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=5, fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def convergence_against(path: Path, name: str, lines: dict[str, tuple], title: str) -> None:
    """Convergence rate [%] against a swept value, one line per controller (lines: label ->
    (values, rates, counts, median Delta or None), see nsa.outputs.groups)."""
    fig, ax = plt.subplots(figsize=(6.0, 4.2), dpi=110)
    for label, (values, rates, *_) in lines.items():
        ax.plot(values, 100 * np.asarray(rates), marker="o", label=label)
    ax.set_xlabel(name)
    ax.set_ylabel("converged [%]")
    ax.set_ylim(-3, 103)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def convergence_grid(path: Path, names: list[str], lines: dict[str, tuple], title: str) -> None:
    """Convergence rate [%] per pair of values of two swept axes, one panel per controller
    (lines: label -> (values of the first, of the second, rates, counts), see
    nsa.outputs.groups.convergence_by_pair), each cell written out as well as coloured."""
    n = len(lines)
    fig, axes = plt.subplots(1, n, figsize=(1.0 + 3.6 * n, 3.8), dpi=110, squeeze=False)
    for ax, (label, (v1, v2, rates, _)) in zip(axes[0], lines.items()):
        im = ax.imshow(100 * rates, origin="lower", vmin=0.0, vmax=100.0, cmap="viridis",
                       aspect="auto")  # fmt: skip
        for (i, j), r in np.ndenumerate(rates):
            ax.text(j, i, f"{100 * r:.0f}", ha="center", va="center", fontsize=7,
                    color="w" if r < 0.6 else "k")  # fmt: skip
        ax.set_xticks(range(len(v2)), [f"{v:g}" for v in v2], fontsize=7)
        ax.set_yticks(range(len(v1)), [f"{v:g}" for v in v1], fontsize=7)
        ax.set_xlabel(names[1])
        ax.set_ylabel(names[0])
        ax.set_title(label, fontsize=9)
    fig.colorbar(im, ax=axes[0].tolist(), shrink=0.85, label="converged [%]")
    fig.suptitle(title, fontsize=10)
    fig.savefig(path)
    plt.close(fig)


def error_histograms(
    path: Path, errors: dict[str, np.ndarray], tolerance: float, unit: str, title: str
) -> None:
    """One histogram per controller of an error measure where its runs were judged (a
    landing's touchdown), on common bins, with the tolerance marked: how far from the
    target each lands, not only whether it is within."""
    finite = np.concatenate([e[np.isfinite(e)] for e in errors.values()] + [[tolerance]])
    bins = np.linspace(0.0, max(float(finite.max()), tolerance) * 1.02, 37)
    fig, axes = plt.subplots(len(errors), 1, figsize=(6.4, 1.5 + 1.3 * len(errors)),
                             sharex=True, dpi=110, squeeze=False)  # fmt: skip
    for ax, (label, e) in zip(axes[:, 0], errors.items()):
        e = e[np.isfinite(e)]
        ax.hist(e, bins=bins, color="tab:blue", alpha=0.8)
        ax.axvline(tolerance, color="tab:red", lw=1.2)
        within = 100 * np.mean(e < tolerance) if e.size else 0.0
        ax.set_ylabel("runs")
        ax.set_title(f"{label}: {within:.1f}% within {tolerance:g} {unit}", fontsize=9)
    axes[-1, 0].set_xlabel(f"error where scored [{unit}] (red: the tolerance)")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
