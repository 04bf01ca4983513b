"""The scene schema: presets, scene files, and clear errors for invalid scenes."""

from __future__ import annotations

import json
import math

import pytest
from pydantic import ValidationError

from solvers import PRESETS, Scene, load_scene, preset


def test_presets_hold_the_papers_conditions(paper):
    scene = preset("paper-2022")
    assert scene.chute.inclination_deg == 40.0
    assert scene.friction.law == "coulomb" and scene.friction.delta_deg == 18.0
    assert [(s.t, s.on) for s in scene.inlet_schedule] == [(1.0, False)]
    assert scene.obstacles[0].center == (0.3, 0.1) and scene.obstacles[0].diameter == 0.028
    assert scene.mass_flow_rate() == pytest.approx(paper["inlet"]["mass_flow_kg_per_s"], rel=1e-4)
    mu_ib = preset("paper-2022-mu-ib").friction
    fig22 = paper["mu_Ib_rheology"]["fig22"]
    assert (mu_ib.mu1, mu_ib.mu2, mu_ib.I_b1, mu_ib.I_b2) == (
        fig22["mu1"], fig22["mu2"], fig22["I_b1"], fig22["I_b2"])
    assert preset("paper-2022-no-obstacle").obstacles == []
    assert preset("paper-2022").mirror_line() == pytest.approx(0.1)
    assert preset("paper-2022-no-obstacle").is_one_dimensional()
    assert set(PRESETS) >= {"paper-2022", "paper-2022-mu-ib", "paper-2022-no-obstacle"}


def test_toml_and_json_scene_files_load_into_the_same_model(tmp_path):
    toml = tmp_path / "scene.toml"
    toml.write_text(
        'name = "two-cylinders"\nt_end = 0.5\n'
        '[chute]\ninclination_deg = 35.0\nlateral = "periodic"\n'
        '[[obstacles]]\ncenter = [0.3, 0.05]\ndiameter = 0.02\n'
        '[[obstacles]]\ncenter = [0.3, 0.15]\ndiameter = 0.02\n'
        '[friction]\nlaw = "mu_ib"\nmu1 = 0.4877\nI_b1 = 0.6\nI_b2 = 0.6\n'
        '[[inlet_schedule]]\nt = 0.3\non = false\n'
    )
    from_toml = load_scene(toml)
    js = tmp_path / "scene.json"
    js.write_text(json.dumps(from_toml.model_dump()))
    assert load_scene(js) == from_toml
    assert from_toml.friction.law == "mu_ib" and len(from_toml.obstacles) == 2
    assert from_toml.mirror_line() == pytest.approx(0.1)


@pytest.mark.parametrize(
    ("update", "field", "words"),
    [
        ({"chute": {"inclination_deg": 90}}, "chute.inclination_deg", "less than 90"),
        ({"chute": {"inclination_deg": -1}}, "chute.inclination_deg", "greater than or equal to 0"),
        ({"inlet": {"h0": 0.0}}, "inlet.h0", "greater than 0"),
        ({"inlet": {"u0": math.nan}}, "inlet.u0", "finite number"),
        ({"t_end": math.inf}, "t_end", "finite number"),
        ({"t_end": -1.0}, "t_end", "greater than 0"),
        ({"inlet_schedule": [{"t": -0.1, "on": False}]}, "inlet_schedule.0.t", "greater than or equal to 0"),
        ({"inlet_schedule": [{"t": 0.5, "on": False}, {"t": 0.2, "on": True}]}, "inlet_schedule",
         "sorted"),
        ({"obstacles": [{"center": (0.6, 0.1)}]}, "obstacles[0].center", "inside the domain"),
        ({"obstacles": [{"center": (0.3, 0.1)}, {"center": (0.31, 0.1)}]}, "obstacles[1]", "overlaps"),
        ({"friction": {"law": "mu_ib", "I_b1": 1.2, "I_b2": 1.0}}, "friction.I_b2", ">= friction.I_b1"),
        ({"friction": {"law": "viscous"}}, "friction", "coulomb"),
        ({"chute": {"x_min": 0.5, "x_max": 0.4}}, "chute.x_max", "greater than"),
        ({"gravity": 9.8}, "gravity", "Extra inputs are not permitted"),
        ({"obs_dx": 5e-324}, "obs_dx", "must be at least"),
        ({"obs_dx": 1e-5}, "obs_dx", "more than 1e+07"),
    ],
)
def test_invalid_scenes_name_the_field_and_range(update, field, words):
    data = preset("paper-2022").model_dump() | update
    with pytest.raises(ValidationError) as err:
        Scene.model_validate(data)
    text = str(err.value)
    assert field.split(".")[0] in text and words in text, text


def test_unknown_preset_lists_the_known_ones():
    with pytest.raises(FileNotFoundError, match="paper-2022"):
        load_scene("paper-2021")
