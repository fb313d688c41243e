"""The paper's feed-forward neural controller (one hidden layer, tanh) as a torch module."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch import nn

from .arm import ArmSpec
from .network import FORMAT_VERSION, META_KEY, TENSOR_NAMES, FFNNArch, read_selected, write_controller
from .strict import cut, parse_json

__all__ = ["FFNN", "save_controller", "load_controller", "ControllerFileError"]


class FFNN(nn.Module):
    """``action = tanh(W2 tanh(W1 obs + b1) + b2)``: obs to joint increments in [-1, 1].

    float64 by default so it acts exactly as the population evaluator computes. ``spec`` is
    the arm the controller was made for (saved with it); ``meta`` free JSON-able metadata.
    """

    def __init__(
        self,
        arch: FFNNArch | None = None,
        dtype: torch.dtype = torch.float64,
        meta: dict | None = None,
        spec: ArmSpec | None = None,
    ):
        super().__init__()
        self.arch = arch or FFNNArch()
        self.spec: ArmSpec = spec or ArmSpec()
        self.hidden = nn.Linear(self.arch.n_inputs, self.arch.hidden, dtype=dtype)
        self.out = nn.Linear(self.arch.hidden, 3, dtype=dtype)
        self.meta: dict = dict(meta or {})

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.out(torch.tanh(self.hidden(obs))))

    @property
    def obs_mode(self) -> str:
        return self.arch.obs_mode

    @property
    def action_mode(self) -> str:
        return self.arch.action_mode

    def get_flat(self) -> np.ndarray:
        return nn.utils.parameters_to_vector(self.parameters()).detach().cpu().numpy().astype(np.float64)

    def set_flat(self, flat: np.ndarray) -> FFNN:
        flat = np.asarray(flat, dtype=np.float64)
        if flat.shape != (self.arch.n_params,):
            raise ValueError(f"expected {self.arch.n_params} weights, got shape {flat.shape}")
        p = next(self.parameters())
        nn.utils.vector_to_parameters(torch.as_tensor(flat, dtype=p.dtype, device=p.device), self.parameters())
        return self

    @classmethod
    def from_flat(
        cls, flat: np.ndarray, arch: FFNNArch | None = None, meta: dict | None = None, spec: ArmSpec | None = None
    ) -> FFNN:
        return cls(arch, meta=meta, spec=spec).set_flat(flat)

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        """Action(s) for numpy observation(s) ``(obs_dim,)`` or ``(N, obs_dim)``; a policy for the env."""
        p = next(self.parameters())
        x = torch.as_tensor(np.asarray(obs), dtype=p.dtype, device=p.device)
        return self(x).cpu().numpy()


class ControllerFileError(ValueError):
    """The file is not a readable assistive_arm_gym controller."""


def save_controller(path: str | Path, net: FFNN, **meta) -> Path:
    """Write ``net`` as safetensors with JSON metadata (architecture, its arm spec, ``net.meta`` and ``meta``)."""
    return write_controller(path, net.get_flat(), net.arch, net.spec, **{**net.meta, **meta})


def _picked_file(run: Path, profile: str) -> Path:
    """The controller file of ``profile``'s pick in the run directory ``run`` (its ``selected.json``)."""
    if not (run / "selected.json").is_file():
        raise ControllerFileError(f"{run}: no selected.json; is it a finished MOEA run?")
    try:
        selected = read_selected(run)
    except ValueError as exc:
        raise ControllerFileError(str(exc)) from None
    if profile not in selected:
        raise ControllerFileError(
            f"{run}/selected.json has no pick for profile {profile!r} (it has: {', '.join(sorted(selected)) or 'none'})"
        )
    return run / "controllers" / f"{selected[profile]['id']}.safetensors"


def load_controller(path: str | Path, profile: str | None = None) -> FFNN:
    """Load a controller file written by :func:`save_controller`, or a run directory's pick for a
    task profile: ``load_controller("runs/paper")`` is its balanced pick,
    ``load_controller("runs/paper", "glass_of_water")`` another profile's (``selected.json``).

    Safetensors holds plain tensors and a JSON header, so loading never runs code from the
    file. Anything else, or a damaged file, raises :class:`ControllerFileError`.
    """
    from safetensors import SafetensorError, safe_open
    from safetensors.torch import load_file

    path = Path(path)
    if path.is_dir():
        path = _picked_file(path, profile or "balanced")
    elif profile is not None:
        raise ControllerFileError(f"{path}: a profile picks from a run directory, not a controller file")
    if not path.is_file():
        raise ControllerFileError(f"{path}: no such controller file")
    try:
        with safe_open(str(path), framework="pt") as f:
            raw = (f.metadata() or {}).get(META_KEY)
        tensors = load_file(str(path))
    except (SafetensorError, OSError, ValueError, RuntimeError) as exc:
        raise ControllerFileError(f"{path}: not a safetensors controller file ({exc})") from None
    if raw is None:
        raise ControllerFileError(f"{path}: safetensors file without assistive_arm_gym metadata; not a controller")
    try:
        header = parse_json(raw)
        if not isinstance(header, dict):
            raise TypeError(f"the header must be a JSON object, got {type(header).__name__}")
        version = header.get("format_version")
        if version != FORMAT_VERSION or isinstance(version, bool):
            raise ValueError(f"format_version {cut(repr(version), 40)}; this version reads format_version {FORMAT_VERSION}")
        arch = FFNNArch(**header["arch"])
        spec = ArmSpec.from_dict(header["spec"])
        meta = header.get("meta", {})
        if not isinstance(meta, dict):
            raise TypeError(f"'meta' must be a JSON object, got {type(meta).__name__}")
    except (ValueError, KeyError, TypeError, AttributeError) as exc:
        raise ControllerFileError(cut(f"{path}: controller metadata is damaged ({exc})")) from None
    # the file's tensors against the header before anything of the header's size is allocated
    shapes = {k: tuple(v.shape) for k, v in tensors.items()}
    if shapes != dict(zip(TENSOR_NAMES, arch.shapes)):
        raise ControllerFileError(cut(f"{path}: weights do not match the architecture {arch}: the file has {shapes}"))
    if not all(bool(torch.isfinite(v).all()) for v in tensors.values()):
        raise ControllerFileError(f"{path}: weights that are NaN or infinite; not a usable controller")
    net = FFNN(arch, meta=meta, spec=spec)
    try:
        net.load_state_dict({k: v.to(torch.float64) for k, v in tensors.items()}, strict=True)
    except RuntimeError as exc:
        raise ControllerFileError(f"{path}: weights do not match the architecture {arch} ({exc})") from None
    net.eval()
    return net
