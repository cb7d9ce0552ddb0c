"""The report of a comparison (:class:`~trackmpc.analysis.tune.comparison.SetComparison`): Markdown
tables per indicator, "At a glance" (the README's headline table), where the lateral deviation
is (turns, straights, RTK float), the verdict, the incidents (:func:`comparison_markdown`), and
the files a comparison writes (:func:`write_comparison`).
"""

from __future__ import annotations

import math
from pathlib import Path

from trackmpc.analysis.tune.comparison import PART_INDICATORS, VERDICT_INDICATORS, SetComparison
from trackmpc.io.files import OutputFolder
from trackmpc.sim.metrics import TURN_CURVATURE_PER_M

__all__ = ["COMPARISON_FILES", "comparison_markdown", "write_comparison"]


def _cell(mean: float, lo: float, hi: float, digits: int) -> str:
    if not math.isfinite(mean):
        return "–"
    ci = f" [{lo:.{digits}f}, {hi:.{digits}f}]" if math.isfinite(lo) else ""
    return f"{mean:.{digits}f}{ci}"


def _p(p: float) -> str:
    if not math.isfinite(p):
        return "n/a"
    return f"{p:.0e}" if p < 1e-3 else f"{p:.3f}"


def comparison_markdown(c: SetComparison) -> str:
    """The comparison as Markdown: one table per indicator (entries x controllers, mean and 95 %
    interval; for every other controller the first one's paired difference and p-value), then
    the verdict and the incidents."""
    first = c.labels[0]
    s = c.summary
    lines = [
        f"# {', '.join(f'`{x}`' for x in c.labels)} on set `{c.scenario_set.name}` "
        f"(role {c.scenario_set.role.value})",
        "",
        f"Seeds per entry: {int(s['n'].max()) if not s.empty else 0} (paired: every "
        "controller ran the same noise).  Cells: mean [95 % bootstrap interval]; "
        f"`{first} vs X`: the relative difference of `{first}`'s mean to X's over the "
        "paired seeds (negative: lower, i.e. better) and the two-sided Wilcoxon "
        "signed-rank p-value.  A **win** needs a lower mean and median of the paired "
        f"differences, p < {c.alpha:g} and every run of `{first}` completed.",
        "",
    ]
    for ind in dict.fromkeys(s["indicator"]):
        digits = 4 if ind.startswith("heading") else (3 if ind.startswith("step") else 2)
        others = c.labels[1:]
        head = ["entry", *c.labels, *(f"{first} vs {o}" for o in others)]
        lines += [f"## `{ind}`", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for entry in c.scenario_set.entries:
            cells = [entry.name + ("" if c.followable(entry.name) else " (not followable)")]
            for label in c.labels:
                row = c.summary_row(entry.name, label, ind)
                cells.append(
                    "–"
                    if row is None
                    else _cell(row["mean"], row["ci_low"], row["ci_high"], digits)
                )
            for o in others:
                row = c.summary_row(entry.name, o, ind)
                if row is None or not math.isfinite(row["diff_mean"]):
                    cells.append("–")
                    continue
                # summarise's diff_pct is (X - first) / first over the pairs; shown here is
                # (first - X) / X over the same pairs
                d = float(row["diff_pct"])
                pct = -100.0 * d / (100.0 + d) if math.isfinite(d) and d != -100.0 else math.nan
                mark = " **win**" if c.wins(ind, entry.name, o) else ""
                cells.append(f"{pct:+.0f} % (p {_p(row['p_value'])}){mark}")
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    lines += _glance(c)
    lines += _where(c)
    v = c.verdict()
    lines += [
        "## Verdict",
        "",
        f"Does `{first}` beat every other controller (lower mean, p < {c.alpha:g})?",
        "",
        "| entry | followable | "
        + " | ".join(f"{i}: wins all (best other)" for i in VERDICT_INDICATORS)
        + " |",
        "|---|---|" + "---|" * len(VERDICT_INDICATORS),
    ]
    for record in v.to_dict(orient="records"):
        cells = [record["entry"], "yes" if record["followable"] else "no"]
        for ind in VERDICT_INDICATORS:
            cells.append(
                f"{'yes' if record[f'{ind}_wins_all'] else 'no'} ({record[f'{ind}_best_other']})"
            )
        lines.append("| " + " | ".join(cells) + " |")
    inc = c.incidents()
    lines += [
        "",
        "## Incidents",
        "",
        "| controller | runs | not completed | runs with a limit violation | deadline misses |",
        "|---|---|---|---|---|",
    ]
    for record in inc.to_dict(orient="records"):
        lines.append(
            f"| {record['variant']} | {int(record['runs'])} | "
            f"{int(record['not_completed'])} | {int(record['violating_runs'])} | "
            f"{int(record['deadline_misses'])} |"
        )
    lines += ["", "## Controllers", ""]
    for label, choice in zip(c.labels, c.choices):
        params = f" with `{dict(choice.params)}`" if choice.params else ""
        lines.append(f"- `{label}`: `{choice.name}`{params}")
    return "\n".join(lines) + "\n"


_MARK = {"better": "▼", "worse": "▲", "tie": "="}


def _glance(c: SetComparison) -> list[str]:
    """Means of the verdict indicators, every other controller marked against the first:
    ▼ the first is better, ▲ worse, = no significant difference (:meth:`SetComparison.outcome`);
    the lowest mean of each row in bold, whichever controller has it."""
    first = c.labels[0]
    lines = [
        "## At a glance",
        "",
        f"Means over the seeds, the lowest of each row in bold; ▼ = `{first}` significantly "
        "better than that controller, ▲ = significantly worse, = no significant difference "
        "(the win rule above, both ways).",
        "",
    ]
    for ind, digits, head in (
        ("lateral_cm_mean", 2, "lateral (cm)"),
        ("heading_rad_mean", 4, "heading (rad)"),
    ):
        lines += ["| " + " | ".join([head, *c.labels]) + " |", "|---|" + "---:|" * len(c.labels)]
        for entry in c.scenario_set.entries:
            means = [c.indicator_mean(entry.name, label, ind) for label in c.labels]
            cells = _marked_cells(c, entry.name, ind, means, digits, mark_missing=True)
            lines.append("| " + " | ".join([entry.name, *cells]) + " |")
        lines.append("")
    return lines


def _marked_cells(
    c: SetComparison,
    entry: str,
    indicator: str,
    means: list[float],
    digits: int,
    *,
    mark_missing: bool,
) -> list[str]:
    """One cell per controller: its mean (– when not finite), the row's lowest in bold, every
    other controller's marked against the first by the paired rule on ``indicator`` (a missing
    mean marked too only with ``mark_missing``)."""
    lowest = min((m for m in means if math.isfinite(m)), default=math.nan)
    cells = []
    for label, mean in zip(c.labels, means, strict=True):
        text = f"{mean:.{digits}f}" if math.isfinite(mean) else "–"
        if mean == lowest:
            text = f"**{text}**"
        if label != c.labels[0] and (mark_missing or math.isfinite(mean)):
            text = f"{text} {_MARK[c.outcome(indicator, entry, label)]}"
        cells.append(text)
    return cells


def _where(c: SetComparison) -> list[str]:
    """The lateral deviation's mean in the turns, on the straights and with an RTK-float fix,
    marked as "At a glance" (the paired rule on that part's per-run mean); nothing when the runs
    have no such columns (runs made before they existed)."""
    if not any(col in c.runs.columns for col in PART_INDICATORS.values()):
        return []
    lines = [
        "## Where the lateral deviation is",
        "",
        "Lateral deviation (cm, true), mean over the seeds of each run's mean over the steps in "
        "a turn (the reference's curvature at least "
        f"{TURN_CURVATURE_PER_M:g} 1/m), on the straights (the other steps) and with an "
        f"RTK-float fix; marks and bold as above (– : no such steps).",
        "",
        "| " + " | ".join(["entry", "part", *c.labels]) + " |",
        "|---|---|" + "---:|" * len(c.labels),
    ]
    for entry in c.scenario_set.entries:
        for part, col in PART_INDICATORS.items():
            means = [c.run_mean(entry.name, label, col) for label in c.labels]
            if not any(math.isfinite(m) for m in means):
                continue
            cells = _marked_cells(c, entry.name, col, means, 2, mark_missing=False)
            lines.append("| " + " | ".join([entry.name, part, *cells]) + " |")
    return [*lines, ""]


#: The files of a comparison, by kind.
COMPARISON_FILES = {
    "report": "comparison.md",
    "summary": "summary.csv",
    "verdict": "verdict.csv",
    "runs": "runs.csv",
}


def write_comparison(c: SetComparison, out_dir: str | Path | OutputFolder) -> dict[str, Path]:
    """``comparison.md``, ``summary.csv``, ``verdict.csv`` and ``runs.csv`` (atomic), in an
    output folder whose manifest they join (a file trackmpc did not write is never replaced)."""
    out = out_dir if isinstance(out_dir, OutputFolder) else OutputFolder(out_dir, resume=True)
    out.claim_all(COMPARISON_FILES.values())  # every clash before the first file is written
    texts = {
        "runs": c.runs.to_csv(index=False),
        "summary": c.summary.to_csv(index=False),
        "verdict": c.verdict().to_csv(index=False),
        "report": comparison_markdown(c),
    }
    return {kind: out.write_text(COMPARISON_FILES[kind], texts[kind]) for kind in texts}
