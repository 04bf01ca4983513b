"""The live page at ``/`` in a real browser (headless Chromium driven by selenium) against a
running ``granflow serve`` with a token: jobs listed, frames of the selected job drawn as they
arrive, the stream resumed after a dropped connection without losing or repeating a frame,
and the token only ever in the Authorization header, never in a URL.

Skips, saying how to install it, where Chromium is not installed. The screenshot is kept
under pytest's temporary directory (the path is printed).
"""

from __future__ import annotations

import json
import statistics

import browser
import httpx
import pytest
from service_cases import TINY_SCENE, serve, wait_until

TOKEN = "granflow-live-page-token-4d81"
LIVE_JOB = {
    "scene": TINY_SCENE | {"t_end": 2.0, "output_interval": 0.01},  # 201 frames, a few seconds
    "config": {"dx": 0.001},
}


@pytest.fixture
def driver(tmp_path):
    reason = browser.missing()
    if reason:
        pytest.skip(reason)
    d = browser.chromium(tmp_path / "chromium-profile")
    try:
        yield d
    finally:
        d.quit()


def _requests(driver) -> list[dict]:
    """Every request the page sent so far (url, headers), from Chromium's performance log."""
    sent = []
    for entry in driver.get_log("performance"):
        message = json.loads(entry["message"])["message"]
        if message["method"] == "Network.requestWillBeSent":
            sent.append(message["params"]["request"])
    return sent


def _canvas(driver) -> str:
    return driver.execute_script("return document.getElementById('h-map').toDataURL()")


def test_live_page_follows_a_job_with_token_and_resume(driver, tmp_path):
    from selenium.webdriver.common.by import By

    with serve(tmp_path / "data", workers=1, env={"GRANFLOW_API_TOKEN": TOKEN}) as server:
        page = httpx.get(server.url + "/")
        assert page.status_code == 200 and "granflow live" in page.text
        assert httpx.get(server.url + "/static/live.js").status_code == 200
        r = httpx.post(server.url + "/v1/jobs", json=LIVE_JOB, headers={"Authorization": f"Bearer {TOKEN}"})
        assert r.status_code == 201, r.text
        job_id = r.json()["id"]

        driver.get(server.url + "/")
        # without the token the page says what is missing
        wait_until(lambda: "token" in driver.find_element(By.ID, "message").text, 10, what="token message")
        driver.find_element(By.ID, "token").send_keys(TOKEN)
        driver.find_element(By.CSS_SELECTOR, "#token-form button").click()
        row = wait_until(lambda: driver.find_elements(By.CSS_SELECTOR, f'tr[data-job-id="{job_id}"]'), 10,
                         what="job row")[0]
        blank = _canvas(driver)
        row.click()

        stats = "return window.granflowLive.stats"
        wait_until(lambda: driver.execute_script(stats)["frames"] >= 5, 120, what="5 frames drawn")
        early = _canvas(driver)
        before_drop = driver.execute_script(stats)["frames"]
        driver.execute_script("window.granflowLive.dropStream()")
        final = wait_until(lambda: (s := driver.execute_script(stats))["ended"] and s, 180, what="end of stream")
        late = _canvas(driver)
        shot = tmp_path / "live_page.png"
        driver.save_screenshot(str(shot))
        render_ms = driver.execute_script("return window.granflowLive.benchmarkRender(165, 100, 20)")
        sent = _requests(driver)
        server_log = server.log()

    print(f"\nlive page screenshot: {shot}")
    print(f"render of a 165 x 100 frame: median {statistics.median(render_ms):.2f} ms, "
          f"max {max(render_ms):.2f} ms over {len(render_ms)}; streamed frames: "
          f"median {statistics.median(final['renderMs']):.2f} ms")
    assert shot.stat().st_size > 10_000
    # frames arrived and changed the picture
    assert final["ended"]["status"] == "done"
    # (early may already show the last frame: a finished job's stream replays in a blink)
    assert early != blank and late != blank
    # the dropped stream resumed after the last frame drawn: every frame exactly once, in order
    n = final["ended"]["frames"]
    assert n == 201
    assert final["indices"] == list(range(n))
    assert final["reconnects"] >= 1
    assert final["resumedFrom"] and final["resumedFrom"][0] >= before_drop - 1
    # the token went in the Authorization header of the API calls and never into a URL
    assert all(TOKEN not in request["url"] for request in sent)
    streams = [q for q in sent if f"/v1/jobs/{job_id}/stream" in q["url"]]
    assert len(streams) >= 2
    assert all(q["headers"].get("Authorization") == f"Bearer {TOKEN}" for q in streams)
    assert any(q["headers"].get("Last-Event-ID") for q in streams[1:])
    assert TOKEN not in server_log
    assert all(0 < t < 1000 for t in render_ms)
