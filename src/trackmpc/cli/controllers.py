"""``trackmpc controllers``: every registered controller (NMPC presets, baselines, plug-ins)."""

from __future__ import annotations

import argparse

from trackmpc.cli.common import get_console

__all__ = ["controller_rows", "register"]


def controller_rows() -> list[dict[str, str]]:
    """``{"name", "kind", "description"}`` of every name :func:`trackmpc.control.registry.resolve`
    knows without a ``module:Class`` string, in look-up order.  A plug-in whose entry point
    fails to load is listed with the reason as its description."""
    from trackmpc.control.registry import controller_names, resolve
    from trackmpc.errors import UnknownControllerError

    rows = []
    for name, kind in controller_names().items():
        try:
            description = resolve(name).description
        except UnknownControllerError as exc:
            description = f"(cannot be loaded: {exc})"
        rows.append({"name": name, "kind": kind, "description": description})
    return rows


def cmd_controllers(args: argparse.Namespace) -> int:
    rows = controller_rows()
    if args.json:
        from trackmpc.io.files import to_json_text

        print(to_json_text({"controllers": rows}))
        return 0
    from rich.table import Table

    table = Table(
        title="registered controllers (any of them, or module:Class, for --variant / "
        "--variants / controller.variant)"
    )
    for col in ("name", "kind", "description"):
        table.add_column(col)
    for row in rows:
        table.add_row(row["name"], row["kind"], row["description"])
    get_console(stderr=False).print(table)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add this module's commands to the ``trackmpc`` parser."""
    c = sub.add_parser(
        "controllers", help="list every registered controller (NMPC presets, baselines, plug-ins)"
    )
    c.add_argument("--json", action="store_true", help="print one JSON object")
    c.set_defaults(func=cmd_controllers)
