"""Polygon obstacles through the HTTP schema: described in OpenAPI, validated, refused by field."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from service_cases import TINY_SCENE

from server import Settings, create_app

WEDGE = {"shape": "polygon", "vertices": [[0.17, 0.02], [0.19, 0.012], [0.19, 0.028]]}


@pytest.fixture(scope="module")
def api():
    app = create_app(Settings(data_dir=Path(tempfile.mkdtemp(prefix="granflow-polygons-")), workers=1))

    async def no_lifespan(scope, receive, send):
        if scope["type"] != "lifespan":
            await app(scope, receive, send)

    return TestClient(no_lifespan, base_url="http://127.0.0.1")


def test_polygons_are_in_the_openapi_schema(api):
    schemas = api.get("/openapi.json").json()["components"]["schemas"]
    polygon = next(s for name, s in schemas.items() if name.startswith("Polygon"))
    assert polygon["properties"]["vertices"]["maxItems"] == 512
    assert polygon["properties"]["vertices"]["minItems"] == 3


def test_a_wedge_scene_validates(api):
    response = api.post("/v1/scenes/validate", json=TINY_SCENE | {"obstacles": [WEDGE]})
    assert response.status_code == 200, response.text


@pytest.mark.parametrize(("obstacles", "says"), [
    ([WEDGE | {"vertices": [[0.17, 0.01], [0.2, 0.03], [0.2, 0.01], [0.17, 0.03]]}], "intersects itself"),
    ([WEDGE | {"vertices": [[0.17, 0.01], [0.18, 0.01], [0.19, 0.01]]}], "area must be positive"),
    ([WEDGE | {"vertices": [[0.17, 0.01], [0.18, 0.01], [0.19, 0.09]]}], "obstacles[0].vertices[2]"),
    ([WEDGE, {"center": [0.185, 0.02], "diameter": 0.004}], "obstacles[1] overlaps obstacles[0]"),
    ([WEDGE | {"vertices": [[0.18 + 0.001 * k, 0.01 + 0.00001 * k * k] for k in range(600)]}], "at most 512"),
])
def test_bad_polygons_are_a_422_naming_the_field(api, obstacles, says):
    start = time.perf_counter()
    response = api.post("/v1/scenes/validate", json=TINY_SCENE | {"obstacles": obstacles})
    elapsed = time.perf_counter() - start
    assert response.status_code == 422, response.text
    assert says in response.text
    assert "obstacles" in response.text
    print(f"{says}: {elapsed * 1e3:.1f} ms")


def test_dem_and_continuum_jobs_with_a_polygon_queue(api):
    body = {"scene": TINY_SCENE | {"obstacles": [WEDGE]}}
    dem = api.post("/v1/jobs", json=body | {"solver": "dem"})
    assert dem.status_code == 201, dem.text
    queued = api.post("/v1/jobs", json=body | {"solver": "continuum", "config": {"dx": 0.002}})
    assert queued.status_code == 201, queued.text
