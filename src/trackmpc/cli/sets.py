"""``trackmpc sets``: the scenario sets (:mod:`trackmpc.analysis.tune.sets`), or the entries of one;
``trackmpc tune --list-sets`` prints the same table.
"""

from __future__ import annotations

import argparse
from typing import Any

from trackmpc.cli.common import get_console

__all__ = ["register"]


def _sets_table(title: str = "scenario sets") -> Any:
    from rich.table import Table

    from trackmpc.analysis.tune import builtin_sets, load_set

    table = Table(title=title)
    for col in ("set", "role", "entries", "seeds", "description"):
        table.add_column(col)
    for name, desc in builtin_sets().items():
        s = load_set(name)
        seeds = sorted({s.seeds_of(e).count for e in s.entries})
        table.add_row(name, s.role.value, str(len(s.entries)), "/".join(map(str, seeds)), desc)
    return table


def _entries_table(name: str) -> Any:
    from rich import box
    from rich.table import Table

    from trackmpc.analysis.tune import load_set

    s = load_set(name)
    counts = sorted({s.seeds_of(e).count for e in s.entries})
    table = Table(
        title=f"set {s.name}: role {s.role.value}, "
        f"{'/'.join(map(str, counts))} seeds per entry, digest {s.digest}",
        box=box.SIMPLE_HEAD,
        pad_edge=False,
        padding=(0, 1),
    )
    weighted = any(e.weight != 1.0 for e in s.entries)
    for col in ("entry", "scenario", "shape", "kg", "soil") + (("weight",) if weighted else ()):
        table.add_column(
            col, justify="right" if col in ("kg", "weight") else "left", overflow="fold"
        )
    for e in s.entries:
        info = e.info()
        soil = info.soil if info.plant == "dynamic" else f"({info.plant} plant)"
        table.add_row(
            e.name,
            e.scenario,
            info.shape,
            f"{info.payload_kg:g}",
            soil,
            *([f"{e.weight:g}"] if weighted else []),
        )
    return table


def cmd_sets(args: argparse.Namespace) -> int:
    console = get_console(stderr=False)
    console.print(_entries_table(args.name) if args.name else _sets_table())
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add this module's commands to the ``trackmpc`` parser."""
    c = sub.add_parser("sets", help="list the scenario sets, or the entries of one")
    c.add_argument("name", metavar="SET", nargs="?", help="a set's name or YAML path")
    c.set_defaults(func=cmd_sets)
