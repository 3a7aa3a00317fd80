"""The paper's figures: T-plot, per-game bars, aggregate intervals, performance profiles and task features."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Patch
from matplotlib.ticker import MaxNLocator

from jedi.scoring.features import HIGH_ACTIONS, feature_means
from jedi.scoring.profiles import FULL_TAUS, TRUNCATED_TAUS, performance_profile
from jedi.scoring.scores import MethodScores
from jedi.scoring.subsets import SUBSETS, Split

SUBSET_TITLES = {"all": "Full", "agent_optimal": "Agent-Optimal", "human_optimal": "Human-Optimal"}
METRIC_TITLES = {"mean": "Mean", "median": "Median", "iqm": "IQM", "optimality_gap": "Optimality Gap"}
STYLE = {"font.size": 11, "axes.titlesize": 12, "axes.labelsize": 11, "xtick.labelsize": 10, "ytick.labelsize": 10}
# Label positions tried around a T-plot point: (dx, dy) in points, horizontal and vertical alignment.
_POINT_LABEL_OFFSETS = (
    (7, 5, "left", "bottom"), (7, -5, "left", "top"), (-7, 5, "right", "bottom"), (-7, -5, "right", "top"),
    (0, 9, "center", "bottom"), (0, -9, "center", "top"), (10, 0, "left", "center"), (-10, 0, "right", "center"),
)


def sym_hns_isocurve(s: float, x: float | np.ndarray) -> float | np.ndarray:
    """The AO mean y with harmonic mean 2xy/(x+y) = s for HO mean x, y = s·x/(2x − s); NaN where x <= s/2."""
    x = np.asarray(x, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        y = np.where(x > s / 2, s * x / (2 * x - s), np.nan)
    return float(y) if y.ndim == 0 else y


def normalized_game_scores(methods: list[MethodScores], split: Split) -> dict[str, dict[str, float]]:
    """{game: {method: mean HNS / max(best method's mean HNS, 1)}}, AO games then HO games, unscored ones left out."""
    out: dict[str, dict[str, float]] = {}
    for game in (*split.agent_optimal, *split.human_optimal):
        scores = {m.name: m.game_means[game] for m in methods if game in m.game_means}
        if scores:
            top = max(*scores.values(), 1.0)
            out[game] = {name: value / top for name, value in scores.items()}
    return out


def method_colours(methods: list[MethodScores]) -> dict[str, Any]:
    """One colour per method, by method order (tab10, tab20 beyond ten methods)."""
    palette = matplotlib.colormaps["tab10" if len(methods) <= 10 else "tab20"].colors
    return {m.name: palette[i % len(palette)] for i, m in enumerate(methods)}


def _limits(values: list[float], cis: list[list[float] | None]) -> tuple[float, float]:
    """Axis limits covering 0, the values and their CIs, with a margin."""
    ends = [0.0, *values, *(v for ci in cis if ci for v in ci)]
    low, high = min(ends), max(ends)
    margin = 0.08 * (high - low) or 0.1
    return low - margin, high + margin


def _iso_levels(x_high: float, y_high: float) -> list[float]:
    """Round Sym-HNS levels whose curves cross the plotted area (its top-right corner has the largest Sym-HNS)."""
    if x_high <= 0 or y_high <= 0:
        return []
    corner = 2 * x_high * y_high / (x_high + y_high)
    ticks = MaxNLocator(nbins=7, steps=[1, 2.5, 5, 10]).tick_values(0, corner)
    return [float(s) for s in ticks if 0 < s < corner]


def _overlap(box: np.ndarray, boxes: np.ndarray) -> float:
    """Total area (display pixels²) that `box`, (4,) = x0, y0, x1, y1, shares with each of `boxes`, (n, 4)."""
    w = np.minimum(box[2], boxes[:, 2]) - np.maximum(box[0], boxes[:, 0])  # (n,)
    h = np.minimum(box[3], boxes[:, 3]) - np.maximum(box[1], boxes[:, 1])  # (n,)
    return float((np.clip(w, 0, None) * np.clip(h, 0, None)).sum())


def _place_text(ax: Axes, candidates: list[tuple[float, dict[str, Any]]], occupied: np.ndarray) -> np.ndarray:
    """Keep the candidate text, (own cost, `ax.annotate` kwargs), covering least of `occupied` and of the outside; its box."""
    renderer = ax.figure.canvas.get_renderer()
    frame = ax.get_window_extent(renderer).extents  # (4,)
    best: tuple[float, Any, np.ndarray] | None = None
    for own_cost, kwargs in candidates:
        text = ax.annotate(**kwargs)
        box = text.get_window_extent(renderer).expanded(1.1, 1.15).extents  # (4,)
        outside = (box[2] - box[0]) * (box[3] - box[1]) - _overlap(box, frame[None])
        cost = _overlap(box, occupied) + 10 * outside + own_cost
        if best is None or cost < best[0]:
            if best is not None:
                best[1].remove()
            best = (cost, text, box)
        else:
            text.remove()
    assert best is not None, "no candidate position"
    return best[2]


def _point_boxes(ax: Axes, xs: np.ndarray, ys: np.ndarray, half: float) -> np.ndarray:
    """Squares of `half` pixels around data points, (n, 4) in display coordinates."""
    pixels = ax.transData.transform(np.column_stack([xs, ys]))  # (n, 2)
    return np.concatenate([pixels - half, pixels + half], axis=1)


def _error_bar_boxes(ax: Axes, x: float, y: float, x_ci: list[float] | None, y_ci: list[float] | None) -> np.ndarray:
    """Thin boxes along a point's horizontal and vertical error bars, (n_bars, 4) in display coordinates."""
    bars = ([[(x_ci[0], y), (x_ci[1], y)]] if x_ci else []) + ([[(x, y_ci[0]), (x, y_ci[1])]] if y_ci else [])
    if not bars:
        return np.zeros((0, 4))
    ends = ax.transData.transform(np.reshape(bars, (-1, 2))).reshape(-1, 2, 2)  # (n_bars, 2 ends, 2)
    return np.concatenate([ends.min(axis=1) - 2, ends.max(axis=1) + 2], axis=1)


def _iso_curves(ax: Axes, x_high: float, y_high: float) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """Draw the Sym-HNS iso-curves crossing the axes; (level, x, y) of each."""
    curves = []
    for s in _iso_levels(x_high, y_high):
        x_top = s * y_high / (2 * y_high - s)  # where the curve leaves the top of the plot
        x = s / 2 + np.geomspace(x_top - s / 2, x_high - s / 2, 400)  # (400,) dense near the asymptote x = s/2
        y = sym_hns_isocurve(s, x)  # (400,)
        ax.plot(x, y, linestyle="--", color="0.6", linewidth=1, zorder=1)
        curves.append((s, x, y))
    return curves


def _label_curves(ax: Axes, curves: list[tuple[float, np.ndarray, np.ndarray]], occupied: np.ndarray) -> None:
    """Label each iso-curve inline, along its slope, where it hides least of the points, labels and other curves."""
    traces = [_point_boxes(ax, x, y, 1.5) for _, x, y in curves]
    for k, (s, x, y) in enumerate(curves):
        picks = np.linspace(40, len(x) - 40, 24).astype(int)
        pixels = ax.transData.transform(np.column_stack([x, y]))  # (400, 2)
        angles = [float(np.degrees(np.arctan2(*(pixels[i + 1] - pixels[i - 1])[::-1]))) for i in picks]  # in (-90, 0)
        candidates = [
            (0.2 * abs(abs(angle) - 35), dict(  # prefer the curve's knee, where the label reads best
                text=f"Sym-HNS = {s:g}", xy=(x[i], y[i]), ha="center", va="center", rotation=angle, rotation_mode="anchor",
                fontsize=9, color="0.35", bbox=dict(boxstyle="round,pad=0.15", facecolor="white", edgecolor="none", alpha=0.85),
                zorder=2))
            for i, angle in zip(picks, angles, strict=True)
        ]
        others = np.concatenate([occupied, *(t for j, t in enumerate(traces) if j != k)])
        occupied = np.vstack([occupied, _place_text(ax, candidates, others)])


def _t_plot(fig: Figure, methods: list[MethodScores], summary: dict, colours: dict[str, Any]) -> None:
    """Agent-Optimal vs Human-Optimal mean HNS per method, over Sym-HNS iso-curves."""
    ax = fig.subplots()
    rows = [summary["methods"][m.name] for m in methods]
    xs = np.array([r["human_optimal"]["mean"] for r in rows])  # (n_methods,)
    ys = np.array([r["agent_optimal"]["mean"] for r in rows])  # (n_methods,)
    x_cis = [r["human_optimal"]["mean_ci"] for r in rows]
    y_cis = [r["agent_optimal"]["mean_ci"] for r in rows]
    (x_low, x_high), (y_low, y_high) = _limits(list(xs), x_cis), _limits(list(ys), y_cis)
    ax.set_xlim(x_low, x_high)
    ax.set_ylim(y_low, y_high)
    curves = _iso_curves(ax, x_high, y_high)
    occupied = [_point_boxes(ax, xs, ys, 7)]
    for m, x, y, x_ci, y_ci in zip(methods, xs, ys, x_cis, y_cis, strict=True):
        x_err = None if x_ci is None else [[x - x_ci[0]], [x_ci[1] - x]]
        y_err = None if y_ci is None else [[y - y_ci[0]], [y_ci[1] - y]]
        ax.errorbar(x, y, xerr=x_err, yerr=y_err, fmt="o", markersize=8, color=colours[m.name], capsize=3, zorder=3)
        occupied.append(_error_bar_boxes(ax, x, y, x_ci, y_ci))
    ax.axhline(0, color="0.8", linewidth=0.8, zorder=0)
    ax.axvline(0, color="0.8", linewidth=0.8, zorder=0)
    obstacles = np.concatenate(occupied)
    traces = np.concatenate([obstacles, *(_point_boxes(ax, x, y, 1.5) for _, x, y in curves)])
    for m, x, y in zip(methods, xs, ys, strict=True):
        candidates = [
            (rank, dict(text=m.name, xy=(x, y), xytext=(dx, dy), textcoords="offset points", ha=ha, va=va, fontsize=11,
                        fontweight="bold", color=colours[m.name], zorder=4))
            for rank, (dx, dy, ha, va) in enumerate(_POINT_LABEL_OFFSETS)
        ]
        label = _place_text(ax, candidates, traces)
        obstacles, traces = np.vstack([obstacles, label]), np.vstack([traces, label])
    _label_curves(ax, curves, obstacles)
    ax.set_xlabel("Human-Optimal mean HNS")
    ax.set_ylabel("Agent-Optimal mean HNS")
    ax.set_title("T-plot: Agent-Optimal vs Human-Optimal mean HNS")


def _per_game(fig: Figure, methods: list[MethodScores], split: Split, colours: dict[str, Any]) -> None:
    """Grouped bars of per-game HNS normalised by max(method, human), Agent-Optimal games first."""
    ax = fig.subplots()
    table = normalized_game_scores(methods, split)
    names = list(table)
    width = 0.8 / len(methods)
    for i, m in enumerate(methods):
        at = [j for j, game in enumerate(names) if m.name in table[game]]
        values = [table[names[j]][m.name] for j in at]
        ax.bar(np.array(at) + (i - (len(methods) - 1) / 2) * width, values, width, color=colours[m.name], label=m.name)
    n_ao = sum(game in split.agent_optimal for game in names)
    low = min([0.0, *(v for row in table.values() for v in row.values())])
    ax.set_ylim(low - 0.02, 1.16)
    ax.set_xlim(-0.6, len(names) - 0.4)
    for caption, centre in (("Agent-Optimal", (n_ao - 1) / 2), ("Human-Optimal", (n_ao + len(names) - 1) / 2)):
        ax.text(centre, 1.08, caption, ha="center", va="center", fontsize=12, fontweight="bold")
    ax.axvline(n_ao - 0.5, color="k", linewidth=1.2)
    ax.set_xticks(range(len(names)), names, rotation=55, ha="right", rotation_mode="anchor")
    ax.set_ylabel("HNS / max(best method, human)")
    ax.grid(axis="y", alpha=0.3)
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=len(methods), frameon=False)


def _aggregates(fig: Figure, methods: list[MethodScores], summary: dict, colours: dict[str, Any]) -> None:
    """rliable-style interval estimates: rows = subsets, columns = metrics, one bar per method."""
    rows_y = {m.name: len(methods) - 1 - i for i, m in enumerate(methods)}  # first method on top
    for sub, subset in zip(fig.subfigures(len(SUBSETS), 1), SUBSETS, strict=True):
        sub.suptitle(SUBSET_TITLES[subset], fontsize=13, fontweight="bold")
        for col, (ax, metric) in enumerate(zip(sub.subplots(1, len(METRIC_TITLES)), METRIC_TITLES, strict=True)):
            for m in methods:
                row, y = summary["methods"][m.name][subset], rows_y[m.name]
                if row[metric] is None:
                    continue
                if row[f"{metric}_ci"] is None:
                    ax.plot(row[metric], y, "D", markersize=7, color=colours[m.name], markeredgecolor="k")
                    continue
                low, high = row[f"{metric}_ci"]
                ax.barh(y, high - low, left=low, height=0.65, color=colours[m.name], alpha=0.75)
                ax.vlines(row[metric], y - 0.325, y + 0.325, color="k", linewidth=2)
            ax.set_yticks(list(rows_y.values()), list(rows_y) if col == 0 else [])
            ax.set_ylim(-0.6, len(methods) - 0.4)
            ax.set_title(METRIC_TITLES[metric])
            ax.xaxis.set_major_locator(MaxNLocator(nbins=4))
            ax.margins(x=0.08)
            ax.grid(axis="x", alpha=0.3, linestyle="--")
            ax.spines[["top", "right", "left"]].set_visible(False)
            ax.tick_params(axis="y", length=0)
    fig.supxlabel("Human Normalized Score")


def _profiles(fig: Figure, methods: list[MethodScores], colours: dict[str, Any], reps: int, seed: int, confidence: float) -> None:
    """Performance profiles over the full and the truncated tau ranges, with bootstrap bands."""
    axes = fig.subplots(1, 2)
    scored = [m for m in methods if m.has_runs]
    for ax, taus, title in zip(axes, (FULL_TAUS, TRUNCATED_TAUS), ("τ ∈ [0, 8]", "τ ∈ [0, 0.4] (truncated)"), strict=True):
        for m in scored:
            curve, band = performance_profile(m, taus, reps=reps, seed=seed, confidence=confidence)
            ax.plot(taus, curve, color=colours[m.name], linewidth=2, label=m.name)
            if band is not None:
                ax.fill_between(taus, band[:, 0], band[:, 1], color=colours[m.name], alpha=0.2, linewidth=0)
        ax.set_xlim(taus[0], taus[-1])
        ax.set_ylim(top=1.02)
        ax.set_title(title)
        ax.set_xlabel("Human Normalized Score (τ)")
        ax.grid(alpha=0.3)
    axes[0].set_ylim(0, 1.02)
    axes[0].set_ylabel("Fraction of runs with score > τ")
    if not scored:
        for ax in axes:
            ax.text(0.5, 0.5, "no method has run-level scores", ha="center", va="center", transform=ax.transAxes)
        return
    left_out = [m.name for m in methods if not m.has_runs]
    title = f"Left out (per-game means only, no runs): {', '.join(left_out)}" if left_out else None
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=min(len(scored), 8), title=title, frameon=False)


def _task_features(fig: Figure, methods: list[MethodScores], colours: dict[str, Any]) -> None:
    """Mean HNS per method on high vs low action-space games and on Shooter vs other games."""
    table = feature_means(methods)
    n = HIGH_ACTIONS
    actions = ((f"actions >= {n}", f"≥ {n} actions"), (f"actions < {n}", f"< {n} actions"))
    panels = (("Action space", actions), ("Shooter", (("shooter", "Shooter"), ("non-shooter", "Non-shooter"))))
    styles = (dict(alpha=1.0), dict(alpha=0.45, hatch="//"))
    axes = fig.subplots(1, 2, sharey=True)
    for ax, (title, groups) in zip(axes, panels, strict=True):
        for k, ((group, _), style) in enumerate(zip(groups, styles, strict=True)):
            for i, m in enumerate(methods):
                value = table[m.name][group]
                if value is None:
                    continue
                bars = ax.bar(i + (k - 0.5) * 0.38, value, 0.38, color=colours[m.name], edgecolor=colours[m.name], **style)
                ax.bar_label(bars, fmt="%.2f", fontsize=9, rotation=90, padding=3)
        keys = [Patch(facecolor="0.35", edgecolor="0.35", label=g[1], **style) for g, style in zip(groups, styles, strict=True)]
        ax.legend(handles=keys, loc="upper left", frameon=False)
        ax.set_xticks(range(len(methods)), [m.name for m in methods], rotation=30, ha="right", rotation_mode="anchor")
        ax.set_title(title)
        ax.grid(axis="y", alpha=0.3)
    values = [v for row in table.values() for v in row.values() if v is not None]
    axes[0].set_ylim(min([0.0, *values]) * 1.15, max([0.0, *values]) * 1.3 or 1.0)
    axes[0].set_ylabel("Mean HNS over the group's games")


def draw_figures(
    methods: list[MethodScores],
    split: Split,
    summary: dict,
    *,
    reps: int = 2000,
    seed: int = 0,
    confidence: float = 0.95,
) -> dict[str, Figure]:
    """The paper's figures, drawn and not saved, by their file names (`t_plot.png`, ...): Figures on an Agg canvas."""
    colours = method_colours(methods)
    figures: dict[str, tuple[dict[str, Any], Callable[[Figure], None]]] = {
        "t_plot.png": (dict(figsize=(8, 6.5)), lambda fig: _t_plot(fig, methods, summary, colours)),
        "per_game.png": (dict(figsize=(16, 5)), lambda fig: _per_game(fig, methods, split, colours)),
        "aggregates.png": (
            dict(figsize=(15, 3 * (1.1 + 0.32 * len(methods))), layout="constrained"),
            lambda fig: _aggregates(fig, methods, summary, colours),
        ),
        "profiles.png": (
            dict(figsize=(13, 5.5), layout="constrained"),
            lambda fig: _profiles(fig, methods, colours, reps, seed, confidence),
        ),
        "task_features.png": (dict(figsize=(13, 5), layout="constrained"), lambda fig: _task_features(fig, methods, colours)),
    }
    drawn = {}
    with matplotlib.rc_context(STYLE):
        for name, (options, draw) in figures.items():
            fig = Figure(**options)  # no pyplot: headless, and the user's backend is left alone
            FigureCanvasAgg(fig)
            draw(fig)
            drawn[name] = fig
    return drawn


def write_plots(
    methods: list[MethodScores],
    split: Split,
    summary: dict,
    out_dir: Path,
    *,
    reps: int = 2000,
    seed: int = 0,
    confidence: float = 0.95,
) -> list[Path]:
    """Write the paper's figures (`draw_figures`) as PNGs into out_dir (created if needed); returns the paths written."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    with matplotlib.rc_context(STYLE):
        for name, fig in draw_figures(methods, split, summary, reps=reps, seed=seed, confidence=confidence).items():
            fig.savefig(out_dir / name, dpi=150, bbox_inches="tight")
            paths.append(out_dir / name)
    return paths
