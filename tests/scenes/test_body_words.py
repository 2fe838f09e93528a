"""Everything the arm can press on, in every scene, has words a participant reads in
the HUD ("held back: pressing on the table"): no names of the model's own."""

import pytest

from scenes import make_scene
from scenes.body_words import geom_words
from scenes.registry import SCENE_NAMES


@pytest.mark.parametrize("name", SCENE_NAMES)
def test_every_thing_the_arm_can_touch_has_words(name):
    scene = make_scene(name)
    model = scene.model
    robot = scene.robot.bodies
    said = {geom_words(model, g) for g in range(model.ngeom) if int(model.geom_bodyid[g]) not in robot}
    for words in said:
        assert words.startswith("the "), words
        assert not any(c == "_" or c.isdigit() for c in words), words


def test_a_table_leg_is_the_table_and_a_wall_is_itself():
    model = make_scene("banana").model
    assert geom_words(model, model.geom("table_leg_2").id) == "the table"
    assert geom_words(model, model.geom("wall").id) == "the wall"
    assert geom_words(model, model.geom("floor").id) == "the floor"


def test_the_things_a_task_names_are_called_what_its_instruction_calls_them():
    banana, cereal = make_scene("banana").model, make_scene("cereal").model
    assert geom_words(banana, banana.body("target_bowl").geomadr[0]) == "the bowl"
    assert geom_words(cereal, cereal.body("cereal_box").geomadr[0]) == "the cereal box"
    assert geom_words(cereal, cereal.body("cereal_7").geomadr[0]) == "the cereal"
