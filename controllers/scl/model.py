"""The SCL network in numpy: joint angles in, the 7 x 2 matrix Q(s) out.

State-Conditioned Linear Maps (Przystupa et al., ICRA 2023): for the arm's
state s, an MLP gives Q(s), and a 2-D stick a commands q̇ = Q(s) a. Training
(``controllers.scl.training``, JAX) writes the weights this module reads; the
app runs them here with numpy alone, at every control tick.

Weights file: a zip of ``.npy`` entries (what ``numpy.load`` reads as an
``.npz``), compressed, float32 ``w0 b0 w1 b1 w2 b2`` and ``meta``, a JSON
object (task, seed, data, losses, library versions, date). Its entries carry a
fixed timestamp, so the same weights and meta make the same bytes. The digest
is of the weights alone (their shapes and float32 bytes): it names the map a
trial ran, so a retraining that gives the same weights on another day keeps it.
"""

from __future__ import annotations

import functools
import hashlib
import io
import json
import math
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from controllers.errors import ControllerError, InvalidInputError, UnknownNameError

WEIGHTS_DIR = Path(__file__).parent / "weights"
"""The committed weights, one file per task."""

TRAINED_TASKS: tuple[str, ...] = ("banana", "cereal", "cabinet")
"""The user study's tasks (the paper's): one model each."""

N_JOINTS = 7
"""The Kinova Gen3's joints."""
N_AXES = 2
"""The stick's two axes (x, y) that Q maps."""
N_INPUTS = 2 * N_JOINTS
"""sin and cos of every joint angle (see :func:`encode`)."""
HIDDEN = (256, 256)
"""Two hidden layers of 256 tanh units: the reference implementation's network."""
FORMAT = 1
"""Version of the weights file's layout (``meta["format"]``)."""
DIGEST_METHOD = "weights-sha256-v1"
"""The name of how :func:`weights_digest` computes a digest: SHA-256 over each layer's
weight then bias, each as the ``repr`` of its shape then its little-endian float32
bytes. A trial records it beside the digest; a new method gets a new name, so that
a digest is only ever compared with one computed the same way."""

Layer = tuple[np.ndarray, np.ndarray]
"""A dense layer's weights (in, out) and bias (out,)."""

_LAYER_SHAPES = tuple(zip((N_INPUTS, *HIDDEN), (*HIDDEN, N_JOINTS * N_AXES), strict=True))
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)
"""Every entry's timestamp: the zip format's earliest, so that the bytes depend on the content only."""


class SCLWeightsError(ControllerError):
    """A weights file that is missing or not a valid SCL weights file."""


class UnknownTaskModelError(UnknownNameError):
    kind, plural = "task for SCL", "tasks with SCL weights"


def weights_path(task: str) -> Path:
    """The committed weights file of a task (it may not exist yet)."""
    return WEIGHTS_DIR / f"{task}.npz"


def encode(q_rad: np.ndarray) -> np.ndarray:
    """The network's input for joint angles (..., 7) [rad]: (..., 14), sin then cos.

    Joints 1, 3, 5 and 7 of the Gen3 turn without end, and the start noise gives
    joint 7 any angle: as raw angles, the same pose at +π and -π would be two
    inputs far apart, and a wrap of the measured angle a jump of the map. sin and
    cos are the same for every turn of a joint and smooth across ±π. The limited
    joints (2, 4, 6) stay within (-π, π), where sin and cos together still tell
    every angle apart, so one encoding serves all seven.
    """
    return np.concatenate([np.sin(q_rad), np.cos(q_rad)], axis=-1)


def init_layers(seed: int) -> tuple[Layer, ...]:
    """Random weights (Glorot uniform, zero biases), float32, from a seed: training's start."""
    rng = np.random.default_rng(seed)
    layers = []
    for n_in, n_out in _LAYER_SHAPES:
        limit = math.sqrt(6.0 / (n_in + n_out))
        weight = rng.uniform(-limit, limit, size=(n_in, n_out)).astype(np.float32)
        layers.append((weight, np.zeros(n_out, dtype=np.float32)))
    return tuple(layers)


@dataclass(frozen=True, eq=False)
class SCLModel:
    """One task's trained map Q(s). Build with :meth:`load` or :meth:`from_layers`."""

    task: str
    layers: tuple[Layer, ...]
    """float32, as stored; :meth:`matrices` computes in float64."""
    meta: dict[str, Any]
    digest: str
    """SHA-256 (hex) of the weights: each layer's shapes and float32 bytes, in order
    (:func:`weights_digest`); the meta (dates, timings) is not part of it."""

    @classmethod
    def from_layers(
        cls, task: str, layers: tuple[Layer, ...], meta: dict[str, Any] | None = None
    ) -> SCLModel:
        """A model from weight arrays (a random init: ``from_layers(task, init_layers(seed))``)."""
        checked = _check_layers(layers)
        meta = {**(meta or {}), "task": task, "format": FORMAT}
        _json_meta(meta)
        return cls(task=task, layers=checked, meta=meta, digest=weights_digest(checked))

    @classmethod
    def load(cls, path: Path) -> SCLModel:
        """Read a weights file; :class:`SCLWeightsError` says what is wrong with it."""
        try:
            data = path.read_bytes()
        except FileNotFoundError:
            raise SCLWeightsError(
                f"no SCL weights at {path}; make them with `{_train_command(path)}`"
            ) from None
        except OSError as error:
            raise SCLWeightsError(f"cannot read SCL weights {path}: {error}") from None
        try:
            with np.load(io.BytesIO(data), allow_pickle=False) as npz:
                arrays = {name: npz[name] for name in npz.files}
        except (ValueError, OSError, EOFError, zipfile.BadZipFile) as error:
            raise SCLWeightsError(f"{path} is not an SCL weights file (.npz): {error}") from None
        try:
            meta = json.loads(str(arrays.pop("meta")[()]))
            if not isinstance(meta, dict) or not isinstance(meta.get("task"), str):
                raise SCLWeightsError("its meta is not a JSON object with a task")
            if meta.get("format") != FORMAT:
                raise SCLWeightsError(f"its format is {meta.get('format')!r}, this version reads {FORMAT}")
            expected = {f"{kind}{i}" for i in range(len(_LAYER_SHAPES)) for kind in "wb"}
            if set(arrays) != expected:
                raise SCLWeightsError(f"its arrays are {sorted(arrays)}, expected {sorted(expected)}")
            layers = tuple((arrays[f"w{i}"], arrays[f"b{i}"]) for i in range(len(_LAYER_SHAPES)))
            checked = _check_layers(layers)
        except KeyError:
            raise SCLWeightsError(f"{path} is not an SCL weights file: it has no meta entry") from None
        except (SCLWeightsError, ValueError) as error:
            raise SCLWeightsError(f"{path} is not a valid SCL weights file: {error}") from None
        return cls(task=meta["task"], layers=checked, meta=meta, digest=weights_digest(checked))

    def to_bytes(self) -> bytes:
        """The weights file's bytes: the same for the same weights and meta."""
        buffer = io.BytesIO()
        entries: dict[str, np.ndarray] = {"meta": np.array(_json_meta(self.meta))}
        for i, (weight, bias) in enumerate(self.layers):
            entries[f"w{i}"], entries[f"b{i}"] = weight, bias
        with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as archive:
            for name, array in entries.items():
                info = zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_DATE)
                info.compress_type = zipfile.ZIP_DEFLATED
                with archive.open(info, "w") as entry:
                    np.lib.format.write_array(entry, array, allow_pickle=False)
        return buffer.getvalue()

    def save(self, path: Path) -> None:
        """Write the weights file (whole: through a temporary file beside it, then renamed)."""
        temporary = path.with_name(f".{path.name}.tmp")
        temporary.write_bytes(self.to_bytes())
        temporary.replace(path)

    def matrices(self, q_rad: np.ndarray) -> np.ndarray:
        """Q(s) for joint angles (n, 7) [rad]: (n, 7, 2), float64."""
        q_rad = np.asarray(q_rad, dtype=np.float64)
        if q_rad.ndim != 2 or q_rad.shape[1] != N_JOINTS or not np.all(np.isfinite(q_rad)):
            raise InvalidInputError(f"joint angles must be finite, shape (n, {N_JOINTS}); got {q_rad.shape}")
        h = encode(q_rad)
        for weight, bias in self._layers64[:-1]:
            h = np.tanh(h @ weight + bias)
        weight, bias = self._layers64[-1]
        return (h @ weight + bias).reshape(-1, N_JOINTS, N_AXES)

    def matrix(self, q_rad: np.ndarray) -> np.ndarray:
        """Q(s) for the joint angles (7,) [rad]: (7, 2), joint velocity [rad/s] per stick axis."""
        q_rad = np.asarray(q_rad, dtype=np.float64)
        if q_rad.shape != (N_JOINTS,):
            raise InvalidInputError(f"joint angles must have shape ({N_JOINTS},); got {q_rad.shape}")
        return self.matrices(q_rad[None])[0]

    @functools.cached_property
    def _layers64(self) -> tuple[Layer, ...]:
        return tuple((w.astype(np.float64), b.astype(np.float64)) for w, b in self.layers)


def weights_digest(layers: tuple[Layer, ...]) -> str:
    """SHA-256 (hex) of float32 layers: each array's shape, then its little-endian bytes."""
    digest = hashlib.sha256()
    for weight, bias in layers:
        for array in (weight, bias):
            digest.update(repr(array.shape).encode())
            digest.update(np.ascontiguousarray(array, dtype="<f4").tobytes())
    return digest.hexdigest()


@functools.cache
def load_task_model(task: str) -> SCLModel:
    """The committed model of a task, read once per process."""
    if task not in TRAINED_TASKS:
        raise UnknownTaskModelError(task, TRAINED_TASKS)
    return SCLModel.load(weights_path(task))


def project(q_map: np.ndarray, u: np.ndarray) -> np.ndarray:
    """û = Q pinv(Q) u: the part of u (..., 7) in the span of Q (..., 7, 2)."""
    q_map, u = np.asarray(q_map, dtype=np.float64), np.asarray(u, dtype=np.float64)
    a = np.linalg.pinv(q_map) @ u[..., None]
    return (q_map @ a)[..., 0]


def reconstruction(q_map: np.ndarray, u: np.ndarray) -> np.ndarray:
    """1 - ||u - û|| / ||u||: how much of each velocity u (..., 7) the map Q (..., 7, 2) gives.

    1 for a u in the span of Q, 0 for one orthogonal to it. A zero u has no
    direction to reconstruct and is refused.
    """
    u = np.asarray(u, dtype=np.float64)
    norm = np.linalg.norm(u, axis=-1)
    if np.any(norm == 0.0):
        raise InvalidInputError("reconstruction of a zero velocity is undefined")
    return 1.0 - np.linalg.norm(u - project(q_map, u), axis=-1) / norm


def _train_command(path: Path) -> str:
    """The command that writes the weights file ``path``: a task's own file is
    train-scl's default output; any other path needs ``--out`` and a task."""
    if path.stem in TRAINED_TASKS and path == weights_path(path.stem):
        return f"pointandgo train-scl --task {path.stem}"
    return f"pointandgo train-scl --task <{' | '.join(TRAINED_TASKS)}> --out {path}"


def _check_layers(layers: tuple[Layer, ...]) -> tuple[Layer, ...]:
    if len(layers) != len(_LAYER_SHAPES):
        raise SCLWeightsError(f"the network has {len(_LAYER_SHAPES)} layers, got {len(layers)}")
    checked = []
    for i, ((weight, bias), (n_in, n_out)) in enumerate(zip(layers, _LAYER_SHAPES, strict=True)):
        weight, bias = np.asarray(weight), np.asarray(bias)
        if weight.shape != (n_in, n_out) or bias.shape != (n_out,):
            raise SCLWeightsError(
                f"layer {i} must be ({n_in}, {n_out}) and ({n_out},); got {weight.shape} and {bias.shape}"
            )
        if not (np.issubdtype(weight.dtype, np.floating) and np.issubdtype(bias.dtype, np.floating)):
            raise SCLWeightsError(f"layer {i} is not floating point ({weight.dtype}, {bias.dtype})")
        if not (np.all(np.isfinite(weight)) and np.all(np.isfinite(bias))):
            raise SCLWeightsError(f"layer {i} has non-finite values")
        checked.append((weight.astype(np.float32), bias.astype(np.float32)))
    return tuple(checked)


def _json_meta(meta: dict[str, Any]) -> str:
    try:
        return json.dumps(meta, sort_keys=True, allow_nan=False)
    except (TypeError, ValueError) as error:
        raise SCLWeightsError(f"meta must be a JSON object of plain values: {error}") from None
