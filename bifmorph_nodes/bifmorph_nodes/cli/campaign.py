"""``bifmorph campaign``: many ROS-free interrogations, their statistics and POD.

``bifmorph campaign run SPEC.yaml --output DIR`` (or ``--random N --period H``)
runs every scenario of the spec (the nodes' sweep, loop and detector, see
:mod:`..campaign.scenario`) on Dask -- a local cluster of one process per
core by default, ``--scheduler tcp://HOST:8786`` for an existing one,
``--workers 0`` in this process -- streaming each record to
``DIR/results.jsonl``; running it again resumes. Then it writes
``DIR/summary.json`` and PNG plots. ``bifmorph campaign summary DIR`` redoes
the summary from the records (e.g. of an unfinished campaign).
"""
from __future__ import annotations

from pathlib import Path

from ..core.validation import ParameterError
from ._common import dump_json

#: Files of a campaign directory besides results.jsonl.
SUMMARY_FILE = "summary.json"


def register(subparsers) -> None:
    parser = subparsers.add_parser("campaign", help="many ROS-free interrogations: points, "
                                   "estimates, POD", description=__doc__.split("\n\n")[0])
    commands = parser.add_subparsers(dest="campaign_command", required=True, metavar="ACTION")
    run_parser = commands.add_parser("run", help="run (or resume) a campaign")
    run_parser.add_argument("spec", nargs="?", type=Path, default=None, metavar="SPEC.yaml",
                            help="campaign spec (e.g. bifmorph_nodes/config/"
                                 "campaign_acceptance.yaml)")
    run_parser.add_argument("--random", type=int, default=None, metavar="N",
                            help="instead of a spec: N random scenarios")
    run_parser.add_argument("--period", type=float, default=0.0005,
                            help="--random: control period h (tau)")
    run_parser.add_argument("--b-count", type=int, default=None,
                            help="--random: b values per scenario")
    run_parser.add_argument("--seed", type=int, default=0, help="--random: campaign seed")
    run_parser.add_argument("--output", type=Path, required=True, metavar="DIR")
    run_parser.add_argument("--workers", type=int, default=None,
                            help="Dask worker processes (default: one per core; 0: serial)")
    run_parser.add_argument("--scheduler", default=None, metavar="tcp://HOST:8786",
                            help="an existing Dask scheduler instead of a local cluster")
    run_parser.add_argument("--limit", type=int, default=None,
                            help="run at most this many pending scenarios")
    _add_summary_arguments(run_parser)
    run_parser.set_defaults(func=run)
    summary_parser = commands.add_parser("summary", help="summary of a campaign directory")
    summary_parser.add_argument("directory", type=Path, metavar="DIR")
    _add_summary_arguments(summary_parser)
    summary_parser.set_defaults(func=summary)


def _add_summary_arguments(parser) -> None:
    parser.add_argument("--link", choices=("logit", "probit"), default="logit",
                        help="link of the POD fit")
    parser.add_argument("--scale", choices=("linear", "log"), default="linear",
                        help="POD on the level or its logarithm")
    parser.add_argument("--json", action="store_true",
                        help="print the summary as JSON (no progress bar)")


def run(args) -> int:
    from ..tools.campaign.runner import run_campaign
    from ..tools.campaign.spec import load_spec, random_spec

    if (args.spec is None) == (args.random is None):
        raise ParameterError("give either SPEC.yaml or --random N")
    if args.spec is not None:
        spec = load_spec(args.spec)
    else:
        ranges = {} if args.b_count is None else {"b_count": args.b_count}
        spec = random_spec(args.random, args.period, seed=args.seed, **ranges)
    account = run_campaign(spec, args.output, workers=args.workers, scheduler=args.scheduler,
                           progress=not args.json, limit=args.limit)
    return _summarize(args.output, args, account)


def summary(args) -> int:
    return _summarize(args.directory, args, None)


def _summarize(directory: Path, args, account: dict | None) -> int:
    from ..tools.campaign.plots import write_plots
    from ..tools.campaign.store import RESULTS_FILE, read_results
    from ..tools.campaign.summary import format_summary, summarize

    path = directory / RESULTS_FILE
    if not path.exists():
        raise ParameterError(f"{directory} has no {RESULTS_FILE}: not a campaign directory")
    header, records = read_results(path)
    result = summarize(records, link=args.link, scale=args.scale)
    result["spec_digest"] = header["digest"]
    if account is not None:
        result["run"] = account
    (directory / SUMMARY_FILE).write_text(dump_json(result))
    plots = write_plots(result, records, directory)
    if args.json:
        print(dump_json(result))
        return 0
    if account is not None:
        print(f"ran {account['ran']} scenarios ({account['skipped']} already done) on "
              f"{account['workers']} in {account['wall_time']:.0f} s wall, "
              f"{account['cpu_time']:.0f} s CPU")
    print(format_summary(result))
    print(f"wrote {directory / SUMMARY_FILE} and " + ", ".join(p.name for p in plots))
    return 0

