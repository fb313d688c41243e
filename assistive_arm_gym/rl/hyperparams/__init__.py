"""Hyper-parameters in rl-zoo3's YAML format (``ppo.yml``, ``capql.yml``), read safely (no ``eval``)."""

from __future__ import annotations

import ast
from pathlib import Path
from typing import Any

import yaml

from assistive_arm_gym.util.input_file import MIB, read_input

__all__ = ["DEFAULT_FILE", "ENV_KEY", "default_file", "load_hyperparams", "parse_kwargs"]

DEFAULT_FILE = Path(__file__).with_name("ppo.yml")
ENV_KEY = "AssistiveArmReach-v0"
_KNOWN = {
    "n_envs",
    "n_timesteps",
    "policy",
    "n_steps",
    "batch_size",
    "n_epochs",
    "gamma",
    "gae_lambda",
    "learning_rate",
    "ent_coef",
    "vf_coef",
    "clip_range",
    "max_grad_norm",
    "use_sde",
    "sde_sample_freq",
    "normalize",
    "policy_kwargs",
    "env_kwargs",
    # CAPQL's (capql.yml)
    "buffer_size",
    "learning_starts",
    "tau",
    "alpha",
    "gradient_updates",
}


def default_file(algo: str = "ppo") -> Path:
    """The package's hyper-parameter file of ``algo`` ("ppo" or "capql")."""
    return Path(__file__).with_name(f"{algo}.yml")


def _literal(node: ast.AST, where: str) -> Any:
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict" and not node.args:
        return {kw.arg: _literal(kw.value, where) for kw in node.keywords}
    if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "nn":
        return node.attr  # nn.ReLU -> "ReLU", resolved against torch.nn by the caller
    if isinstance(node, (ast.List, ast.Tuple)):
        return [_literal(e, where) for e in node.elts]
    if isinstance(node, ast.Dict):
        return {_literal(k, where): _literal(v, where) for k, v in zip(node.keys, node.values) if k is not None}
    try:
        return ast.literal_eval(node)
    except ValueError:
        raise ValueError(
            f"{where}: only literals, dict(...) and nn.<Activation> are allowed, got {ast.unparse(node)!r}"
        ) from None


def parse_kwargs(text: str | dict | None, where: str = "policy_kwargs") -> dict:
    """rl-zoo3 writes ``policy_kwargs`` as a Python expression string (``"dict(log_std_init=-1)"``);
    this reads literals, ``dict(...)`` and ``nn.<Activation>`` only."""
    if text is None:
        return {}
    if isinstance(text, dict):
        return text
    try:
        tree = ast.parse(str(text), mode="eval")
    except SyntaxError as exc:
        raise ValueError(f"{where}: not a Python expression ({exc.msg})") from None
    value = _literal(tree.body, where)
    if not isinstance(value, dict):
        raise ValueError(f"{where}: must be dict(...), got {text!r}")
    return value


def load_hyperparams(path: str | Path | None = None, key: str = ENV_KEY) -> dict:
    """The hyper-parameters of ``key`` in the rl-zoo3-format YAML ``path`` (default: the package's
    ``ppo.yml``), with ``policy_kwargs`` and ``normalize`` parsed. Unknown keys raise ``ValueError``."""
    path = Path(path) if path else DEFAULT_FILE
    try:
        doc = yaml.safe_load(read_input(path, "hyperparameter file", MIB).decode("utf-8"))
    except OSError as exc:
        raise ValueError(f"--hyperparams {path}: {exc.strerror}") from None
    except RecursionError:
        raise ValueError(f"--hyperparams {path}: nested too deep to read") from None
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise ValueError(f"--hyperparams {path}: not YAML ({exc})") from None
    if not isinstance(doc, dict) or key not in doc or not isinstance(doc[key], dict):
        raise ValueError(f"--hyperparams {path}: no {key!r} section")
    hp = dict(doc[key])
    unknown = set(hp) - _KNOWN
    if unknown:
        raise ValueError(f"--hyperparams {path}: unknown keys {sorted(unknown)}; known: {sorted(_KNOWN)}")
    if hp.get("policy", "MlpPolicy") != "MlpPolicy":
        raise ValueError(f"--hyperparams {path}: only policy 'MlpPolicy' is supported, got {hp['policy']!r}")
    hp["policy_kwargs"] = parse_kwargs(hp.get("policy_kwargs"), f"{path}: policy_kwargs")
    norm = hp.get("normalize", False)
    if isinstance(norm, str):  # rl-zoo3 also allows "dict(norm_obs=True, norm_reward=False)"
        norm = parse_kwargs(norm, f"{path}: normalize")
        hp["normalize"] = bool(norm.get("norm_obs", True))
    return hp
