"""``schemathesis run --checks all`` against a real ``granflow serve`` at its default limits
(issue 25: 0 failures expected).

A fresh server on 127.0.0.1 (one local worker, no ``GRANFLOW_*`` limit set, a temporary
data directory) is seeded with real ids (a finished tiny job, an open session of the tiny
chute, a finished one-point sweep) that the path parameters take, then schemathesis runs
every operation with every check, ``--max-examples`` cases each, seeded. ``--checks all``
includes the 10 s response-time check (ST112), left at its default. Then each granflow env
is created with its default kwargs ``--creates`` times (``--settle`` s apart, so the taken
warm host's replacement has started) and closed, timing ``POST /v1/sessions`` directly.

Prints the schemathesis version, the load average before and after, the run's duration and
its summary; the whole output goes to ``--out``, the JUnit report beside it. Usage::

    PYTHONPATH=. python benchmarks/schemathesis_cli.py [--max-examples 30] [--seed 1]
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from importlib.metadata import version
from pathlib import Path

import httpx

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "server"))

from service_cases import schemathesis_run, seed_real_ids, serve  # noqa: E402

from server.schemas import granflow_env_ids  # noqa: E402


def _load() -> str:
    return " ".join(f"{x:.1f}" for x in os.getloadavg())


def _sections(stdout: str) -> str:
    """schemathesis's output from its FAILURES section on (else its SUMMARY), its last 5000
    characters if it has neither."""
    starts = [i for i in (stdout.find(" FAILURES "), stdout.find(" SUMMARY ")) if i >= 0]
    return stdout[stdout.rfind("\n", 0, min(starts)) + 1:] if starts else stdout[-5000:]


def time_creations(api: httpx.Client, creates: int, settle: float) -> list[tuple[str, int, float]]:
    """(env id, status, seconds) of ``creates`` default-kwargs creations of each env, each
    session closed at once and the next one made ``settle`` s later."""
    rows = []
    for env_id in granflow_env_ids():
        for _ in range(creates):
            time.sleep(settle)
            start = time.perf_counter()
            answer = api.post("/v1/sessions", json={"env_id": env_id}, timeout=120)
            rows.append((env_id, answer.status_code, time.perf_counter() - start))
            if answer.status_code == 201:
                api.delete(f"/v1/sessions/{answer.json()['id']}")
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--max-examples", type=int, default=30, help="cases per operation")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--creates", type=int, default=2, help="timed creations of each env after the run")
    parser.add_argument("--settle", type=float, default=20.0, help="seconds of rest before each timed creation")
    parser.add_argument("--timeout", type=float, default=3600.0, help="seconds the schemathesis run may take")
    parser.add_argument("--out", type=Path, default=Path(tempfile.gettempdir()) / "granflow-schemathesis-cli.log",
                        help="full output, and its junit report beside it (default in the temporary "
                             "directory, outside the repository)")
    args = parser.parse_args()
    print(f"schemathesis {version('schemathesis')}; load average before: {_load()}", flush=True)
    with tempfile.TemporaryDirectory(prefix="granflow-schemathesis-") as tmp:
        work = Path(tmp)
        with serve(work / "data", workers=1) as server, httpx.Client(base_url=server.url, timeout=60) as api:
            ids = seed_real_ids(api, timeout=600)
            start = time.monotonic()
            run = schemathesis_run(server.url, ids, work, examples=args.max_examples, seed=args.seed,
                                   timeout=args.timeout)
            took = time.monotonic() - start
            print(f"schemathesis exit {run.returncode} after {took:.0f} s; load average after: {_load()}",
                  flush=True)
            args.out.write_text(run.stdout + run.stderr)
            shutil.copytree(work / "report", args.out.with_name(args.out.stem + "-report"), dirs_exist_ok=True)
            print(_sections(run.stdout), run.stderr[-2000:], sep="\n", flush=True)
            rows = time_creations(api, args.creates, args.settle)
            print(f"load average after the timed creations: {_load()}")
    print("| env (default kwargs) | status | create s |\n| --- | ---: | ---: |")
    for env_id, code, seconds in rows:
        print(f"| {env_id} | {code} | {seconds:.2f} |")


if __name__ == "__main__":
    main()
