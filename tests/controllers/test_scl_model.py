"""The SCL model in numpy: the projection, the reconstruction figure, the weights file."""

import io
import json
import zipfile

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.errors import ControllerError, InvalidInputError
from controllers.scl import model
from controllers.scl.model import (
    TRAINED_TASKS,
    SCLModel,
    SCLWeightsError,
    UnknownTaskModelError,
    init_layers,
    load_task_model,
    project,
    reconstruction,
    weights_path,
)

seeds = st.integers(0, 2**32 - 1)


def _q_map_and_coefficients(seed):
    """A random Q (7, 2) of full rank and a random stick input (2,)."""
    rng = np.random.default_rng(seed)
    return rng.normal(size=(7, 2)), rng.normal(size=2)


def _orthogonal_to(q_map, rng):
    """A vector orthogonal to both columns of Q."""
    v = rng.normal(size=7)
    basis, _ = np.linalg.qr(q_map)
    return v - basis @ (basis.T @ v)


@settings(max_examples=50, deadline=None)
@given(seeds)
def test_a_velocity_in_the_span_is_its_own_projection(seed):
    q_map, a = _q_map_and_coefficients(seed)
    u = q_map @ a
    np.testing.assert_allclose(project(q_map, u), u, atol=1e-10 * np.linalg.norm(u))
    np.testing.assert_allclose(reconstruction(q_map, u), 1.0, atol=1e-10)


@settings(max_examples=50, deadline=None)
@given(seeds)
def test_the_projection_keeps_the_part_in_the_span_and_drops_the_rest(seed):
    rng = np.random.default_rng(seed)
    q_map, a = _q_map_and_coefficients(seed)
    inside, outside = q_map @ a, _orthogonal_to(q_map, rng)
    u = inside + outside
    np.testing.assert_allclose(project(q_map, u), inside, atol=1e-9)
    # 1 - ||u - û|| / ||u||: what is lost is the orthogonal part.
    expected = 1.0 - np.linalg.norm(outside) / np.linalg.norm(u)
    np.testing.assert_allclose(reconstruction(q_map, u), expected, atol=1e-9)
    assert reconstruction(q_map, u) < 1.0


def test_a_velocity_orthogonal_to_the_map_reconstructs_nothing():
    rng = np.random.default_rng(0)
    q_map, _ = _q_map_and_coefficients(0)
    u = _orthogonal_to(q_map, rng)
    np.testing.assert_allclose(project(q_map, u), 0.0, atol=1e-12)
    np.testing.assert_allclose(reconstruction(q_map, u), 0.0, atol=1e-12)


def test_projection_and_reconstruction_work_on_stacks():
    rng = np.random.default_rng(1)
    q_maps, u = rng.normal(size=(5, 7, 2)), rng.normal(size=(5, 7))
    stacked = reconstruction(q_maps, u)
    assert stacked.shape == (5,)
    np.testing.assert_allclose(stacked, [reconstruction(q, v) for q, v in zip(q_maps, u, strict=True)])


def test_the_reconstruction_of_a_zero_velocity_is_refused():
    with pytest.raises(InvalidInputError, match="zero velocity"):
        reconstruction(np.ones((7, 2)), np.zeros(7))


def test_the_map_is_the_same_for_every_turn_of_a_joint():
    """sin/cos encoding: Q at an angle and at that angle plus a full turn is one map."""
    model = SCLModel.from_layers("banana", init_layers(3))
    q = np.random.default_rng(2).uniform(-np.pi, np.pi, size=7)
    for joint in (0, 2, 4, 6):
        turned = q.copy()
        turned[joint] += 2 * np.pi
        np.testing.assert_allclose(model.matrix(turned), model.matrix(q), atol=1e-12)
    assert model.matrix(q).shape == (7, 2)
    assert model.matrix(q).dtype == np.float64


def test_the_map_of_one_state_is_that_of_a_stack():
    model = SCLModel.from_layers("banana", init_layers(3))
    q = np.random.default_rng(4).uniform(-np.pi, np.pi, size=(6, 7))
    np.testing.assert_allclose(model.matrices(q)[2], model.matrix(q[2]), rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("q", [np.zeros(6), np.zeros((1, 7)), np.full(7, np.nan)])
def test_the_map_refuses_malformed_joint_angles(q):
    model = SCLModel.from_layers("banana", init_layers(3))
    with pytest.raises(InvalidInputError, match="joint angles"):
        model.matrix(q)


def test_a_random_init_is_fixed_by_its_seed():
    a, b, c = init_layers(5), init_layers(5), init_layers(6)
    assert all(np.array_equal(wa, wb) for (wa, _), (wb, _) in zip(a, b, strict=True))
    assert not np.array_equal(a[0][0], c[0][0])
    assert all(w.dtype == np.float32 for w, _ in a)


def test_save_and_load_give_the_same_model_and_digest(tmp_path):
    model = SCLModel.from_layers("cereal", init_layers(7), {"seed": 7, "episodes": 3})
    path = tmp_path / "cereal.npz"
    model.save(path)
    loaded = SCLModel.load(path)
    assert loaded.task == "cereal"
    assert loaded.meta == model.meta
    assert loaded.meta["seed"] == 7
    for (w, b), (w2, b2) in zip(model.layers, loaded.layers, strict=True):
        np.testing.assert_array_equal(w, w2)
        np.testing.assert_array_equal(b, b2)
    assert loaded.digest == model.digest
    q = np.linspace(-3.0, 3.0, 7)
    np.testing.assert_array_equal(loaded.matrix(q), model.matrix(q))
    # numpy reads it as an npz of float32 arrays and a JSON meta
    with np.load(path) as npz:
        assert npz["w0"].dtype == np.float32
        assert json.loads(str(npz["meta"][()]))["task"] == "cereal"


def test_the_digest_names_the_weights_and_the_file_follows_its_content(tmp_path):
    one = SCLModel.from_layers("banana", init_layers(1), {"seed": 1})
    again = SCLModel.from_layers("banana", init_layers(1), {"seed": 1})
    other_weights = SCLModel.from_layers("banana", init_layers(2), {"seed": 1})
    other_meta = SCLModel.from_layers("banana", init_layers(1), {"seed": 2, "date": "another day"})
    assert one.digest == again.digest == other_meta.digest  # the same map, whatever the meta says
    assert other_weights.digest != one.digest
    # one weight changed by one float32 step changes it
    (w0, b0), *rest = init_layers(1)
    nudged = w0.copy()
    nudged[3, 5] = np.nextafter(nudged[3, 5], np.float32(np.inf))
    assert SCLModel.from_layers("banana", ((nudged, b0), *rest)).digest != one.digest
    assert one.to_bytes() != other_meta.to_bytes()  # the file does keep the meta
    one.save(tmp_path / "a.npz")
    again.save(tmp_path / "b.npz")
    assert (tmp_path / "a.npz").read_bytes() == (tmp_path / "b.npz").read_bytes()


def _npz_bytes(**arrays):
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    return buffer.getvalue()


def _valid_arrays(**changes):
    arrays = {}
    for i, (weight, bias) in enumerate(init_layers(0)):
        arrays[f"w{i}"], arrays[f"b{i}"] = weight, bias
    arrays["meta"] = np.array(json.dumps({"task": "banana", "format": 1}))
    arrays.update(changes)
    return {name: value for name, value in arrays.items() if value is not None}


MALFORMED = {
    "not a zip": (b"not weights at all", "not an SCL weights file"),
    "empty": (b"", "not an SCL weights file"),
    "no meta": (_npz_bytes(**_valid_arrays(meta=None)), "no meta"),
    "meta not JSON": (_npz_bytes(**_valid_arrays(meta=np.array("{task"))), "not a valid"),
    "meta without a task": (_npz_bytes(**_valid_arrays(meta=np.array('{"format": 1}'))), "with a task"),
    "another format": (
        _npz_bytes(**_valid_arrays(meta=np.array('{"task": "banana", "format": 99}'))),
        "format is 99",
    ),
    "a layer missing": (_npz_bytes(**_valid_arrays(b2=None)), "its arrays are"),
    "a wrong shape": (_npz_bytes(**_valid_arrays(w1=np.zeros((256, 255), np.float32))), "layer 1 must be"),
    "non-finite": (_npz_bytes(**_valid_arrays(b0=np.full(256, np.nan, np.float32))), "non-finite"),
    "integers": (_npz_bytes(**_valid_arrays(b0=np.zeros(256, np.int32))), "not floating point"),
    "a pickled object": (_npz_bytes(**_valid_arrays(meta=np.array([{"task": 1}], dtype=object))), "SCL"),
}


@pytest.mark.parametrize("case", MALFORMED, ids=str)
def test_a_malformed_weights_file_is_refused_saying_why(tmp_path, case):
    content, message = MALFORMED[case]
    path = tmp_path / "bad.npz"
    path.write_bytes(content)
    with pytest.raises(SCLWeightsError, match=message) as raised:
        SCLModel.load(path)
    assert str(path) in str(raised.value)
    assert isinstance(raised.value, ControllerError)


def test_a_missing_weights_file_says_how_to_make_it(tmp_path):
    path = tmp_path / "absent.npz"
    with pytest.raises(SCLWeightsError, match="pointandgo train-scl") as raised:
        SCLModel.load(path)
    assert f"--out {path}`" in str(raised.value)  # not a task's own file: where to write it


def test_a_tasks_missing_weights_name_the_task_to_train(tmp_path, monkeypatch):
    monkeypatch.setattr(model, "WEIGHTS_DIR", tmp_path)
    for task in TRAINED_TASKS:
        with pytest.raises(SCLWeightsError) as raised:
            SCLModel.load(weights_path(task))
        # train-scl writes a task's own file by default: the task is all it needs
        assert str(raised.value).endswith(f"make them with `pointandgo train-scl --task {task}`")


def test_a_zip_of_other_files_is_refused(tmp_path):
    path = tmp_path / "other.npz"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("readme.txt", "hello")
    with pytest.raises(SCLWeightsError, match="no meta"):
        SCLModel.load(path)


def test_arrays_of_the_wrong_shape_are_refused_when_building_a_model():
    layers = list(init_layers(0))
    layers[2] = (np.zeros((256, 12), np.float32), np.zeros(12, np.float32))
    with pytest.raises(SCLWeightsError, match="layer 2"):
        SCLModel.from_layers("banana", tuple(layers))


def test_an_unknown_task_names_the_tasks_with_weights():
    with pytest.raises(UnknownTaskModelError, match="banana, cereal, cabinet") as raised:
        load_task_model("rotation")
    assert isinstance(raised.value, ControllerError)


def test_each_task_has_its_weights_file_path():
    assert [weights_path(task).name for task in TRAINED_TASKS] == ["banana.npz", "cereal.npz", "cabinet.npz"]
    assert len({weights_path(task).parent for task in TRAINED_TASKS}) == 1
