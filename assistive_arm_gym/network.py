"""The FFNN's architecture, weight layout and controller file format, without torch (the
evaluator and the training run need no torch; :mod:`assistive_arm_gym.controller` is the torch
module and loads the files)."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from . import core
from .actions import check_action_mode
from .arm import ArmSpec

__all__ = ["FFNNArch", "FORMAT_VERSION", "META_KEY", "TENSOR_NAMES", "write_controller"]

META_KEY = "assistive_arm_gym"
"""The safetensors metadata key holding a controller file's JSON header."""
FORMAT_VERSION = 1
TENSOR_NAMES = ("hidden.weight", "hidden.bias", "out.weight", "out.bias")
"""The file's tensors, as the torch module names its parameters (W1, b1, W2, b2)."""


@dataclass(frozen=True)
class FFNNArch:
    """Architecture: observation mode (its size is the input), hidden width, and the action mode
    its 3 outputs in [-1, 1] command (joint increments, the paper's; or the hand's velocity or
    acceleration, see :mod:`assistive_arm_gym.core`)."""

    obs_mode: str = "paper"
    hidden: int = 8
    action_mode: str = "joint"

    def __post_init__(self) -> None:
        core.obs_dim(self.obs_mode)
        check_action_mode(self.action_mode)
        if not isinstance(self.hidden, int) or self.hidden < 1:
            raise ValueError(f"hidden width must be a positive int, got {self.hidden!r}")

    @property
    def n_inputs(self) -> int:
        return core.obs_dim(self.obs_mode)

    @property
    def n_params(self) -> int:
        """Length of the flat weight vector: W1 (H, in), b1 (H), W2 (3, H), b2 (3)."""
        return self.hidden * self.n_inputs + self.hidden + 3 * self.hidden + 3

    def unflatten(self, flat: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Split weights ``flat[..., n_params]`` into ``W1[..., H, in], b1[..., H], W2[..., 3, H], b2[..., 3]``.

        Same order as ``torch.nn.utils.parameters_to_vector(FFNN(...).parameters())``.
        """
        flat = np.asarray(flat)
        if flat.shape[-1] != self.n_params:
            raise ValueError(f"{self} needs {self.n_params} weights, got {flat.shape[-1]}")
        H, n = self.hidden, self.n_inputs
        lead = flat.shape[:-1]
        cuts = np.cumsum([H * n, H, 3 * H])
        w1, b1, w2, b2 = np.split(flat, cuts, axis=-1)
        return w1.reshape(lead + (H, n)), b1, w2.reshape(lead + (3, H)), b2


def write_controller(path: str | Path, flat: np.ndarray, arch: FFNNArch, spec: ArmSpec, **meta) -> Path:
    """Write flat weights as a controller file: safetensors (float64 ``TENSOR_NAMES``) with a JSON
    header (format version, architecture, arm spec, ``meta``). A suffix other than
    ``.safetensors`` gets it appended. Reading it back (:func:`~assistive_arm_gym.controller.load_controller`)
    never unpickles anything."""
    from safetensors.numpy import save_file

    path = Path(path)
    if path.suffix != ".safetensors":
        path = path.with_suffix(path.suffix + ".safetensors")
    header = {"format_version": FORMAT_VERSION, "arch": asdict(arch), "spec": spec.to_dict(), "meta": meta}
    path.parent.mkdir(parents=True, exist_ok=True)
    parts = arch.unflatten(np.asarray(flat, dtype=np.float64))
    tensors = {name: np.ascontiguousarray(a) for name, a in zip(TENSOR_NAMES, parts)}
    save_file(tensors, str(path), metadata={META_KEY: json.dumps(header, default=float)})
    return path
