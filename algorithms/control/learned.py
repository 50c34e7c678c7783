"""A learned pursuit policy, run without its learning library (our addition, issue 25's baseline).

The learning baseline of the testbed is a PPO policy (stable-baselines3, trained by ``testbed
rl train`` on ``testbed/Pursuit-v0``'s box observation). Flying it needs no PyTorch: the trained
actor is exported to a :func:`algorithms.model_files.save_npz_model` file (its observation
normalisation and the weights of its multilayer perceptron) and evaluated here with NumPy, so a
recorded flight's boxes and navdata drive it the same way as the simulator's, and the shipped
policy runs on a machine without the ``rl`` extra.

The policy's input is :func:`policy_input`, of :data:`POLICY_INPUT_SIZE` values, in the order of
:data:`POLICY_INPUT_NAMES`:

- the box: detected (0 or 1), the centre's offset from the image centre and the size, each as a
  fraction of the image side (zeros without a box);
- navdata: roll, pitch [rad], altitude [m], velocities vx, vy, vz [m/s] in the heading frame
  (the yaw is left out: the heading relative to the world tells nothing of the person);
- the previous action (the four normalised commands): with a command latency it is the part
  of the state the policy itself set.

Its output is the AR.Drone's four normalised commands (roll left +, pitch forward +, yaw rate
left +, vertical speed up +), clipped to [-1, 1]: the deterministic action, the mean of the
trained Gaussian policy.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from algorithms.checks import check_array
from algorithms.errors import ValidationError
from algorithms.model_files import load_npz_model, save_npz_model

__all__ = ["MlpPolicy", "POLICY_FORMAT", "POLICY_INPUT_NAMES", "POLICY_INPUT_SIZE",
           "policy_input"]

#: ``format`` of a policy file.
POLICY_FORMAT = "testbed-mlp-policy"
_VERSION = 1
_MAX_LAYERS = 16

#: The policy's input, in order (see the module docstring).
POLICY_INPUT_NAMES = ("detected", "box_u", "box_v", "box_w", "box_h",
                      "roll_rad", "pitch_rad", "altitude_m", "vx_mps", "vy_mps", "vz_mps",
                      "last_roll", "last_pitch", "last_yaw_rate", "last_vz")
POLICY_INPUT_SIZE = len(POLICY_INPUT_NAMES)


def _relu(x: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.maximum(x, 0.0)


def _tanh(x: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.tanh(x)


_ACTIVATIONS: dict[str, Callable[[NDArray[np.float64]], NDArray[np.float64]]] = {
    "tanh": _tanh, "relu": _relu}


def policy_input(box: ArrayLike, navdata: ArrayLike, last_action: ArrayLike) -> NDArray[np.float32]:
    """The policy's input vector from the environment's observation parts.

    Parameters
    ----------
    box : (5,) array
        ``(detected, u, v, w, h)`` of :func:`sim.pursuit_env.box_observation`.
    navdata : (7,) array
        ``(roll, pitch, yaw, altitude, vx, vy, vz)`` of :func:`sim.pursuit_env.navdata_observation`.
    last_action : (4,) array
        The previous normalised command (zeros before the first).
    """
    b = np.asarray(box, np.float32).ravel()
    n = np.asarray(navdata, np.float32).ravel()
    a = np.asarray(last_action, np.float32).ravel()
    if b.shape != (5,) or n.shape != (7,) or a.shape != (4,):
        raise ValidationError(f"policy_input: expected a box of 5, navdata of 7 and an action of "
                              f"4 values, got {b.size}, {n.size}, {a.size}")
    return np.concatenate([b, n[[0, 1, 3, 4, 5, 6]], np.clip(a, -1.0, 1.0)])


@dataclass(frozen=True, eq=False)
class MlpPolicy:
    """A deterministic multilayer-perceptron policy with observation normalisation.

    ``action = clip(W_k f(... f(W_1 x + b_1) ...) + b_k, low, high)`` with
    ``x = clip((obs - mean) / sqrt(var + eps), -obs_clip, obs_clip)`` (stable-baselines3's
    ``VecNormalize`` and ``MlpPolicy`` actor, whose weights :func:`scenarios.rl` exports).

    Attributes
    ----------
    weights, biases : tuple of arrays
        Layer ``i`` maps ``weights[i].shape[1]`` inputs to ``weights[i].shape[0]`` outputs.
    activation : {"tanh", "relu"}
        Of the hidden layers (the output layer is linear).
    obs_mean, obs_var : arrays
        Running statistics of the training observations.
    obs_clip, obs_eps : float
    action_low, action_high : arrays
    metadata : mapping
        How the policy was made (algorithm, hyperparameters, steps, seeds, machine), as the
        training wrote it.
    """

    weights: tuple[NDArray[np.float64], ...]
    biases: tuple[NDArray[np.float64], ...]
    activation: str
    obs_mean: NDArray[np.float64]
    obs_var: NDArray[np.float64]
    obs_clip: float = 10.0
    obs_eps: float = 1e-8
    action_low: NDArray[np.float64] = field(default_factory=lambda: -np.ones(4))
    action_high: NDArray[np.float64] = field(default_factory=lambda: np.ones(4))
    metadata: Mapping = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.activation not in _ACTIVATIONS:
            raise ValidationError(f"MlpPolicy.activation: expected one of "
                                  f"{sorted(_ACTIVATIONS)}, got {self.activation!r}")
        if not self.weights or len(self.weights) != len(self.biases):
            raise ValidationError(f"MlpPolicy: expected as many weight matrices as bias vectors "
                                  f"(at least one), got {len(self.weights)} and "
                                  f"{len(self.biases)}")
        vectors = {name: check_array(f"MlpPolicy.{name}", np.ravel(getattr(self, name)), (None,))
                   for name in ("obs_mean", "obs_var", "action_low", "action_high")}
        width = vectors["obs_mean"].size
        if vectors["obs_var"].size != width or np.any(vectors["obs_var"] < 0):
            raise ValidationError(f"MlpPolicy.obs_var: expected {width} values >= 0, got "
                                  f"{vectors['obs_var'].size}")
        weights, biases = [], []
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            weights.append(check_array(f"MlpPolicy layer {i} weights", w, (None, width)))
            biases.append(check_array(f"MlpPolicy layer {i} bias", np.ravel(b),
                                      (weights[-1].shape[0],)))
            width = weights[-1].shape[0]
        low, high = vectors["action_low"], vectors["action_high"]
        if width != low.size or high.size != width or np.any(low > high):
            raise ValidationError(f"MlpPolicy: the last layer gives {width} actions; the action "
                                  f"bounds have {low.size} and {high.size} (low <= high)")
        for name, v in vectors.items():
            object.__setattr__(self, name, v)
        object.__setattr__(self, "weights", tuple(weights))
        object.__setattr__(self, "biases", tuple(biases))

    @property
    def input_size(self) -> int:
        """Length of the observation vector."""
        return int(self.obs_mean.size)

    def __call__(self, obs: ArrayLike) -> NDArray[np.float64]:
        """The action for one observation vector (or a batch, one per row)."""
        x = np.asarray(obs, np.float64)
        if x.shape[-1:] != (self.input_size,) or x.ndim > 2:
            raise ValidationError(f"MlpPolicy: expected an observation of {self.input_size} "
                                  f"values (or rows of them), got shape {x.shape}")
        if not np.all(np.isfinite(x)):
            raise ValidationError("MlpPolicy: the observation holds NaN or infinite values")
        x = np.clip((x - self.obs_mean) / np.sqrt(self.obs_var + self.obs_eps),
                    -self.obs_clip, self.obs_clip)
        f = _ACTIVATIONS[self.activation]
        for w, b in zip(self.weights[:-1], self.biases[:-1]):
            x = f(x @ w.T + b)
        a = x @ self.weights[-1].T + self.biases[-1]
        return np.clip(a, self.action_low, self.action_high)

    # -- files ----------------------------------------------------------------------------------
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the policy (atomically) to ``path``, a ``.npz`` file."""
        arrays = {"obs_mean": self.obs_mean, "obs_var": self.obs_var,
                  "action_low": self.action_low, "action_high": self.action_high}
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            arrays[f"weight_{i}"] = w
            arrays[f"bias_{i}"] = b
        header = {"format": POLICY_FORMAT, "version": _VERSION, "layers": len(self.weights),
                  "activation": self.activation, "obs_clip": self.obs_clip,
                  "obs_eps": self.obs_eps, "metadata": dict(self.metadata)}
        return save_npz_model(path, header, arrays)

    @classmethod
    def load(cls, path: str | os.PathLike[str],
             input_names: Sequence[str] | None = POLICY_INPUT_NAMES) -> MlpPolicy:
        """Read a policy file; ``input_names`` (None: any) must match the file's input.

        Raises
        ------
        ValidationError
            Naming the file: missing, not a policy, another version, damaged arrays or an
            input other than ``input_names``.
        """
        layer_names = [f"{k}_{i}" for i in range(_MAX_LAYERS) for k in ("weight", "bias")]
        header, arrays = load_npz_model(path, ["obs_mean", "obs_var", "action_low",
                                               "action_high"], model_format=POLICY_FORMAT,
                                        version=_VERSION, what="testbed policy file",
                                        optional=layer_names)
        layers = header.get("layers")
        if not isinstance(layers, int) or not 1 <= layers <= _MAX_LAYERS:
            raise ValidationError(f"{path}: header field 'layers': expected an integer in 1.."
                                  f"{_MAX_LAYERS}, got {layers!r}")
        missing = [n for n in layer_names[:2 * layers] if n not in arrays]
        if missing:
            raise ValidationError(f"{path}: not a testbed policy file (no array {missing[0]!r})")
        metadata = header.get("metadata", {})
        if input_names is not None:
            got = metadata.get("input") if isinstance(metadata, dict) else None
            if got != list(input_names):
                raise ValidationError(f"{path}: the policy's input is {got!r}; expected "
                                      f"{list(input_names)} (algorithms.control.learned)")
        try:
            return cls(weights=tuple(arrays[f"weight_{i}"] for i in range(layers)),
                       biases=tuple(arrays[f"bias_{i}"] for i in range(layers)),
                       activation=str(header.get("activation")),
                       obs_mean=arrays["obs_mean"], obs_var=arrays["obs_var"],
                       obs_clip=float(header.get("obs_clip", 10.0)),
                       obs_eps=float(header.get("obs_eps", 1e-8)),
                       action_low=arrays["action_low"], action_high=arrays["action_high"],
                       metadata=metadata if isinstance(metadata, dict) else {})
        except ValidationError as exc:
            raise ValidationError(f"{path}: {exc}") from None
