"""Readers following one job share its frames: each frame is read and encoded once for
all of them (the SSE fan-out of issue 25, finding 7), and a finished file is always
counted afresh."""

from __future__ import annotations

import h5py
from service_cases import TINY_CONFIG, TINY_SCENE

from server.runfiles import LiveRun
from solvers import Scene, make_solver
from solvers.run import run_to_file


def test_readers_of_one_run_share_each_frame_and_a_finished_file_is_counted_afresh(tmp_path):
    path = tmp_path / "run.h5"
    run_to_file(make_solver("continuum", Scene.model_validate(TINY_SCENE), TINY_CONFIG), path, progress=False)
    run = LiveRun(path)
    try:
        first = run.frame(3, ["h", "u"])
        assert run.frame(3, ["h", "u"]) is first  # one read for every reader of frame 3
        assert run.frame(3, ["h"]) is not first and run.frame(3, ["h"])["fields"].keys() == {"h"}
        with h5py.File(path, "r") as f:
            assert first["t"] == float(f["t"][3])
        assert run.refresh(writer_active=True) == 10  # 11 frames, the last one counted once closed
        assert run.refresh(writer_active=False) == 11
    finally:
        run.close()
