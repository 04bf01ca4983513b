"""Measured figures of the pictures granflow makes: animation time of the paper run, live-page render time.

1. ``granflow animate`` of a continuum paper run at dx = 1 mm (131 frames of 165 x 100
   observation cells): wall time, and the video's frame count next to the run's.
2. The live page (``/`` of ``granflow serve``) in headless Chromium: a paper job at
   dx = 2 mm is followed live; the page's time to draw each streamed 165 x 100 frame
   (base64 decoding, colouring, drawing), and the same for synthetic frames.

    .venv/bin/python benchmarks/viz_figures.py RUN.h5 [--figures docs/figures]

``RUN.h5`` is the paper run (``granflow run --preset paper-2022 --out RUN.h5``); with
``--figures`` it also writes the README pictures ``animation_frame.png`` (the animation's
frame at t = 0.6 s) and ``live_page.png``. The machine is shared: the load is printed.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "server"))

import browser  # noqa: E402
import httpx  # noqa: E402
from service_cases import serve, wait_until  # noqa: E402

PAPER_JOB = {"preset": "paper-2022", "config": {"dx": 0.002}, "t_end": 1.3}
"""The paper scene at dx = 2 mm: 165 x 100 observation cells per frame, 131 frames."""


def load() -> str:
    return "load average " + " ".join(f"{v:.2f}" for v in os.getloadavg())


def animation_figures(run_path: Path, out_dir: Path, figures: Path | None) -> dict:
    import imageio.v2 as imageio
    import imageio_ffmpeg

    from solvers import read_run
    from solvers.animation import animate_run

    before = load()
    start = time.perf_counter()
    video = animate_run(run_path, out_dir / "paper.mp4", progress=False)
    wall = time.perf_counter() - start
    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(video))
    run = read_run(run_path)
    if figures:
        with imageio.get_reader(video) as reader:
            imageio.imwrite(figures / "animation_frame.png", reader.get_data(run.index_at(0.6)))
    return {"wall_s": wall, "video_frames": frames, "run_frames": len(run), "load_before": before,
            "load_after": load()}


def live_page_figures(data_dir: Path, figures: Path | None) -> dict:
    from selenium.webdriver.common.by import By

    reason = browser.missing()
    if reason:
        raise SystemExit(f"live page: {reason}")
    driver = browser.chromium(data_dir / "chromium-profile")
    try:
        with serve(data_dir / "data", workers=1) as server:
            job_id = httpx.post(server.url + "/v1/jobs", json=PAPER_JOB).json()["id"]
            driver.get(server.url + "/")
            wait_until(lambda: driver.find_elements(By.CSS_SELECTOR, f'tr[data-job-id="{job_id}"]'), 30,
                       what="job row")[0].click()
            stats = "return window.granflowLive.stats"
            # the live page in the steady state (t >= 0.6 s), while the job runs
            wait_until(lambda: driver.execute_script(stats)["frames"] >= 61, 600, period=0.1, what="61 frames")
            if figures:
                driver.save_screenshot(str(figures / "live_page.png"))
            wait_until(lambda: driver.execute_script(stats)["ended"], 600, period=0.5, what="end of the job")
            streamed = driver.execute_script(stats)
            synthetic = driver.execute_script("return window.granflowLive.benchmarkRender(165, 100, 100)")
    finally:
        driver.quit()
    ms = streamed["renderMs"]
    return {"frames": streamed["frames"], "streamed_median_ms": statistics.median(ms), "streamed_max_ms": max(ms),
            "synthetic_median_ms": statistics.median(synthetic), "synthetic_max_ms": max(synthetic), "load": load()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="continuum paper run file (dx = 1 mm)")
    parser.add_argument("--figures", type=Path, help="write the README pictures into this folder")
    args = parser.parse_args()
    if args.figures:
        args.figures.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="granflow-viz-") as tmp:
        anim = animation_figures(args.run, Path(tmp), args.figures)
        live = live_page_figures(Path(tmp), args.figures)
    print("| figure | value |")
    print("| --- | --- |")
    print(f"| animate paper run (dx = 1 mm), wall time | {anim['wall_s']:.1f} s |")
    print(f"| video frames / run frames | {anim['video_frames']} / {anim['run_frames']} |")
    print(f"| live page, streamed 165 x 100 frames drawn | {live['frames']} |")
    print(f"| live page, draw time per streamed frame, median / max | "
          f"{live['streamed_median_ms']:.2f} / {live['streamed_max_ms']:.2f} ms |")
    print(f"| live page, draw time per synthetic 165 x 100 frame, median / max | "
          f"{live['synthetic_median_ms']:.2f} / {live['synthetic_max_ms']:.2f} ms |")
    print(f"\nanimation: {anim['load_before']} before, {anim['load_after']} after; live page: {live['load']}")


if __name__ == "__main__":
    main()
