"""trackwear: reports.

The PDF route report lives in :mod:`reports.route_report` (``build_report``, ``summarise``).
:func:`add_parser` registers the ``report`` sub-command on a CLI without importing it (the
report pulls in matplotlib, reportlab and pandas only when the command runs).
"""


def add_parser(subparsers):
    """Add ``report OUT --route NAME [--run RUN_ID] [--horizon YEARS]`` to ``subparsers``."""
    p = subparsers.add_parser("report", help="write the PDF route report of a run",
                              description="Write OUT/reports/<route>/<run_id>.pdf from the run's "
                                          "Parquet datasets (the latest run by default).")
    add_arguments(p)
    p.set_defaults(func=_run)
    return p


def add_arguments(p) -> None:
    """The report command's arguments on an ``argparse`` parser."""
    p.add_argument("out", help="output root OUT (holds datasets/)")
    p.add_argument("--route", required=True, help="route name")
    p.add_argument("--run", dest="run_id", default=None,
                   help="run id (default: the route's latest run by finished_at)")
    p.add_argument("--horizon", type=int, default=None,
                   help="horizon [years] of the chainage figure (default: the longest)")


def _run(args) -> int:
    from reports.route_report import run_cli

    return run_cli(args)
