"""The report's tables as plain data, rendered to the terminal (rich) or to Markdown."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

SUBSET_TITLES = {"all": "Full benchmark", "agent_optimal": "Agent-Optimal games", "human_optimal": "Human-Optimal games"}
DASH = "—"


@dataclass(frozen=True)
class Table:
    """A titled table of strings: the one form both renderers take."""

    title: str
    headers: list[str]
    rows: list[list[str]]
    caption: str = ""


def fmt(value: float | None, ci: list[float] | None = None) -> str:
    """`1.361 [1.292, 1.431]`, `1.361` without a CI, `—` when undefined."""
    if value is None:
        return DASH
    return f"{value:.3f}" if ci is None else f"{value:.3f} [{ci[0]:.3f}, {ci[1]:.3f}]"


def subset_table(summary: dict[str, Any], subset: str, confidence: float) -> Table:
    """Mean, median, IQM, optimality gap (with CIs) and #superhuman of every method on one subset."""
    rows = []
    for name, doc in summary["methods"].items():
        s = doc[subset]
        rows.append(
            [name]
            + [fmt(s[m], s[f"{m}_ci"]) for m in ("mean", "median", "iqm", "optimality_gap")]
            + [f"{s['superhuman']}/{s['n_games']}"]
        )
    ci = f"{confidence:.0%} CI"
    headers = ["Method", f"Mean [{ci}]", f"Median [{ci}]", f"IQM [{ci}]", f"Opt. gap [{ci}]", "#Superhuman"]
    return Table(SUBSET_TITLES[subset], headers, rows, caption="HNS; CIs by stratified bootstrap over runs")


def asymmetry_table(summary: dict[str, Any], confidence: float) -> Table:
    """Per method: the two subset means, Sym-HNS and the asymmetry ratio mu(AO)/mu(HO)."""
    rows = []
    for name, doc in summary["methods"].items():
        sym = fmt(doc["sym_hns"], doc["sym_hns_ci"]) if doc["sym_hns"] is not None else "undefined (a mean ≤ 0)"
        means = [fmt(doc["agent_optimal"]["mean"]), fmt(doc["human_optimal"]["mean"])]
        rows.append([name, *means, sym, fmt(doc["asymmetry"], doc["asymmetry_ci"])])
    ci = f"{confidence:.0%} CI"
    headers = ["Method", "μ(AO)", "μ(HO)", f"Sym-HNS [{ci}]", f"Asymmetry μ(AO)/μ(HO) [{ci}]"]
    return Table("Sym-HNS: harmonic mean of the subset means", headers, rows)


def feature_table(means: dict[str, dict[str, float | None]]) -> Table:
    """Mean HNS of every method on each task-feature group."""
    groups = list(next(iter(means.values()))) if means else []
    rows = [[name] + [fmt(row[g]) for g in groups] for name, row in means.items()]
    return Table("Task features: mean HNS by action-space size and Shooter genre", ["Method"] + groups, rows)


def improvement_table(reference: str, results: dict[str, tuple[float, list[float]]], confidence: float) -> Table:
    """P(reference > other) for each other method."""
    rows = [[other, fmt(p, ci)] for other, (p, ci) in results.items()]
    return Table(f"Probability of improvement of {reference}", ["Versus", f"P({reference} > X) [{confidence:.0%} CI]"], rows)


def to_markdown(tables: list[Table]) -> str:
    """All tables as GitHub-flavoured Markdown."""
    parts = []
    for t in tables:
        lines = [f"### {t.title}", "", "| " + " | ".join(t.headers) + " |", "|" + "---|" * len(t.headers)]
        lines += ["| " + " | ".join(r) + " |" for r in t.rows]
        if t.caption:
            lines += ["", f"_{t.caption}_"]
        parts.append("\n".join(lines))
    return "\n\n".join(parts) + "\n"


def print_rich(tables: list[Table]) -> None:
    """Print all tables to the terminal with rich; a CI goes dimmed on the line under its value."""
    from rich.console import Console
    from rich.table import Table as RichTable
    from rich.text import Text

    def cell(text: str) -> Text:
        value, sep, ci = text.partition(" [")
        return Text(value) + Text(f"\n[{ci}", style="dim") if sep else Text(text)

    console = Console()
    if not console.is_terminal:
        console = Console(width=140)  # piped or captured: no terminal width to respect, keep rows unbroken
    for t in tables:
        table = RichTable(title=t.title, caption=t.caption or None, title_style="bold", header_style="bold cyan")
        for i, header in enumerate(t.headers):
            table.add_column(header.replace(" [", "\n["), justify="left" if i == 0 else "right", no_wrap=i == 0)
        for row in t.rows:
            table.add_row(*(cell(c) for c in row))
        console.print(table)
