"""The `pointandgo` command line."""

import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

from scenes import SCENE_NAMES
from server.cli import app

runner = CliRunner()


def test_scenes_prints_one_name_per_line():
    result = runner.invoke(app, ["scenes"])
    assert result.exit_code == 0
    assert result.stdout.splitlines() == list(SCENE_NAMES)


@pytest.fixture(scope="module")
def renders(tmp_path_factory):
    folder = tmp_path_factory.mktemp("renders")
    pictures = {}
    for name in ("banana", "cabinet"):
        out = folder / f"{name}.png"
        result = runner.invoke(
            app, ["render", "--scene", name, "--out", str(out), "--width", "320", "--height", "200"]
        )
        assert result.exit_code == 0, result.output
        pictures[name] = np.asarray(Image.open(out))
    return pictures


def test_render_writes_a_picture_of_the_scene(renders):
    for pixels in renders.values():
        assert pixels.shape == (200, 320, 3)
        assert pixels.std() > 10, "a blank picture"
    # Different scenes, different pictures.
    assert np.abs(renders["banana"].astype(int) - renders["cabinet"].astype(int)).mean() > 1


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["--scene", "kitchen"], "valid scenes: banana, cereal, cabinet, rotation, translation"),
        (["--scene", "banana", "--camera", "top"], "valid cameras: user_view"),
        (["--scene", "banana", "--width", "5000"], "outside 1x1 ... 1280x800"),
    ],
)
def test_render_refuses_bad_input_and_writes_nothing(tmp_path, arguments, message):
    out = tmp_path / "x.png"
    result = runner.invoke(app, ["render", *arguments, "--out", str(out)])
    assert result.exit_code == 2
    assert message in result.output
    assert not out.exists()
