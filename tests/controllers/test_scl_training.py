"""SCL's training in JAX: its loss, that it learns, that it is deterministic, and
that the app's numpy network is the one trained."""

from dataclasses import dataclass

import jax.numpy as jnp
import numpy as np
import pytest

from controllers.errors import InvalidInputError
from controllers.scl import training
from controllers.scl.model import SCLModel, encode, init_layers, project


@dataclass(frozen=True)
class Synthetic:
    """A demonstration made up from a known smooth map: u = Q_true(q) a."""

    seed: int
    q: np.ndarray
    qd: np.ndarray
    success: bool = True


MIXING = np.random.default_rng(0).normal(size=(14, 14)) / 3.0


def true_map(q_rad):
    """A smooth Q field (n, 7, 2) of the joint angles, continuous across ±π."""
    return np.tanh(encode(q_rad) @ MIXING).reshape(-1, 7, 2)


def synthetic(seed, ticks=300, success=True):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, size=(ticks, 7))
    a = rng.normal(size=(ticks, 2))
    return Synthetic(seed, q, np.einsum("nij,nj->ni", true_map(q), a), success)


@pytest.fixture(scope="module")
def dataset():
    return training.dataset_from("banana", [synthetic(seed) for seed in range(6)])


def test_the_loss_is_zero_for_velocities_in_the_span_of_q():
    params = training.to_params(init_layers(1))
    q = jnp.asarray(np.random.default_rng(2).uniform(-3, 3, size=(64, 7)), dtype=jnp.float32)
    q_map = training.matrices(params, q)
    a = jnp.asarray(np.random.default_rng(3).normal(size=(64, 2)), dtype=jnp.float32)
    u = jnp.einsum("nij,nj->ni", q_map, a)
    residual = training.residual(q_map, u)
    # float32 arithmetic and the relative ridge of 1e-6: zero to about 1e-5 of ||u||
    assert float(jnp.max(jnp.linalg.norm(residual, axis=1) / jnp.linalg.norm(u, axis=1))) < 1e-4
    assert float(training.loss(params, q, u)) < 1e-4 * float(jnp.linalg.norm(u, axis=1).mean())


def test_the_loss_is_the_projection_residual_outside_the_span():
    """Against numpy's Q pinv(Q) u, for velocities not in the span."""
    params = training.to_params(init_layers(1))
    rng = np.random.default_rng(4)
    q = rng.uniform(-3, 3, size=(64, 7)).astype(np.float32)
    u = rng.normal(size=(64, 7)).astype(np.float32)
    q_map = np.asarray(training.matrices(params, jnp.asarray(q)), dtype=np.float64)
    expected = np.linalg.norm(u - project(q_map, u), axis=1).mean()
    assert expected > 0.5
    np.testing.assert_allclose(
        float(training.loss(params, jnp.asarray(q), jnp.asarray(u))), expected, rtol=1e-4
    )


def test_the_numpy_network_is_the_jax_one():
    layers = init_layers(8)
    q = np.random.default_rng(9).uniform(-2 * np.pi, 2 * np.pi, size=(50, 7))
    from_jax = np.asarray(training.matrices(training.to_params(layers), jnp.asarray(q, dtype=jnp.float32)))
    from_numpy = SCLModel.from_layers("banana", layers).matrices(q)
    # float32 in JAX, float64 in numpy from the same float32 weights
    np.testing.assert_allclose(from_numpy, from_jax, rtol=1e-4, atol=1e-5)


def test_training_on_a_known_map_lowers_the_loss_and_reconstructs_it(dataset):
    train_set, held_out = training.split(dataset, seed=0)
    start = training.loss(
        training.to_params(init_layers(0)), jnp.asarray(held_out.q_rad), jnp.asarray(held_out.u_rad_s)
    )
    result = training.train(train_set, held_out, epochs=20, seed=0, batch_size=256)
    assert len(result.train_loss) == len(result.held_out_loss) == 20
    assert result.train_loss[-1] < 0.5 * float(start)
    assert result.held_out_loss[-1] < 0.5 * float(start)
    model = SCLModel.from_layers("banana", result.layers)
    before = training.demo_reconstruction(SCLModel.from_layers("banana", init_layers(0)), held_out)
    after = training.demo_reconstruction(model, held_out)
    assert after.shape == (len(held_out.seeds),)
    assert np.all(after > before)


def test_training_is_deterministic_with_a_seed(dataset):
    train_set, held_out = training.split(dataset, seed=1)
    runs = [training.train(train_set, held_out, epochs=2, seed=s, batch_size=256) for s in (5, 5, 6)]
    for (w, b), (w2, b2) in zip(runs[0].layers, runs[1].layers, strict=True):
        np.testing.assert_array_equal(w, w2)
        np.testing.assert_array_equal(b, b2)
    assert runs[0].train_loss == runs[1].train_loss
    assert not np.array_equal(runs[0].layers[0][0], runs[2].layers[0][0])


def test_the_held_out_set_is_whole_demonstrations(dataset):
    train_set, held_out = training.split(dataset, seed=0)
    assert set(train_set.seeds).isdisjoint(held_out.seeds)
    assert sorted(train_set.seeds + held_out.seeds) == sorted(dataset.seeds)
    assert len(train_set) + len(held_out) == len(dataset)
    assert len(held_out.seeds) == round(training.HELD_OUT_FRACTION * len(dataset.seeds))
    # every held-out tick belongs to a held-out demonstration, with its states
    original = {seed: dataset.q_rad[dataset.demo == i] for i, seed in enumerate(dataset.seeds)}
    for i, seed in enumerate(held_out.seeds):
        np.testing.assert_array_equal(held_out.q_rad[held_out.demo == i], original[seed])


def test_failed_demonstrations_and_still_ticks_are_left_out():
    moving = synthetic(0, ticks=20)
    qd = moving.qd.copy()
    qd[:5] = 0.0
    with_rest = Synthetic(0, moving.q, qd)
    data = training.dataset_from("banana", [with_rest, synthetic(1, success=False), synthetic(2, ticks=10)])
    assert data.seeds == (0, 2)
    assert data.failed == (1,)
    assert len(data) == 15 + 10
    assert np.all(np.linalg.norm(data.u_rad_s, axis=1) >= training.MIN_SPEED_RAD_S)


def test_one_successful_demonstration_cannot_be_split():
    data = training.dataset_from("banana", [synthetic(0), synthetic(1, success=False)])
    with pytest.raises(InvalidInputError, match="1 successful demonstration"):
        training.split(data, seed=0)


def test_bad_training_settings_are_refused(dataset):
    train_set, held_out = training.split(dataset, seed=0)
    with pytest.raises(InvalidInputError, match="epochs"):
        training.train(train_set, held_out, epochs=0)
    with pytest.raises(InvalidInputError, match="episodes must be 2"):
        training.fit("banana", episodes=1)


def test_an_unknown_task_is_refused_before_any_demonstration():
    with pytest.raises(InvalidInputError, match="banana, cereal, cabinet"):
        training.build_dataset("sandwich", [0])
