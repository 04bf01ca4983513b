"""Command-line commands for a granflow server: serve, submit, jobs, watch, fetch, cancel."""

from __future__ import annotations

import argparse
import functools
import json
import math
import os
import sys

from .arguments import scene_arguments

__all__ = ["add_commands"]


def _reporting_client_errors(command):
    """Print a client error (with the server's detail) and return 2 instead of a traceback."""

    @functools.wraps(command)
    def run(args: argparse.Namespace) -> int:
        from .errors import ClientError

        try:
            return command(args)
        except ClientError as exc:
            print(f"granflow {args.command}: error: {exc}", file=sys.stderr)
            return 2

    return run


def _cmd_serve(args: argparse.Namespace) -> int:
    from server import Settings, create_app
    from server.datadir import DataDirInUseError
    from server.serving import run

    given = {
        "host": args.host,
        "port": args.port,
        "data_dir": args.data_dir,
        "workers": args.workers,
        "dask_scheduler": args.dask_scheduler,
        "requeue_interrupted": True if args.requeue_interrupted else None,
    }
    settings = Settings(**{k: v for k, v in given.items() if v is not None})
    # inherited by the workers and session hosts: no more threads than cores per worker
    os.environ.setdefault("NUMBA_NUM_THREADS", str(settings.numba_threads))
    backend = (
        f"Dask scheduler {settings.dask_scheduler}"
        if settings.dask_scheduler
        else f"{settings.workers} local worker processes"
    )
    print(
        f"granflow serve: http://{settings.host}:{settings.port}  data in {settings.data_dir}, "
        f"{backend}, token {'required' if settings.api_token else 'not required'}",
        file=sys.stderr,
    )
    try:
        app = create_app(settings)
    except DataDirInUseError as exc:
        print(f"granflow serve: error: {exc}", file=sys.stderr)
        return 2
    run(app, settings, log_level=args.log_level)
    return 0


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text}")
    return value


def _client(args: argparse.Namespace):
    from .client import Client

    return Client(args.url, token=args.token)


@_reporting_client_errors
def _cmd_submit(args: argparse.Namespace) -> int:
    config = dict(json.loads(args.config)) if args.config else {}
    if args.dx is not None:
        config["dx"] = args.dx
    with _client(args) as client:
        job = client.submit(
            args.scene,
            preset=None if args.scene else args.preset,
            solver=args.solver,
            config=config,
            t_end=args.t_end,
            output_interval=args.output_interval,
        )
        print(job.id)
        if args.wait:
            job = client.wait(job.id, progress=not args.quiet, check=False)
            print(f"{job.id} {job.status} after {job.wall_time or 0.0:.1f} s wall, {job.frames} frames")
            return 0 if job.status == "done" else 1
    return 0


@_reporting_client_errors
def _cmd_jobs(args: argparse.Namespace) -> int:
    with _client(args) as client:
        jobs = client.jobs(status=args.status, limit=args.limit)
    if args.json:
        print(json.dumps([j.model_dump(mode="json") for j in jobs], indent=2))
        return 0
    print(f"{'id':<32}  {'status':<11} {'progress':>8} {'wall s':>8}  solver     scene")
    for j in jobs:
        wall = f"{j.wall_time:8.1f}" if j.wall_time is not None else f"{'-':>8}"
        solver = j.solver or "?"
        print(f"{j.id:<32}  {j.status:<11} {100 * j.progress:7.1f}% {wall}  {solver:<10} {printable(j.scene)}")
    return 0


def printable(text: str) -> str:
    """``text`` safe to print on a terminal: control characters (escape sequences, newlines)
    shown as ``\\x..`` escapes instead of acting on the terminal."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


@_reporting_client_errors
def _cmd_watch(args: argparse.Namespace) -> int:
    from tqdm.auto import tqdm

    with _client(args) as client:
        job = client.status(args.id)
        with tqdm(
            total=round(job.t_end or 0.0, 6),
            unit="sim s",
            desc=f"{job.solver} {printable(job.scene)}",
            bar_format="{l_bar}{bar}| {n:.3f}/{total:.3f} s{postfix}",
        ) as bar:
            for frame in client.frames(args.id, fields=["h"], every=args.every):
                obs = frame.observation
                bar.update(round(obs.t, 6) - bar.n)
                v_pa = "nan" if math.isnan(obs.V_pa) else f"{obs.V_pa:.4f}"
                bar.set_postfix_str(f"V_pa={v_pa} m/s inlet={'on' if obs.inlet else 'off'}")
        job = client.status(args.id)
    print(f"{job.id} {job.status}" + (f": {job.error}" if job.error else ""))
    return 0 if job.status == "done" else 1


@_reporting_client_errors
def _cmd_fetch(args: argparse.Namespace) -> int:
    with _client(args) as client:
        path = client.download(args.id, args.out)
    print(f"wrote {path}")
    return 0


@_reporting_client_errors
def _cmd_cancel(args: argparse.Namespace) -> int:
    with _client(args) as client:
        job = client.cancel(args.id)
    print(f"{job.id} {job.status}")
    return 0


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register the server and client subcommands on the ``granflow`` parser."""
    p = sub.add_parser("serve", help="run the HTTP service (uvicorn; jobs on local processes or Dask)")
    p.add_argument("--host", help="interface to bind (default 127.0.0.1, env GRANFLOW_HOST)")
    p.add_argument("--port", type=int, help="TCP port (default 8000, env GRANFLOW_PORT)")
    p.add_argument(
        "--data-dir",
        help="job store and run files (default ./granflow-data, env GRANFLOW_DATA_DIR)",
    )
    p.add_argument("--workers", type=int, help="local worker processes (default 2, env GRANFLOW_WORKERS)")
    p.add_argument(
        "--dask-scheduler",
        metavar="tcp://HOST:PORT",
        help="run jobs on this Dask cluster (env GRANFLOW_DASK_SCHEDULER)",
    )
    p.add_argument(
        "--requeue-interrupted",
        action="store_true",
        help="re-run jobs a crash interrupted instead of marking them interrupted",
    )
    p.add_argument("--log-level", default="info", choices=("critical", "error", "warning", "info", "debug"))
    p.set_defaults(func=_cmd_serve)

    remote = argparse.ArgumentParser(add_help=False)
    remote.add_argument("--url", help="server URL (default $GRANFLOW_URL or http://127.0.0.1:8000)")
    remote.add_argument("--token", help="API token (default $GRANFLOW_API_TOKEN)")

    p = sub.add_parser("submit", parents=[remote, scene_arguments()],
                       help="submit a job to a server; prints its id")
    p.add_argument("--wait", action="store_true", help="wait for the job with a progress bar")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_submit)

    p = sub.add_parser("jobs", parents=[remote], help="list the server's jobs, newest first")
    p.add_argument("--status", choices=("queued", "running", "done", "failed", "cancelled", "interrupted"))
    p.add_argument("--limit", type=_positive_int, help="only the newest N jobs (default: all, paged from the server)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=_cmd_jobs)

    p = sub.add_parser("watch", parents=[remote], help="follow a job live: progress and V_pa")
    p.add_argument("id", help="job id")
    p.add_argument("--every", type=int, default=1, help="show every n-th frame")
    p.set_defaults(func=_cmd_watch)

    p = sub.add_parser("fetch", parents=[remote], help="download a finished job's run file")
    p.add_argument("id", help="job id")
    p.add_argument("--out", help="path (default <id>.h5)")
    p.set_defaults(func=_cmd_fetch)

    p = sub.add_parser("cancel", parents=[remote], help="cancel a job (frames so far are kept)")
    p.add_argument("id", help="job id")
    p.set_defaults(func=_cmd_cancel)
