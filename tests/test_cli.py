"""The `pointandgo` command line."""

import subprocess
import sys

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


def test_render_draws_a_systems_frames(tmp_path):
    pictures = {}
    for frames in (None, "png"):
        out = tmp_path / f"{frames}.png"
        arguments = ["render", "--scene", "rotation", "--camera", "gripper_view", "--out", str(out)]
        arguments += ["--width", "320", "--height", "200"] + (["--frames", frames] if frames else [])
        assert runner.invoke(app, arguments).exit_code == 0
        pictures[frames] = np.asarray(Image.open(out)).astype(int)
    changed = np.abs(pictures["png"] - pictures[None]).sum(axis=2) > 60
    assert changed.mean() > 0.002, "the arrows are in the picture"
    # x2, z3 and y3 are drawn red, blue and green
    drawn = pictures["png"][changed]
    assert np.any(drawn[:, 0] > drawn[:, 1] + 80)
    assert np.any(drawn[:, 1] > drawn[:, 0] + 80)
    assert np.any(drawn[:, 2] > drawn[:, 0] + 80)


def test_render_draws_the_views_cues_in_a_palette(tmp_path):
    """--cues: the jaw line (light blue, JAW_COLORS) and the drop line, as the live view
    draws them; --colors: a palette picture."""
    pictures = {}
    for cues in (False, True):
        out = tmp_path / f"{cues}.png"
        arguments = ["render", "--scene", "practice", "--camera", "gripper_view", "--seed", "3"]
        arguments += ["--width", "320", "--height", "200", "--colors", "256", "--out", str(out)]
        assert runner.invoke(app, arguments + (["--cues"] if cues else [])).exit_code == 0
        image = Image.open(out)
        assert image.mode == "P"
        pictures[cues] = np.asarray(image.convert("RGB")).astype(int)
    changed = np.abs(pictures[True] - pictures[False]).sum(axis=2) > 60
    drawn = pictures[True][changed]
    light_blue = (drawn[:, 2] > drawn[:, 0] + 60) & (drawn[:, 1] > drawn[:, 0] + 40)
    assert light_blue.sum() >= 10, "the jaw line is in the picture"


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["--scene", "kitchen"], "valid scenes: banana, cereal, cabinet, rotation, translation"),
        (["--scene", "banana", "--frames", "pgn"], "valid systems: cartesian, png, png-vel, scl"),
        (["--scene", "rotation", "--frames", "scl"], "only in the scenes banana, cereal, cabinet, practice"),
        (["--scene", "banana", "--camera", "top"], "valid cameras: user_view, gripper_view"),
        (["--scene", "banana", "--width", "5000"], "outside 1x1 ... 1280x800"),
    ],
)
def test_render_refuses_bad_input_and_writes_nothing(tmp_path, arguments, message):
    out = tmp_path / "x.png"
    result = runner.invoke(app, ["render", *arguments, "--out", str(out)])
    assert result.exit_code == 2
    assert message in result.output
    assert not out.exists()


def test_the_help_lists_every_command_and_each_has_its_own_help():
    listed = runner.invoke(app, ["--help"])
    assert listed.exit_code == 0
    expected = {"serve", "bot", "pilot", "study", "admin", "db", "export", "analyze", "render", "drive"}
    rows = [line.split() for line in listed.stdout.splitlines()]
    assert expected <= {row[1] for row in rows if len(row) > 1 and row[0] == "│"}
    for command in expected:
        helped = runner.invoke(app, [command, "--help"], prog_name="pointandgo")
        assert helped.exit_code == 0, (command, helped.output)
        assert f"Usage: pointandgo {command} " in " ".join(helped.stdout.split())
    unknown = runner.invoke(app, ["nosuch"])
    assert unknown.exit_code == 2
    assert "No such command 'nosuch'." in unknown.output
    typo = runner.invoke(app, ["rendr"])
    assert typo.exit_code == 2
    assert "No such command 'rendr'. Did you mean 'render'?" in " ".join(typo.output.split())


LOADED = (
    "import sys\n"
    "from server.cli import app\n"
    "sys.argv = ['pointandgo', *sys.argv[1:], '--help']\n"
    "try:\n    app()\nexcept SystemExit:\n    pass\n"
    "{imports}\n"
    "print(sorted(m for m in {modules!r} if m in sys.modules))"
)


@pytest.mark.parametrize(
    ("command", "imports", "not_loaded"),
    [
        # A simulated participant: a client of the server, its own process (many at once).
        (
            ["bot"],
            "from server.bot.client import Api\nfrom server.bot.participant import SimulatedParticipant",
            ("sqlalchemy", "pandas", "fastapi", "alembic"),
        ),
        # The database's commands: no physics, no statistics.
        (["db", "upgrade"], "from study.storage.database import upgrade", ("mujoco", "pinocchio", "pandas")),
    ],
)
def test_a_command_loads_only_what_it_runs_on(command, imports, not_loaded):
    """Each command's module is imported when it runs (server/cli.py COMMAND_MODULES):
    a process started for one command pays for no other's libraries."""
    probe = LOADED.format(imports=imports, modules=not_loaded)
    run = [sys.executable, "-c", probe, *command]
    loaded = subprocess.run(run, capture_output=True, text=True, check=True)
    assert loaded.stdout.strip().splitlines()[-1] == "[]"
