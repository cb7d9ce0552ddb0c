"""``trackmpc campaigns | campaign | campaign-report``."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from trackmpc.cli.common import (
    CliError,
    get_console,
    positive_int,
    print_table,
    progress,
    require_extra,
)

__all__ = ["register"]

#: The library's option names in campaign errors -> the command line's.
_CLI_WORDS = {
    "resume=True": "--resume",
    "overwrite=True": "--overwrite",
    "workers = ": "--workers ",
    "scheduler is only used by backend='dask'": "--scheduler is only used with --backend dask",
}


def cli_wording(message: str) -> str:
    """A campaign error as a command-line user reads it (``--resume``, not ``resume=True``)."""
    for library, cli in _CLI_WORDS.items():
        message = message.replace(library, cli)
    return re.sub(r"\bbackend '(\w+)'", r"--backend \1", message)


def cmd_campaigns(args: argparse.Namespace) -> int:
    from trackmpc.analysis.campaign import builtin_campaigns, load_campaign

    rows = []
    for name, description in builtin_campaigns().items():
        spec = load_campaign(name)
        rows.append([name, str(spec.n_runs), description])
    print_table(
        get_console(stderr=False),
        "built-in campaigns",
        ("name", "runs", "description"),
        rows,
        text_columns=(2,),
    )
    return 0


def cmd_campaign(args: argparse.Namespace) -> int:
    from trackmpc.analysis.campaign import load_campaign, run_campaign
    from trackmpc.errors import CampaignError

    if args.backend == "dask":
        require_extra("dask", ("distributed",), "trackmpc campaign --backend dask")
    try:
        spec = load_campaign(args.spec)
        with progress(not args.quiet, "campaign") as update:
            df = run_campaign(
                spec,
                args.out,
                backend=args.backend,
                workers=args.workers,
                scheduler=args.scheduler,
                resume=args.resume,
                overwrite=args.overwrite,
                progress=lambda done, total: update(spec.name, done / max(total, 1)),
            )
    except CampaignError as exc:
        raise CliError(cli_wording(str(exc))) from None
    failed = int((df["status"] != "ok").sum()) if "status" in df else 0
    get_console(stderr=False).print(
        f"{len(df)} runs ({failed} failed) written to "
        f"{Path(args.out) / 'results.parquet'}; statistics: "
        f"trackmpc campaign-report {args.out}",
        soft_wrap=True,
    )
    return 0


def cmd_campaign_report(args: argparse.Namespace) -> int:
    from trackmpc.analysis.campaign import campaign_report
    from trackmpc.errors import CampaignError
    from trackmpc.plots.campaign import campaign_distribution_png

    try:
        path = campaign_report(args.dir, figure=campaign_distribution_png)
    except CampaignError as exc:
        raise CliError(cli_wording(str(exc))) from None
    get_console(stderr=False).print(f"report written to {path}", soft_wrap=True)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add this module's commands to the ``trackmpc`` parser."""
    c = sub.add_parser(
        "campaigns",
        help="list the built-in campaigns",
        description="List the built-in campaigns (use a name as SPEC of trackmpc campaign).",
    )
    c.set_defaults(func=cmd_campaigns)
    c = sub.add_parser("campaign", help="run a Monte-Carlo campaign")
    c.add_argument(
        "spec", metavar="SPEC", help="built-in campaign name (trackmpc campaigns) or YAML path"
    )
    c.add_argument(
        "--backend",
        choices=("local", "dask"),
        default="local",
        help="local worker processes (default) or a Dask cluster",
    )
    c.add_argument(
        "--scheduler",
        metavar="ADDR",
        help="Dask scheduler address, e.g. tcp://host:8786 (default with --backend "
        "dask: a local cluster of --workers processes)",
    )
    c.add_argument(
        "--workers",
        type=positive_int,
        default=1,
        help="worker processes (default: 1, in this process)",
    )
    mode = c.add_mutually_exclusive_group()
    mode.add_argument(
        "--resume",
        action="store_true",
        help="continue the campaign in --out: skip the runs already there",
    )
    mode.add_argument(
        "--overwrite",
        action="store_true",
        help="discard the campaign results in --out first (other files are kept)",
    )
    c.add_argument("--out", required=True, metavar="DIR", help="folder for the results")
    c.add_argument("--quiet", action="store_true", help="no progress bar")
    c.set_defaults(func=cmd_campaign)
    c = sub.add_parser("campaign-report", help="statistics and figures of a finished campaign")
    c.add_argument("dir", metavar="DIR", help="the --out folder of trackmpc campaign")
    c.set_defaults(func=cmd_campaign_report)
