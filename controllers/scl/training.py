"""Training of the SCL network with JAX and optax (``pip install 'pointandgo[train]'``).

Only ``pointandgo train-scl``, the benchmark and the tests import this module:
the app runs the trained weights with numpy (:mod:`controllers.scl.model`).

The data are scripted demonstrations of a task (``controllers.policies``): at
every control tick the measured joint angles q and the joint velocity u sent.
The loss is SCL's: project u on the span of Q(q), a* = pinv(Q) u, û = Q a*,
and minimise the mean of ||u - û|| (Przystupa et al., ICRA 2023). The held-out
set is made of whole demonstrations, never seen in training.
"""

from __future__ import annotations

import functools
import platform
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from importlib import metadata
from typing import TYPE_CHECKING, Any, Protocol

import jax
import jax.numpy as jnp
import numpy as np
import optax

from controllers.errors import InvalidInputError
from controllers.scl.model import (
    N_AXES,
    N_JOINTS,
    TRAINED_TASKS,
    Layer,
    SCLModel,
    init_layers,
    project,
    reconstruction,
)

if TYPE_CHECKING:
    from controllers.policies import Demonstration

BATCH_SIZE = 256
"""Samples per Adam step (the reference implementation's)."""
LEARNING_RATE = 1e-3
"""Adam's step size (the reference implementation's)."""
EPOCHS = 50
"""Passes over the training set (the reference implementation's: about 50)."""
HELD_OUT_FRACTION = 0.2
"""Share of the successful demonstrations kept out of training (at least one)."""
MIN_SPEED_RAD_S = 1e-3
"""Ticks whose joint-velocity norm is below this have no direction to learn or to
reconstruct (the arm at rest, the gripper closing): left out of the data."""
RIDGE = 1e-6
"""The projection's 2 x 2 normal equations get this share of trace(QᵀQ) on their
diagonal, so that a Q with two nearly parallel columns stays solvable; relative to
Q's scale, it changes û by about that share."""
_NORM_EPS = 1e-12
"""Inside the square root of ||u - û||, whose gradient at 0 is undefined [(rad/s)²]."""

Params = list[tuple[jax.Array, jax.Array]]


class Recording(Protocol):
    """What training reads of a demonstration (``controllers.policies.Demonstration``)."""

    @property
    def seed(self) -> int: ...
    @property
    def q(self) -> np.ndarray: ...
    @property
    def qd(self) -> np.ndarray: ...
    @property
    def success(self) -> bool: ...


@dataclass(frozen=True, eq=False)
class Dataset:
    """The ticks of a task's successful demonstrations: states, velocities, which demonstration."""

    task: str
    q_rad: np.ndarray
    """(n, 7) measured joint angles, float32."""
    u_rad_s: np.ndarray
    """(n, 7) joint velocity commanded at that tick, float32."""
    demo: np.ndarray
    """(n,) index into :attr:`seeds` of each tick's demonstration."""
    seeds: tuple[int, ...]
    """The successful demonstrations' seeds."""
    failed: tuple[int, ...] = ()
    """Seeds of the demonstrations that failed the task (not in the data)."""

    def __len__(self) -> int:
        return len(self.demo)

    def subset(self, demos: Sequence[int]) -> Dataset:
        """The ticks of some demonstrations (indices into :attr:`seeds`)."""
        keep = np.isin(self.demo, demos)
        renumber = np.full(len(self.seeds), -1)
        renumber[list(demos)] = np.arange(len(demos))
        return Dataset(
            self.task,
            self.q_rad[keep],
            self.u_rad_s[keep],
            renumber[self.demo[keep]],
            tuple(self.seeds[i] for i in demos),
        )


def dataset_from(task: str, recordings: Sequence[Recording]) -> Dataset:
    """The dataset of some demonstrations: the successful ones' moving ticks."""
    qs: list[np.ndarray] = []
    us: list[np.ndarray] = []
    demos: list[np.ndarray] = []
    seeds: list[int] = []
    failed: list[int] = []
    for recording in recordings:
        if not recording.success:
            failed.append(recording.seed)
            continue
        moving = np.linalg.norm(recording.qd, axis=1) >= MIN_SPEED_RAD_S
        qs.append(recording.q[moving])
        us.append(recording.qd[moving])
        demos.append(np.full(int(moving.sum()), len(seeds)))
        seeds.append(recording.seed)
    if not seeds:
        return Dataset(task, np.zeros((0, N_JOINTS), np.float32), np.zeros((0, N_JOINTS), np.float32),
                       np.zeros(0, np.int64), (), tuple(failed))  # fmt: skip
    return Dataset(
        task,
        np.concatenate(qs).astype(np.float32),
        np.concatenate(us).astype(np.float32),
        np.concatenate(demos),
        tuple(seeds),
        tuple(failed),
    )


def build_dataset(
    task: str, seeds: Sequence[int], progress: Callable[[Demonstration], None] | None = None
) -> Dataset:
    """Run the task's scripted demonstration for every seed; ``progress`` hears of each one."""
    from controllers.policies import demonstrate

    if task not in TRAINED_TASKS:
        raise InvalidInputError(f"unknown task {task!r}; SCL trains on: {', '.join(TRAINED_TASKS)}")
    recordings = []
    for seed in seeds:
        recording = demonstrate(task, seed)
        recordings.append(recording)
        if progress is not None:
            progress(recording)
    return dataset_from(task, recordings)


def split(dataset: Dataset, seed: int, fraction: float = HELD_OUT_FRACTION) -> tuple[Dataset, Dataset]:
    """(training, held out): whole demonstrations, the held-out ones drawn with the seed."""
    n = len(dataset.seeds)
    if n < 2:
        raise InvalidInputError(
            f"{n} successful demonstration(s) of {dataset.task}: training and held-out sets need 2 or more"
        )
    n_held = min(n - 1, max(1, round(fraction * n)))
    held = sorted(np.random.default_rng(seed).permutation(n)[:n_held].tolist())
    kept = [i for i in range(n) if i not in held]
    return dataset.subset(kept), dataset.subset(held)


def to_params(layers: Sequence[Layer]) -> Params:
    return [(jnp.asarray(w), jnp.asarray(b)) for w, b in layers]


def to_layers(params: Params) -> tuple[Layer, ...]:
    return tuple((np.asarray(w, dtype=np.float32), np.asarray(b, dtype=np.float32)) for w, b in params)


def matrices(params: Params, q_rad: jax.Array) -> jax.Array:
    """The network in JAX: joint angles (n, 7) [rad] -> Q (n, 7, 2) (as ``SCLModel.matrices``)."""
    h = jnp.concatenate([jnp.sin(q_rad), jnp.cos(q_rad)], axis=-1)
    for w, b in params[:-1]:
        h = jnp.tanh(h @ w + b)
    w, b = params[-1]
    return (h @ w + b).reshape(-1, N_JOINTS, N_AXES)


def residual(q_map: jax.Array, u: jax.Array) -> jax.Array:
    """u - û for Q (n, 7, 2) and u (n, 7), with a* = pinv(Q) u from the 2 x 2 normal equations."""
    c0, c1 = q_map[..., 0], q_map[..., 1]
    g00, g01, g11 = (c0 * c0).sum(-1), (c0 * c1).sum(-1), (c1 * c1).sum(-1)
    ridge = RIDGE * (g00 + g11) + 1e-30
    g00, g11 = g00 + ridge, g11 + ridge
    r0, r1 = (c0 * u).sum(-1), (c1 * u).sum(-1)
    det = g00 * g11 - g01 * g01
    a0, a1 = (g11 * r0 - g01 * r1) / det, (g00 * r1 - g01 * r0) / det
    return u - (c0 * a0[..., None] + c1 * a1[..., None])


def loss(params: Params, q_rad: jax.Array, u: jax.Array) -> jax.Array:
    """SCL's loss: the mean of ||u - û|| [rad/s] over the samples."""
    r = residual(matrices(params, q_rad), u)
    return jnp.sqrt((r * r).sum(-1) + _NORM_EPS).mean()


EVAL_CHUNK = 4096
"""Samples per call of the held-out evaluation: one shape, compiled once per process."""


@functools.partial(jax.jit, static_argnames=("learning_rate",))
def _step(
    params: Params, state: Any, q_rad: jax.Array, u: jax.Array, *, learning_rate: float
) -> tuple[Params, Any, jax.Array]:
    """One Adam step on a batch; compiled once per batch shape and rate, for every run."""
    optimizer = optax.adam(learning_rate)
    value, grads = jax.value_and_grad(loss)(params, q_rad, u)
    updates, state = optimizer.update(grads, state, params)
    return optax.apply_updates(params, updates), state, value


@jax.jit
def _residual_norms(params: Params, q_rad: jax.Array, u: jax.Array) -> jax.Array:
    r = residual(matrices(params, q_rad), u)
    return jnp.sqrt((r * r).sum(-1) + _NORM_EPS)


def _mean_loss(params: Params, q_rad: np.ndarray, u: np.ndarray) -> float:
    """The loss over a whole set, in chunks of one shape (the last one padded with u = 0)."""
    n = len(q_rad)
    padded = -(-n // EVAL_CHUNK) * EVAL_CHUNK
    q_rad = np.concatenate([q_rad, np.zeros((padded - n, N_JOINTS), np.float32)])
    u = np.concatenate([u, np.zeros((padded - n, N_JOINTS), np.float32)])
    norms = [
        _residual_norms(params, q_rad[i : i + EVAL_CHUNK], u[i : i + EVAL_CHUNK])
        for i in range(0, padded, EVAL_CHUNK)
    ]
    return float(jnp.concatenate(norms)[:n].mean())


@dataclass(frozen=True, eq=False)
class Training:
    """What :func:`train` made: the weights and, per epoch, the loss [rad/s] over the
    epoch's batches (the weights changing as they go) and on the held-out set after it."""

    layers: tuple[Layer, ...]
    train_loss: list[float]
    held_out_loss: list[float]
    seconds: float


def train(
    train_set: Dataset,
    held_out: Dataset,
    *,
    epochs: int = EPOCHS,
    seed: int = 0,
    batch_size: int = BATCH_SIZE,
    learning_rate: float = LEARNING_RATE,
    on_epoch: Callable[[int, float, float], None] | None = None,
) -> Training:
    """Adam on SCL's loss from the seed's initial weights, the samples shuffled by the
    same seed every epoch. ``on_epoch(epoch, train_loss, held_out_loss)`` after each.
    On the CPU the same data and seed give the same weights, bit for bit."""
    if epochs < 1 or batch_size < 1 or not learning_rate > 0:
        raise InvalidInputError("epochs and batch size must be >= 1 and the learning rate > 0")
    if len(train_set) == 0 or len(held_out) == 0:
        raise InvalidInputError("training and held-out sets must both have samples")
    started = time.perf_counter()
    params = to_params(init_layers(seed))
    state = optax.adam(learning_rate).init(params)
    q_train, u_train = jnp.asarray(train_set.q_rad), jnp.asarray(train_set.u_rad_s)
    rng = np.random.default_rng(seed)
    per_batch = min(batch_size, len(train_set))
    n_batches = len(train_set) // per_batch
    train_loss, held_out_loss = [], []
    for epoch in range(1, epochs + 1):
        # Whole batches only, drawn anew each epoch: the few samples left over (fewer
        # than a batch) are others each epoch, and every step has one shape to compile.
        order = jnp.asarray(rng.permutation(len(train_set))[: n_batches * per_batch])
        q_batches = q_train[order].reshape(n_batches, per_batch, N_JOINTS)
        u_batches = u_train[order].reshape(n_batches, per_batch, N_JOINTS)
        values = []
        for k in range(n_batches):
            params, state, value = _step(
                params, state, q_batches[k], u_batches[k], learning_rate=learning_rate
            )
            values.append(value)
        train_loss.append(float(jnp.stack(values).mean()))
        held_out_loss.append(_mean_loss(params, held_out.q_rad, held_out.u_rad_s))
        if on_epoch is not None:
            on_epoch(epoch, train_loss[-1], held_out_loss[-1])
    return Training(to_layers(params), train_loss, held_out_loss, time.perf_counter() - started)


def demo_reconstruction(model: SCLModel, dataset: Dataset) -> np.ndarray:
    """Per demonstration of the dataset (in :attr:`Dataset.seeds` order), the mean over
    its ticks of 1 - ||u - û|| / ||u|| with the model's Q (numpy, as the app runs it)."""
    per_tick = reconstruction(model.matrices(dataset.q_rad), dataset.u_rad_s)
    return np.array([per_tick[dataset.demo == i].mean() for i in range(len(dataset.seeds))])


def mean_residual(model: SCLModel, dataset: Dataset) -> float:
    """SCL's loss computed as the app's numpy model sees it: the mean of ||u - Q pinv(Q) u|| [rad/s]."""
    u = dataset.u_rad_s.astype(np.float64)
    return float(np.linalg.norm(u - project(model.matrices(dataset.q_rad), u), axis=1).mean())


def versions() -> dict[str, str]:
    """The versions of what made the weights (Python, numpy, JAX, optax, the simulator)."""
    found = {"python": platform.python_version()}
    for package in ("numpy", "jax", "jaxlib", "optax", "mujoco", "pin"):
        try:
            found[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            found[package] = "absent"
    return found


@dataclass(frozen=True, eq=False)
class Fitted:
    """A task's model trained from its demonstrations, with what it was made from."""

    model: SCLModel
    train_set: Dataset
    held_out: Dataset
    training: Training
    held_out_reconstruction: np.ndarray
    """Per held-out demonstration, the mean 1 - ||u - û|| / ||u||."""


def fit(
    task: str,
    *,
    episodes: int,
    epochs: int = EPOCHS,
    seed: int = 0,
    progress: Callable[[Demonstration], None] | None = None,
    on_epoch: Callable[[int, float, float], None] | None = None,
) -> Fitted:
    """Demonstrations with seeds 0 .. episodes - 1; the held-out split and the weights'
    init drawn from ``seed``; training; the model with its meta (what made it)."""
    if episodes < 2:
        raise InvalidInputError(f"episodes must be 2 or more (training and held-out), got {episodes}")
    if epochs < 1:
        raise InvalidInputError(f"epochs must be 1 or more, got {epochs}")
    started = time.perf_counter()
    dataset = build_dataset(task, range(episodes), progress)
    demonstrations_s = time.perf_counter() - started
    train_set, held_out = split(dataset, seed)
    training = train(train_set, held_out, epochs=epochs, seed=seed, on_epoch=on_epoch)
    trained = SCLModel.from_layers(task, training.layers)
    scores = demo_reconstruction(trained, held_out)
    meta = {
        "seed": seed,
        "episodes": episodes,
        "demonstration_seeds": [0, episodes],
        "failed_seeds": list(dataset.failed),
        "held_out_seeds": list(held_out.seeds),
        "train_samples": len(train_set),
        "held_out_samples": len(held_out),
        "min_speed_rad_s": MIN_SPEED_RAD_S,
        "epochs": epochs,
        "batch_size": BATCH_SIZE,
        "learning_rate": LEARNING_RATE,
        "train_loss_rad_s": mean_residual(trained, train_set),
        "held_out_loss_rad_s": mean_residual(trained, held_out),
        "held_out_reconstruction": float(scores.mean()),
        "demonstrations_s": round(demonstrations_s, 1),
        "training_s": round(training.seconds, 1),
        "versions": versions(),
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
    }
    return Fitted(SCLModel.from_layers(task, training.layers, meta), train_set, held_out, training, scores)
