"""Task profiles: which controller of a Pareto front suits which task.

A profile is plain data, so users add their own (``load_profiles`` reads a JSON file of the
same shape). ``method`` is one of pymoo's decision-making tools, applied to the front's
objectives normalised to [0, 1] between its ideal and nadir points:

* ``"pseudo_weights"``: pymoo ``PseudoWeights(weights)``; a larger weight means that
  objective matters more (the pick is good in it);
* ``"asf"``: pymoo's ``ASF`` achievement scalarisation with ``weights``; equal weights give
  the compromise point, the knee of the front.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from assistive_arm_gym.sim.objectives import scalar_weights
from assistive_arm_gym.util.input_file import MIB, read_input
from assistive_arm_gym.util.strict import parse_json

__all__ = [
    "MIN_VALIDATION_SUCCESS",
    "PROFILES",
    "profile_weights",
    "load_profiles",
    "select_index",
    "validated_pick",
]

MIN_VALIDATION_SUCCESS = 0.98
"""The default floor of the profile picks: a share of the validation tasks a member must reach
(chosen by ``bench/validation_floor.py``; a run records the one it used in ``config.json``)."""

PROFILES: dict[str, dict] = {
    "glass_of_water": {
        "method": "pseudo_weights",
        "weights": [0.05, 0.15, 0.80],
        "description": "stability first: a full glass must not spill",
    },
    "empty_bottle": {
        "method": "pseudo_weights",
        "weights": [0.80, 0.15, 0.05],
        "description": "time first: an empty bottle can be moved briskly",
    },
    "shortest_path": {
        "method": "pseudo_weights",
        "weights": [0.10, 0.80, 0.10],
        "description": "distance first: stay close to the straight line (cluttered table)",
    },
    "balanced": {
        "method": "asf",
        "weights": [1 / 3, 1 / 3, 1 / 3],
        "description": "the knee of the front: the compromise of all three",
    },
}


def profile_weights(name: str, profiles: dict | None = None) -> np.ndarray:
    """The (w_time, w_distance, w_stability) preference of task profile ``name``."""
    profiles = PROFILES if profiles is None else profiles
    if name not in profiles:
        raise ValueError(f"unknown task profile {name!r}; known: {sorted(profiles)}")
    w = np.asarray(profiles[name]["weights"], dtype=np.float64)
    scalar_weights(w)  # raises on bad weights
    return w


def load_profiles(path: str | Path | None = None) -> dict[str, dict]:
    """The built-in profiles, updated with those in the JSON file ``path`` (if given)."""
    profiles = {k: dict(v) for k, v in PROFILES.items()}
    if path is not None:
        try:
            extra = parse_json(read_input(path, "profiles file", MIB).decode("utf-8"))
        except (OSError, ValueError) as exc:
            raise ValueError(f"{path}: not a readable JSON profiles file ({exc})") from None
        if not isinstance(extra, dict):
            raise ValueError(f"{path}: expected a JSON object of profiles")
        for name, prof in extra.items():
            _check(name, prof)
            profiles[name] = prof
    return profiles


def _check(name: str, prof: dict) -> None:
    if not isinstance(prof, dict) or prof.get("method") not in ("pseudo_weights", "asf"):
        raise ValueError(f"profile {name!r}: 'method' must be 'pseudo_weights' or 'asf'")
    w = np.asarray(prof.get("weights", []), dtype=float)
    if w.shape != (3,) or np.any(w < 0) or w.sum() <= 0:
        raise ValueError(f"profile {name!r}: 'weights' must be 3 non-negative numbers (time, distance, stability)")


def select_index(F: np.ndarray, profile: dict) -> int:
    """Index of the row of ``F`` (n, 3), a non-dominated set, that ``profile`` picks."""
    from pymoo.decomposition.asf import ASF
    from pymoo.mcdm.pseudo_weights import PseudoWeights

    _check("?", profile)
    F = np.asarray(F, dtype=float)
    if F.ndim != 2 or F.shape[1] != 3 or len(F) == 0:
        raise ValueError(f"need a non-empty (n, 3) front, got shape {F.shape}")
    if len(F) == 1:
        return 0
    ideal, nadir = F.min(axis=0), F.max(axis=0)
    span = np.where(nadir - ideal > 1e-12, nadir - ideal, 1.0)
    Fn = (F - ideal) / span
    w = np.asarray(profile["weights"], dtype=float)
    w = w / w.sum()
    if profile["method"] == "pseudo_weights":
        return int(PseudoWeights(w).do(Fn))
    # ASF: a small weight lets an objective grow least; invert so larger = more important.
    return int(np.argmin(ASF().do(Fn, 1.0 / np.maximum(w, 1e-6))))


def validated_pick(F: np.ndarray, validation_success, profile: dict, floor: float) -> tuple[int, bool]:
    """The member of the front ``F`` that ``profile`` picks among those whose validation success
    reaches ``floor``, and ``True``; where none does, its pick among the best-validating members,
    and ``False``. ``validation_success`` (n,) is each member's share of validation tasks reached."""
    F = np.asarray(F, dtype=float)
    v = np.asarray(validation_success, dtype=float)
    if v.shape != (len(F),):
        raise ValueError(f"need one validation success per front member ({len(F)}), got shape {v.shape}")
    if not 0.0 <= floor <= 1.0:
        raise ValueError(f"the validation floor is a share of tasks in [0, 1], got {floor}")
    keep = np.flatnonzero(v >= floor)
    validated = bool(len(keep))
    if not validated:
        keep = np.flatnonzero(v >= v.max())
    return int(keep[select_index(F[keep], profile)]), validated
