"""The run directory's files, in one place: atomic writers, column lists, readers and the lock.

A run directory (``runs/<name>/``) holds ``config.json``, ``tasks.json``, ``front.csv``,
``history.csv``, ``summary.md`` and, for a MOEA run, ``controllers/<id>.safetensors``,
``selected.json`` and ``checkpoint.pkl``; for an RL run, ``models/<id>.zip`` (PPO) or
``models/<id>.safetensors`` (CAPQL). ``config.json`` says which kind of run it is (``"kind":
"moea"`` or ``"rl"``; runs written before the name changed say ``"ppo"``, read as ``"rl"``).
Loading a run's controllers as policies is :mod:`assistive_arm_gym.policies`.

Every file is written atomically (a temporary file beside it, then ``os.replace``), so a
crash leaves either the old or the new file, never half of one.
"""

from __future__ import annotations

import contextlib
import csv
import errno
import io
import json
import os
import shutil
import threading
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

from . import core
from .indicators import wilson_interval
from .strict import parse_json
from .tasks import Task, tasks_from_json, tasks_to_json

__all__ = [
    "RUN_OUTPUTS",
    "clear_run_outputs",
    "lock_run_dir",
    "machine_info",
    "MOEA_FRONT_COLUMNS",
    "PPO_FRONT_COLUMNS",
    "PPO_HISTORY_COLUMNS",
    "RunError",
    "write_atomic",
    "write_json",
    "write_csv",
    "write_text",
    "write_tasks",
    "HELDOUT_COLUMNS",
    "REFERENCE_COLUMNS",
    "write_heldout",
    "write_reference",
    "read_heldout",
    "read_reference",
    "read_json",
    "read_csv",
    "read_config",
    "read_tasks",
    "read_validation_tasks",
    "Front",
    "read_front",
    "RUN_KINDS",
    "canonical_kind",
    "run_kind",
]

MOEA_FRONT_COLUMNS = [
    "id",
    "f_time",
    "f_distance",
    "f_stability",
    "train_success",
    "validation_success",
    "validation_low",
    "validation_high",
    "heldout_success",
    "island",
    "generation",
]
"""``front.csv`` of a MOEA run: objectives on the training tasks (float64), success on the training,
validation (with its 95 % Wilson interval) and held-out tasks, where each member was found."""
PPO_FRONT_COLUMNS = [
    "id",
    "f_time",
    "f_distance",
    "f_stability",
    "train_success",
    "heldout_success",
    "profile",
    "seed",
    "w_time",
    "w_distance",
    "w_stability",
    "obs_mode",
    "env_steps",
    "wall_clock_s",
    "stopped_by",
    "heldout_f_time",
    "heldout_f_distance",
    "heldout_f_stability",
    "heldout_success_low",
    "heldout_success_high",
    "action_mode",
]
"""``front.csv`` of a PPO run: one row per trained policy (not necessarily non-dominated); objectives on the
training tasks, then on the held-out tasks, with the held-out success rate's 95 % Wilson interval."""
HELDOUT_COLUMNS = ["id", "f_time", "f_distance", "f_stability", "success", "success_low", "success_high", "tasks"]
"""``heldout.csv`` of a MOEA run: each front member on the held-out tasks (mean objectives, float64), its
success rate and the rate's 95 % Wilson interval."""
REFERENCE_COLUMNS = ["name", "space", "steps", "f_time", "f_distance", "f_stability", "success", "non_dominated"]
"""``reference.csv``: the classical planners (IK + minimum jerk, :mod:`assistive_arm_gym.reference`) on the
same held-out tasks, and whether each is on the reference family's own front."""
PPO_HISTORY_COLUMNS = (  # noqa: SIM905 (a list literal is one line per name: this module past 450 lines)
    "id profile seed iteration env_steps wall_clock_s episodes ep_rew_mean ep_len_mean success_rate multiplier "
    "heldout_success heldout_return"
).split()
"""``history.csv`` of a PPO run: one row per PPO rollout (``success_rate`` of the episodes that ended in it,
``multiplier`` the reach cost's λ, ``heldout_*`` the learning curve's points: every ``curve_every`` rollouts)."""


class RunError(ValueError):
    """A run directory or one of its files is missing, unreadable or of the wrong kind."""


def machine_info() -> dict[str, Any]:
    """What a run's figures depend on besides its settings: the machine, the SIMD path numpy's ufuncs
    take on it and the versions of the libraries that compute them. The search ranks on float32
    arithmetic whose last bits follow the SIMD path, so the same seed gives the same front only
    where these are the same."""
    import importlib
    import platform
    from importlib import metadata

    umath: Any = None
    for name in ("numpy._core._multiarray_umath", "numpy.core._multiarray_umath"):  # numpy 2, numpy 1
        try:
            umath = importlib.import_module(name)
            break
        except ImportError:
            pass
    features = getattr(umath, "__cpu_features__", {})
    cpu = platform.processor()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            cpu = next((line.split(":", 1)[1].strip() for line in f if line.startswith("model name")), cpu)
    except OSError:
        pass
    versions = {}
    for package in ("numpy", "pymoo", "moocore", "cma", "torch", "gymnasium"):
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            pass
    return {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "cpu": cpu,
        "cpus": os.cpu_count(),
        "numpy_simd": [k for k in getattr(umath, "__cpu_dispatch__", []) if features.get(k)],
        "versions": versions,
    }


# ---- writing ----------------------------------------------------------------------------------
@contextlib.contextmanager
def lock_run_dir(run_dir: str | Path) -> Iterator[Path]:
    """Hold an exclusive lock on the run directory ``run_dir`` (created) for the ``with`` block.

    A POSIX record lock (``fcntl.lockf``) on ``run_dir/.lock``, which holds the owner's pid: it goes
    with the process, also on ``kill -9``, and forked workers do not share it. A second holder, in
    this process or another, raises :class:`RunError` at once, naming the pid. Once the lock is
    taken, the temporaries a killed :func:`write_atomic` left in the directory itself
    (``.<name>.tmp``) are removed; nothing below the directory is touched (it may hold other runs).
    """
    run = Path(run_dir)
    run.mkdir(parents=True, exist_ok=True)
    path = run / ".lock"
    held = os.path.realpath(path)
    with _HELD_GUARD:
        if held in _HELD:
            raise _in_use(run, _HELD[held])
        _HELD[held] = os.getpid()
    try:
        with open(path, "a+") as f:
            locked = False
            try:
                import fcntl

                fcntl.lockf(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
                locked = True
            except ImportError:  # not POSIX: no lock
                pass
            except OSError as exc:
                if exc.errno not in (errno.EACCES, errno.EAGAIN):
                    raise RunError(
                        f"{run}: cannot lock {path.name} ({exc.strerror}); this file system may not support locks"
                    ) from None
                f.seek(0)
                owner = f.read().strip() or "unknown"
                raise _in_use(run, owner) from None
            f.seek(0)
            f.truncate()
            f.write(f"{os.getpid()}\n")
            f.flush()
            if locked:
                for stale in run.glob(".*.tmp"):
                    if stale.is_file():
                        stale.unlink(missing_ok=True)
            yield run
    finally:
        with _HELD_GUARD:
            _HELD.pop(held, None)


def _in_use(run: Path, owner: object) -> RunError:
    return RunError(f"{run} is in use by another run (pid {owner}); wait for it or choose another --out")


_HELD: dict[str, int] = {}  # the run directories' lock files this process holds, and its pid when it took them
_HELD_GUARD = threading.Lock()


def write_atomic(path: str | Path, write: Callable[[IO[Any]], object], binary: bool = False) -> Path:
    """Call ``write(f)`` on a temporary file beside ``path`` (``.<name>.tmp``), then move it into place
    (its directory made first if it is missing, e.g. a bench's new ``--docs`` page)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        f: IO[Any]
        with open(tmp, "wb") if binary else open(tmp, "w", newline="", encoding="utf-8") as f:
            write(f)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def _jsonable(o: Any) -> Any:
    return o.tolist() if hasattr(o, "tolist") else str(o)


def write_json(path: str | Path, obj: Any) -> Path:
    """``obj`` as indented JSON (numpy arrays and scalars as lists and numbers)."""
    return write_atomic(path, lambda f: f.write(json.dumps(obj, indent=2, default=_jsonable)))


def write_text(path: str | Path, text: str) -> Path:
    return write_atomic(path, lambda f: f.write(text))


def write_csv(path: str | Path, columns: Sequence[str], rows: Sequence[dict]) -> Path:
    """``rows`` under the header ``columns`` (keys beyond ``columns`` are dropped)."""

    def write(f: IO[Any]) -> None:
        w = csv.DictWriter(f, fieldnames=list(columns), extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)

    return write_atomic(path, write)


def write_tasks(
    run_dir: str | Path, train: Sequence[Task], heldout: Sequence[Task], validation: Sequence[Task] | None = None
) -> Path:
    """``tasks.json``: ``{"train": [...], "heldout": [...]}`` and, for a MOEA run, ``"validation": [...]``."""
    d = {"train": tasks_to_json(list(train)), "heldout": tasks_to_json(list(heldout))}
    if validation is not None:
        d["validation"] = tasks_to_json(list(validation))
    return write_json(Path(run_dir) / "tasks.json", d)


def write_heldout(run_dir: str | Path, ids: Sequence[str], evaluation: Any) -> Path:
    """``heldout.csv`` from the front's :class:`~assistive_arm_gym.evaluator.Evaluation` on the held-out tasks."""
    rows = []
    if evaluation is not None and len(ids):
        K = evaluation.success.shape[1]
        low, high = wilson_interval(evaluation.success.sum(axis=1), K)
        for i, cid in enumerate(ids):
            rows.append(
                {
                    "id": cid,
                    **{k: repr(float(v)) for k, v in zip(core.OBJECTIVE_NAMES, evaluation.objectives[i])},
                    "success": f"{evaluation.success_rate[i]:.6g}",
                    "success_low": f"{low[i]:.6g}",
                    "success_high": f"{high[i]:.6g}",
                    "tasks": K,
                }
            )
    return write_csv(Path(run_dir) / "heldout.csv", HELDOUT_COLUMNS, rows)


def write_reference(run_dir: str | Path, family: Any) -> Path:
    """``reference.csv`` from a :class:`~assistive_arm_gym.reference.ReferenceFamily`."""
    front = set(np.asarray(family.front).tolist())
    rows = [
        {
            "name": pl.name,
            "space": pl.space,
            "steps": pl.steps,
            **{k: repr(float(v)) for k, v in zip(core.OBJECTIVE_NAMES, family.F[i])},
            "success": f"{family.evaluation.success_rate[i]:.6g}",
            "non_dominated": int(i in front),
        }
        for i, pl in enumerate(family.planners)
    ]
    return write_csv(Path(run_dir) / "reference.csv", REFERENCE_COLUMNS, rows)


RUN_OUTPUTS = (  # noqa: SIM905
    "front.csv selected.json summary.md checkpoint.pkl controllers controllers.new controllers.old heldout.csv "
    "reference.csv history.csv tasks.json ray_actors.json figures"
).split()
"""What a run writes into its directory besides ``config.json`` (and the lock): what ``--overwrite`` deletes,
``front.csv`` first (a crash part-way through leaves no finished run with some of its files gone)."""


def clear_run_outputs(run_dir: str | Path) -> None:
    """Delete the files and folders of :data:`RUN_OUTPUTS` in ``run_dir``; anything else there stays."""
    for name in RUN_OUTPUTS:
        path = Path(run_dir) / name
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        else:
            path.unlink(missing_ok=True)


# ---- reading ----------------------------------------------------------------------------------
def read_json(path: str | Path) -> Any:
    path = Path(path)
    try:
        return parse_json(path.read_text(encoding="utf-8"), finite=False)
    except FileNotFoundError:
        raise RunError(f"{path}: no such file") from None
    except (OSError, ValueError) as exc:
        raise RunError(f"{path}: not readable JSON ({exc})") from None


def read_csv(path: str | Path) -> list[dict]:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise RunError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise RunError(f"{path}: not readable ({exc})") from None
    return list(csv.DictReader(io.StringIO(text, newline="")))


def read_config(run_dir: str | Path) -> dict:
    config = read_json(Path(run_dir) / "config.json")
    if not isinstance(config, dict):
        raise RunError(f"{run_dir}/config.json: expected a JSON object")
    return config


def read_validation_tasks(run_dir: str | Path) -> list[Task] | None:
    """``tasks.json``'s validation tasks, or ``None`` for a run written before runs had them."""
    path = Path(run_dir) / "tasks.json"
    d = read_json(path)
    if not isinstance(d, dict) or "validation" not in d:
        return None
    try:
        return tasks_from_json(d["validation"])
    except (KeyError, TypeError, ValueError) as exc:
        raise RunError(f"{path}: a validation task is not {{'start_q': [3], 'goal': [3]}} ({exc})") from None


def read_tasks(run_dir: str | Path) -> tuple[list[Task], list[Task]]:
    """``tasks.json`` as (training tasks, held-out tasks)."""
    path = Path(run_dir) / "tasks.json"
    d = read_json(path)
    if not isinstance(d, dict) or not {"train", "heldout"} <= set(d):
        raise RunError(f"{path}: expected an object with 'train' and 'heldout' task lists")
    try:
        return tasks_from_json(d["train"]), tasks_from_json(d["heldout"])
    except (KeyError, TypeError, ValueError) as exc:
        raise RunError(f"{path}: a task is not {{'start_q': [3], 'goal': [3]}} ({exc})") from None


@dataclass(frozen=True)
class Front:
    """``front.csv``: its rows (dicts of strings), their ``ids`` and objectives ``F`` (n, 3)."""

    rows: list[dict]
    ids: list[str]
    F: np.ndarray

    def __len__(self) -> int:
        return len(self.rows)


def read_front(run_dir: str | Path) -> Front:
    path = Path(run_dir) / "front.csv"
    if not path.is_file():
        raise RunError(f"{run_dir}: no front.csv (is this a finished run directory?)")
    rows = read_csv(path)
    try:
        F = np.array([[float(r[k]) for k in core.OBJECTIVE_NAMES] for r in rows], dtype=np.float64).reshape(-1, 3)
        ids = [str(r["id"]) for r in rows]
    except (KeyError, TypeError, ValueError) as exc:
        raise RunError(f"{path}: needs the columns id, {', '.join(core.OBJECTIVE_NAMES)} with numbers ({exc})") from None
    return Front(rows, ids, F)


def _objective_rows(path: Path) -> tuple[list[dict], np.ndarray]:
    rows = read_csv(path)
    try:
        F = np.array([[float(r[k]) for k in core.OBJECTIVE_NAMES] for r in rows], dtype=np.float64).reshape(-1, 3)
    except (KeyError, TypeError, ValueError) as exc:
        raise RunError(f"{path}: needs the columns {', '.join(core.OBJECTIVE_NAMES)} with numbers ({exc})") from None
    return rows, F


def read_heldout(run_dir: str | Path) -> tuple[list[dict], np.ndarray] | None:
    """``heldout.csv`` as (rows, held-out objectives (n, 3)); ``None`` for runs without one."""
    path = Path(run_dir) / "heldout.csv"
    return _objective_rows(path) if path.is_file() else None


def read_reference(run_dir: str | Path) -> tuple[list[dict], np.ndarray] | None:
    """``reference.csv`` as (rows, objectives (n, 3)); ``None`` for runs without one."""
    path = Path(run_dir) / "reference.csv"
    return _objective_rows(path) if path.is_file() else None


RUN_KINDS = ("moea", "rl")


def canonical_kind(kind: str) -> str:
    """A run kind as this version names it: ``"ppo"`` (what RL runs were called before) is ``"rl"``."""
    return "rl" if kind == "ppo" else kind


def run_kind(run_dir: str | Path) -> str:
    """``"moea"`` or ``"rl"``, from ``config.json`` (or, for older runs, the files present)."""
    run = Path(run_dir)
    if not run.is_dir():
        raise RunError(f"{run}: no such run directory")
    config = read_config(run)
    kind = config.get("kind")
    if kind is None:
        kind = "rl" if (run / "models").is_dir() else "moea"
    kind = canonical_kind(kind)
    if kind not in RUN_KINDS:
        raise RunError(f"{run}/config.json: unknown run kind {kind!r}")
    return str(kind)
