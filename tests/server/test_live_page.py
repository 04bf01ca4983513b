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
import time

import browser
import httpx
import pytest
from service_cases import TINY_JOB, TINY_SCENE, serve, wait_until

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


# the DEM's strip misses the inlet: the solver refuses to start, the job fails without a run file
FAILING_JOB = {"scene": TINY_SCENE | {"inlet": {"y_range": [0.0, 0.01]}}, "solver": "dem",
               "config": {"lateral_width": 0.01}}
DONE_JOB = {"scene": TINY_SCENE | {"inlet_schedule": [{"t": 0.1, "on": False}]}, "config": {"dx": 0.002}}


def _grid_requests(driver, job_id, sent):
    sent += _requests(driver)
    return sum(f"/v1/jobs/{job_id}/grid" in q["url"] for q in sent)


def test_failed_job_shows_why_and_switching_jobs_is_race_free(driver, tmp_path):
    """A failed job says why (the /grid 409's reason) and stops polling; switching between it and
    a finished job any number of times, at any moment, ends on the job last chosen, drawn whole,
    with no error left on the page; the V_pa history marks the inlet switch-off; the map's
    field selector restreams the job with u and v for the speed."""
    from selenium.webdriver.common.by import By

    with serve(tmp_path / "data", workers=1) as server:
        ids = {}
        for name, body in (("failed", FAILING_JOB), ("done", DONE_JOB)):
            r = httpx.post(server.url + "/v1/jobs", json=body)
            assert r.status_code == 201, r.text
            ids[name] = r.json()["id"]
        for name in ids:
            wait_until(lambda n=name: httpx.get(f"{server.url}/v1/jobs/{ids[n]}").json()["status"] == n, 120,
                       what=f"{name} job")

        driver.get(server.url + "/")
        wait_until(lambda: driver.find_elements(By.CSS_SELECTOR, f'tr[data-job-id="{ids["done"]}"]'), 10,
                   what="job rows")
        driver.find_element(By.CSS_SELECTOR, f'tr[data-job-id="{ids["failed"]}"]').click()
        info = wait_until(lambda: "misses the inlet span" in (t := driver.find_element(By.ID, "frame-info").text)
                          and t, 30, what="the failure's reason")
        assert info.startswith("job failed: ") and "waiting" not in info
        sent: list[dict] = []
        polled = _grid_requests(driver, ids["failed"], sent)
        time.sleep(2.0)
        assert _grid_requests(driver, ids["failed"], sent) == polled, "a failed job's grid is not polled"

        stats = "return window.granflowLive.stats"
        for k, delay_ms in enumerate((0, 30, 120, 0, 60, 250)):
            first, last = ("failed", "done") if k % 2 == 0 else ("done", "failed")
            driver.execute_script(f"window.granflowLive.select('{ids[first]}');"
                                  f"setTimeout(() => window.granflowLive.select('{ids[last]}'), {delay_ms});")
            if last == "done":
                final = wait_until(lambda: (s := driver.execute_script(stats))["ended"] and s, 60,
                                   what=f"switch {k}: the finished job drawn")
                assert final["indices"] == list(range(final["ended"]["frames"])) and final["failure"] is None
            else:
                wait_until(lambda: driver.execute_script(stats)["failure"], 60, what=f"switch {k}: the reason")
                assert "misses the inlet span" in driver.find_element(By.ID, "frame-info").text
            assert driver.find_element(By.ID, "message").text == "", f"switch {k}: an error was left on the page"
            assert driver.find_element(By.CSS_SELECTOR, "tr.selected").get_attribute("data-job-id") == ids[last]

        driver.execute_script(f"window.granflowLive.select('{ids['done']}')")
        wait_until(lambda: driver.execute_script(stats)["ended"], 60, what="the finished job")
        assert driver.execute_script("return window.granflowLive.inletOff()") == pytest.approx(0.1, abs=0.021)
        h_map = _canvas(driver)
        driver.execute_script("window.granflowLive.chooseField('speed')")
        wait_until(lambda: driver.execute_script(stats)["ended"], 60, what="the speed map")
        assert _canvas(driver) != h_map
        streams = [q["url"] for q in _requests(driver) if f"/v1/jobs/{ids['done']}/stream" in q["url"]]
        assert "fields=u" in streams[-1] and "fields=v" in streams[-1]
        render_ms = driver.execute_script("return window.granflowLive.benchmarkRender(660, 400, 20)")
    print(f"\nrender of a 660 x 400 frame: median {statistics.median(render_ms):.2f} ms, "
          f"max {max(render_ms):.2f} ms over {len(render_ms)}")
    assert all(0 < t < 1000 for t in render_ms)


def test_job_list_pages_newest_first(driver, tmp_path):
    """213 jobs: the page follows the API's Link: rel="next" and lists them all, newest first."""
    from selenium.webdriver.common.by import By

    hold = {"scene": TINY_SCENE | {"t_end": 20.0}, "config": {"dx": 0.002}}  # keeps the others queued
    with serve(tmp_path / "data", workers=1) as server, httpx.Client(base_url=server.url, timeout=30) as api:
        ids = [api.post("/v1/jobs", json=hold).json()["id"]]
        ids += [api.post("/v1/jobs", json=TINY_JOB).json()["id"] for _ in range(212)]
        driver.get(server.url + "/")
        rows = wait_until(lambda: len(r := driver.find_elements(By.CSS_SELECTOR, "#jobs tbody tr")) == 213 and r,
                          60, what="213 rows")
        listed = [row.get_attribute("data-job-id") for row in rows]
        api.post(f"/v1/jobs/{ids[0]}/cancel")
    assert listed == ids[::-1]
    assert driver.execute_script("return window.granflowLive.stats")["jobRequests"] >= 2


WEDGE = {"shape": "polygon", "vertices": [[0.17, 0.02], [0.19, 0.012], [0.19, 0.028]]}
WEDGE_JOB = {"scene": TINY_SCENE | {"obstacles": [WEDGE], "t_end": 0.06}, "config": {"dx": 0.002}}
DEM_JOB = {"scene": TINY_SCENE | {"t_end": 0.04, "output_interval": 0.01}, "solver": "dem",
           "config": {"particle_scale": 3.0}}
GREY = [153, 153, 153, 255]  # the obstacles' fill, #999


def _pixel(driver, x: float, y: float) -> list[int]:
    return driver.execute_script(
        f"return Array.from(document.getElementById('h-map').getContext('2d')"
        f".getImageData({x}, {y}, 1, 1).data)")


def _offered(driver) -> list[str]:
    return driver.execute_script("return Array.from(document.getElementById('field').options)"
                                 ".filter((o) => !o.disabled && !o.hidden).map((o) => o.value)")


def test_wedge_drawn_as_its_polygon_and_surface_height_offered_for_dem_runs(driver, tmp_path):
    """The page learns the obstacles' shapes from /grid and draws a wedge as its polygon in mm
    axes (the outline's pixels from its vertices; grey inside, not outside near its edge);
    the field selector offers surface_height for a DEM run only, and streams it."""
    from selenium.webdriver.common.by import By

    with serve(tmp_path / "data", workers=1) as server, httpx.Client(base_url=server.url, timeout=30) as api:
        ids = {name: api.post("/v1/jobs", json=body).json()["id"] for name, body in
               (("wedge", WEDGE_JOB), ("dem", DEM_JOB))}
        for job_id in ids.values():
            wait_until(lambda j=job_id: api.get(f"/v1/jobs/{j}").json()["status"] == "done", 180, what="jobs done")
        grid = api.get(f"/v1/jobs/{ids['wedge']}/grid").json()
        assert grid["obstacles"] == [WEDGE] and grid["fields"] == ["h", "u", "v"]
        dem_grid = api.get(f"/v1/jobs/{ids['dem']}/grid").json()
        assert dem_grid["fields"] == ["h", "u", "v", "surface_height", "solid_fraction"]
        assert dem_grid["obstacles"] == [{"shape": "cylinder", "center": [0.19, 0.02], "diameter": 0.01}]
        refused = api.get(f"/v1/jobs/{ids['wedge']}/stream", params={"fields": "surface_height"})
        assert refused.status_code == 422 and "fields" in refused.text and "surface_height" in refused.text

        driver.get(server.url + "/")
        stats = "return window.granflowLive.stats"
        wait_until(lambda: driver.find_elements(By.CSS_SELECTOR, f'tr[data-job-id="{ids["dem"]}"]'), 10,
                   what="job rows")
        driver.execute_script(f"window.granflowLive.select('{ids['wedge']}')")
        wait_until(lambda: driver.execute_script(stats)["ended"], 60, what="the wedge job drawn")
        (path,) = driver.execute_script("return window.granflowLive.obstaclePaths()")
        offered_continuum = _offered(driver)
        # the map: 15 x 10 cells of 4 mm (150-210 mm, 0-40 mm) drawn 600 x 400 px from (44, 8)
        to_px = lambda x, y: (44 + 600 * (1e3 * x - 150) / 60, 8 + 400 - 400 * 1e3 * y / 40)  # noqa: E731
        inside = _pixel(driver, *to_px(0.1833, 0.02))
        outside = _pixel(driver, *to_px(0.172, 0.026))  # beside the apex, in a fluid cell
        wedge_map = _canvas(driver)

        driver.execute_script(f"window.granflowLive.select('{ids['dem']}')")
        wait_until(lambda: driver.execute_script(stats)["ended"], 60, what="the DEM job drawn")
        offered_dem = _offered(driver)
        h_map = _canvas(driver)
        driver.execute_script("window.granflowLive.chooseField('surface_height')")
        final = wait_until(lambda: (s := driver.execute_script(stats))["ended"] and s, 60, what="the surface map")
        surface_map = _canvas(driver)
        streams = [q["url"] for q in _requests(driver) if f"/v1/jobs/{ids['dem']}/stream" in q["url"]]
        driver.execute_script(f"window.granflowLive.select('{ids['wedge']}')")
        wait_until(lambda: driver.execute_script(stats)["ended"], 60, what="the wedge job again")
        field_after = driver.find_element(By.ID, "field").get_attribute("value")
        assert driver.find_element(By.ID, "message").text == ""

    assert [c for point in path for c in point] == pytest.approx(
        [c for v in WEDGE["vertices"] for c in to_px(*v)], abs=1e-6)
    assert inside == GREY and outside not in (GREY, [150, 150, 150, 255])
    assert wedge_map != h_map
    assert offered_continuum == ["h", "speed"] and offered_dem == ["h", "speed", "surface_height"]
    assert "fields=surface_height" in streams[-1]
    assert final["indices"] == list(range(final["ended"]["frames"]))
    assert surface_map != h_map
    assert field_after == "h"  # a run without surface_height falls back to h
