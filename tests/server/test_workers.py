"""The job runner: failures become JobError (stop requests: test_stop.py)."""

from __future__ import annotations

from unittest import mock

import pytest
from service_cases import TINY_CONFIG, TINY_SCENE

from server.schemas import JobRequest
from server.workers import JobError, execute_job
from solvers import SolverDivergedError


def test_a_diverging_solver_fails_the_job_naming_time_and_place(tmp_path):
    spec = JobRequest(scene=TINY_SCENE, config=TINY_CONFIG).resolve().model_dump(mode="json")
    diverged = SolverDivergedError("negative thickness", t=0.123, where="cell (i=3, j=4)")
    with mock.patch("solvers.make_solver", side_effect=diverged):
        with pytest.raises(JobError, match=r"SolverDivergedError: negative thickness at t=0.123 s, cell"):
            execute_job(spec, str(tmp_path / "run.h5"), lambda: False)
