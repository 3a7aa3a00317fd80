"""The learning-curve figures: evaluation return against env steps and against wall-clock hours, one panel per game,
one line per method (mean over seeds) with its bootstrap interval shaded."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from jedi.scoring.curves import Axis, Curve, group_curves, mean_curve
from jedi.scoring.plots import STYLE

FIGURES: dict[str, tuple[Axis, float, str]] = {  # file: (x, scale of x, x label)
    "learning_curves_env_steps.png": ("env_steps", 1.0, "env steps"),
    "learning_curves_wall_clock.png": ("train_s", 1 / 3600, "wall-clock hours"),
}


def draw_curve_figures(curves: list[Curve], *, reps: int = 2000, seed: int = 0,
                       confidence: float = 0.95) -> dict[str, Figure]:
    """Both learning-curve figures, drawn and not saved, by their file names: Figures on an Agg canvas."""
    by_game = group_curves(curves)
    methods = list(dict.fromkeys(c.method for c in curves))
    palette = matplotlib.colormaps["tab10" if len(methods) <= 10 else "tab20"].colors
    colours = {m: palette[i % len(palette)] for i, m in enumerate(methods)}
    cols = min(4, len(by_game))
    rows = math.ceil(len(by_game) / cols)
    drawn = {}
    with matplotlib.rc_context(STYLE):
        for name, (axis, scale, label) in FIGURES.items():
            fig = Figure(figsize=(4 * cols, 3 * rows), layout="constrained")  # no pyplot: headless
            FigureCanvasAgg(fig)
            for k, (game, per_method) in enumerate(by_game.items()):
                ax = fig.add_subplot(rows, cols, k + 1)
                for method, seeds in per_method.items():
                    x, mean, low, high = mean_curve(seeds, axis, reps=reps, seed=seed, confidence=confidence)
                    ax.plot(x * scale, mean, color=colours[method], label=f"{method} ({len(seeds)} seeds)")
                    if len(seeds) > 1:
                        ax.fill_between(x * scale, low, high, color=colours[method], alpha=0.2, linewidth=0)
                ax.set_title(game)
                ax.set_xlabel(label)
                ax.set_ylabel("evaluation return")
                ax.legend(fontsize=8)
            fig.suptitle(f"mean over seeds, {confidence:.0%} bootstrap interval shaded")
            drawn[name] = fig
    return drawn


def write_curve_plots(curves: list[Curve], out_dir: Path, *, reps: int = 2000, seed: int = 0,
                      confidence: float = 0.95) -> list[Path]:
    """Write both learning-curve figures (`draw_curve_figures`) into out_dir; returns the paths written."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    with matplotlib.rc_context(STYLE):
        for name, fig in draw_curve_figures(curves, reps=reps, seed=seed, confidence=confidence).items():
            fig.savefig(out_dir / name, dpi=120)
            paths.append(out_dir / name)
    return paths
