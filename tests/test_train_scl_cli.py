"""`pointandgo train-scl`: a tiny run on real demonstrations, and what it refuses."""

import sys

import numpy as np
import pytest
from typer.testing import CliRunner

from controllers.scl.model import SCLModel
from server.cli import app

runner = CliRunner()


def test_a_tiny_run_trains_on_real_demonstrations_and_writes_the_weights(tmp_path):
    out = tmp_path / "banana.npz"
    result = runner.invoke(
        app,
        [
            "train-scl",
            "--task",
            "banana",
            "--episodes",
            "2",
            "--epochs",
            "1",
            "--seed",
            "3",
            "--out",
            str(out),
        ],
    )
    assert result.exit_code == 0, result.output
    model = SCLModel.load(out)
    assert model.task == "banana"
    meta = model.meta
    assert (meta["episodes"], meta["epochs"], meta["seed"]) == (2, 1, 3)
    assert meta["demonstration_seeds"] == [0, 2]
    # two demonstrations: one to train on, one held out, unless one failed (then it says so)
    assert len(meta["held_out_seeds"]) == 1
    assert meta["versions"]["jax"] != "absent"
    assert np.isfinite(meta["train_loss_rad_s"])
    assert meta["train_loss_rad_s"] > 0
    assert meta["held_out_reconstruction"] <= 1.0
    assert "held-out reconstruction" in result.stdout
    assert f"sha256 {model.digest[:12]}" in result.stdout  # the digest a trial records


BAD = {
    "unknown task": (["--task", "sandwich"], "banana, cereal, cabinet"),
    "one episode": (["--task", "banana", "--episodes", "1"], "--episodes must be 2 or more"),
    "no epoch": (["--task", "banana", "--epochs", "0"], "--epochs must be 1 or more"),
    "negative seed": (["--task", "banana", "--seed", "-1"], "--seed must be 0 or more"),
    "not an npz": (["--task", "banana", "--out", "{tmp}/weights.txt"], "must be an .npz"),
    "no such folder": (["--task", "banana", "--out", "{tmp}/absent/weights.npz"], "does not exist"),
}


@pytest.mark.parametrize("case", BAD, ids=str)
def test_bad_input_is_refused_and_nothing_is_written(tmp_path, case):
    arguments, message = BAD[case]
    arguments = [argument.format(tmp=tmp_path) for argument in arguments]
    if "--out" not in arguments:
        arguments += ["--out", str(tmp_path / "weights.npz")]
    result = runner.invoke(app, ["train-scl", *arguments])
    assert result.exit_code == 2
    assert message in result.output
    assert list(tmp_path.rglob("*")) == []


def test_without_jax_it_says_how_to_install_it(tmp_path, monkeypatch):
    monkeypatch.delitem(sys.modules, "controllers.scl.training", raising=False)
    monkeypatch.setitem(sys.modules, "jax", None)  # import jax fails, as when it is not installed
    out = tmp_path / "banana.npz"
    result = runner.invoke(app, ["train-scl", "--task", "banana", "--episodes", "2", "--out", str(out)])
    assert result.exit_code == 2
    assert "pip install 'pointandgo[train]'" in result.output
    assert not out.exists()
