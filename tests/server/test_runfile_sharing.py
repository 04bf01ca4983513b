"""A run file's frame count: while its writer appends, a frame counts once the next one
has started; a finished file is always counted afresh (the follower of a job's streams,
tests/server/test_fanout.py, reads it through this)."""

from __future__ import annotations

import h5py
from service_cases import TINY_CONFIG, TINY_SCENE

from server.runfiles import LiveRun
from solvers import Scene, make_solver
from solvers.run import run_to_file


def test_frames_are_read_as_stored_and_a_finished_file_is_counted_afresh(tmp_path):
    path = tmp_path / "run.h5"
    run_to_file(make_solver("continuum", Scene.model_validate(TINY_SCENE), TINY_CONFIG), path, progress=False)
    run = LiveRun(path)
    try:
        frame = run.frame(3, ["h", "u"])
        assert frame["index"] == 3 and frame["fields"].keys() == {"h", "u"}
        assert run.frame(3, ["h"])["fields"].keys() == {"h"}
        with h5py.File(path, "r") as f:
            assert frame["t"] == float(f["t"][3])
        assert run.refresh(writer_active=True) == 10  # 11 frames, the last one counted once closed
        assert run.refresh(writer_active=False) == 11
    finally:
        run.close()
