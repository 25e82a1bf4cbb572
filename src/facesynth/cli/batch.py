"""``facesynth batch``: many projects at once on Dask (a local cluster, or a scheduler's)."""

from __future__ import annotations

import argparse

from facesynth.cli.common import Subcommands, counted, done_of

__all__ = ["register_batch"]


def _cmd_batch_build(args: argparse.Namespace) -> int:
    from facesynth.batch import batch_build, connect, dashboard_link

    with connect(workers=args.workers, scheduler=args.scheduler) as client:
        info = client.scheduler_info()
        where = args.scheduler or f"a local cluster of {len(info['workers'])} worker process(es)"
        print(f"facesynth batch: {len(args.projects)} project(s) on {where}", flush=True)
        link = dashboard_link(client)
        if link is not None:
            print(f"dashboard: {link}", flush=True)
        with counted("batch", enabled=not args.quiet) as bar:
            report = batch_build(args.projects, client, until=args.until, progress=done_of(bar, "tasks"))
    width = max(len(str(p.root)) for p in report.projects)
    print(f"{'project':<{width}}  {'result':<8}  {'built':>5}  {'task s':>7}  why")
    for p in report.projects:
        why = "; ".join(f"{k}: {v}" for k, v in p.failed.items())
        print(
            f"{p.root!s:<{width}}  {'built' if p.ok else 'FAILED':<8}  {len(p.expressions):>5}  "
            f"{p.seconds:>7.1f}  {why}"
        )
    failed = sum(not p.ok for p in report.projects)
    print(
        f"{len(report.projects) - failed} of {len(report.projects)} project(s) built in "
        f"{report.seconds:.1f} s" + (f"; {failed} failed" if failed else "")
    )
    return 0 if report.ok else 2


def register_batch(sub: Subcommands) -> None:
    batch = sub.add_parser(
        "batch",
        help="many projects at once on Dask: a local cluster, or a scheduler's "
        "(pip install 'facesynth[dask]')",
    )
    bsub = batch.add_subparsers(dest="batch_command", required=True, help="what to run as a batch")
    build = bsub.add_parser(
        "build",
        help="build projects as one Dask graph: the same stages and files as facesynth build, each "
        "project's failure reported without stopping the others",
    )
    build.add_argument("projects", nargs="+", help="project folders (on a path every worker sees)")
    where = build.add_mutually_exclusive_group()
    where.add_argument(
        "--workers", type=int, help="worker processes of the local cluster (default: the machine's cores)"
    )
    where.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="a running Dask scheduler (e.g. tcp://10.0.0.5:8786) instead of a local cluster",
    )
    build.add_argument(
        "--until",
        choices=("landmarks", "pose", "fit", "texture"),
        default="texture",
        help="stop each expression after this stage (default: all; the subjects after texture)",
    )
    build.add_argument("--quiet", action="store_true", help="no progress bar")
    build.set_defaults(func=_cmd_batch_build)
