"""What a set of bodies presses hardest on (scenes/contacts.py), on a model made for it:
two fixed "fingers" squeezing a free box that stands on the floor."""

import mujoco
import numpy as np

from scenes.contacts import body_mask, pressed_hardest

SQUEEZE = """
<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1"/>
    <body name="held" pos="0 0 0.0495"><freejoint/><geom type="box" size="0.05 0.05 0.05" mass="2"/></body>
    <body name="left" pos="0.0995 0 0.05"><geom type="box" size="0.05 0.01 0.01"/></body>
    <body name="right" pos="-0.0995 0 0.05"><geom type="box" size="0.05 0.01 0.01"/></body>
    {extra}
  </worldbody>
</mujoco>
"""
OBSTACLE = """<body name="obstacle" pos="0.199 0 0.05">
  <freejoint/><geom type="sphere" size="0.05015" mass="0.1"/>
</body>"""


def _pressed(extra=""):
    model = mujoco.MjModel.from_xml_string(SQUEEZE.format(extra=extra))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)  # contacts and their forces, at rest as built
    fingers = frozenset(model.body(name).id for name in ("left", "right"))
    geom = pressed_hardest(model, data, body_mask(model, fingers), fingers)
    return model, data, geom


def test_what_the_fingers_hold_is_passed_over_for_what_it_is_pushed_onto():
    model, data, geom = _pressed()
    held = model.body("held").id
    touched = {int(b) for b in model.geom_bodyid[data.contact.geom].ravel()}
    assert {held, model.body("left").id, model.body("right").id} <= touched, "the box is squeezed"
    assert model.geom(geom).name == "floor"


def test_anything_else_a_finger_presses_on_comes_before_what_it_holds():
    model, _, geom = _pressed(OBSTACLE)
    assert model.geom_bodyid[geom] == model.body("obstacle").id


def test_nothing_pressed_is_none():
    model = mujoco.MjModel.from_xml_string(SQUEEZE.format(extra="").replace("0.0995", "0.3"))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    fingers = frozenset(model.body(name).id for name in ("left", "right"))
    assert pressed_hardest(model, data, body_mask(model, fingers), fingers) is None
    assert np.any(model.geom_bodyid[data.contact.geom] == model.body("held").id), "the box is on the floor"
