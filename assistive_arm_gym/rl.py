"""PPO baseline and the MOEA-vs-RL comparison: training, evaluation on tasks, set indicators.

* :func:`train_ppo`: SB3 ``PPO("MlpPolicy", env)`` as it comes, on the env scalarised with
  one profile's weights, stopped by a step count or a wall-clock budget.
* :func:`evaluate_policies`: any policies (PPO networks, FFNN controllers) on tasks, all
  policies x tasks as lanes of one batched rollout of the simulation core, float64 -- the
  same numbers ``gymnasium.make("AssistiveArmReach-v0")`` gives.
* :func:`asf_pick`, :func:`expected_utility` (and :func:`assistive_arm_gym.moea.hypervolume`):
  indicators to compare sets of policies of different sizes fairly.

Weights are preferences over the objectives divided by
:data:`assistive_arm_gym.wrappers.OBJECTIVE_SCALES`; the linear utility
``u(f, w) = -Σ_i w_i f_i / scale_i`` is exactly the episode return PPO maximises under
the profile ``w``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from . import core
from .arm import ArmSpec
from .evaluator import MAX_EPISODE_STEPS, Evaluation
from .profiles import PROFILES
from .tasks import Task
from .wrappers import OBJECTIVE_SCALES, scalar_weights

__all__ = [
    "PROFILES", "VEC_KINDS", "profile_weights", "make_vec_env", "TrainResult", "train_ppo",
    "Policy", "sb3_policy", "ffnn_policy", "load_ppo_policy", "evaluate_policies",
    "asf_pick", "weight_spread", "linear_utility", "expected_utility",
    "RunSet", "load_moea_run", "load_ppo_run", "Comparison", "compare_runs", "budget_verdict", "write_comparison",
]

VEC_KINDS = ("batched", "dummy")
"""``"batched"``: :class:`~assistive_arm_gym.sb3_vec.ReachVecEnv` over the core;
``"dummy"``: SB3's ``DummyVecEnv`` of ``gymnasium.make`` envs, one Python env per lane."""


def profile_weights(name: str, profiles: dict | None = None) -> np.ndarray:
    """The (w_time, w_distance, w_stability) preference of task profile ``name``."""
    profiles = PROFILES if profiles is None else profiles
    if name not in profiles:
        raise ValueError(f"unknown task profile {name!r}; known: {sorted(profiles)}")
    w = np.asarray(profiles[name]["weights"], dtype=np.float64)
    scalar_weights(w)  # raises on bad weights
    return w


# ---- environments -------------------------------------------------------------------------
def make_vec_env(kind: str, n_envs: int, weights: Sequence[float], seed: int | None = None, **env_kwargs):
    """An SB3 VecEnv of ``n_envs`` scalarised reach envs, under SB3's ``VecMonitor``.

    ``env_kwargs`` are ``AssistiveArmReachEnv``'s (``obs_mode``, ``goal_tolerance``, ...).
    Both kinds give the same observations, rewards and dones for the same seed.
    """
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

    if kind not in VEC_KINDS:
        raise ValueError(f"vec env kind must be one of {VEC_KINDS}, got {kind!r}")
    if not isinstance(n_envs, (int, np.integer)) or n_envs < 1:
        raise ValueError(f"n_envs must be a positive int, got {n_envs!r}")
    if kind == "batched":
        from .sb3_vec import ReachVecEnv

        venv = ReachVecEnv(int(n_envs), weights, MAX_EPISODE_STEPS, **env_kwargs)
    else:
        import gymnasium as gym

        from .wrappers import scalarize

        def make():
            # The passive checker only repeats check_env's warnings, once per lane.
            return scalarize(gym.make("AssistiveArmReach-v0", disable_env_checker=True, **env_kwargs), weights)

        venv = DummyVecEnv([make for _ in range(int(n_envs))])
    if seed is not None:
        venv.seed(seed)
    return VecMonitor(venv)


# ---- training -----------------------------------------------------------------------------
@dataclass
class TrainResult:
    """One PPO run: the model, what it cost, why it stopped and one history row per rollout."""

    model: object
    env_steps: int
    wall_clock_s: float
    stopped_by: str
    history: list[dict] = field(default_factory=list)


def _budget_callback(budget_s: float | None, progress: Callable[[int], None] | None, history: list, t0: float):
    from stable_baselines3.common.callbacks import BaseCallback

    class Budget(BaseCallback):
        """Stops learning when the wall-clock budget is spent; logs a history row per rollout."""

        def __init__(self):
            super().__init__()
            self.out_of_time = False
            self._reported = 0

        def _on_step(self) -> bool:
            if budget_s is not None and time.perf_counter() - t0 >= budget_s:
                self.out_of_time = True
                return False
            return True

        def _report(self) -> None:
            if progress is not None:
                progress(self.model.num_timesteps - self._reported)
            self._reported = self.model.num_timesteps

        def _on_rollout_end(self) -> None:
            m = self.model
            eps = list(m.ep_info_buffer or [])
            history.append({
                "iteration": len(history) + 1,
                "env_steps": m.num_timesteps,
                "wall_clock_s": round(time.perf_counter() - t0, 3),
                "episodes": len(eps),
                "ep_rew_mean": float(np.mean([e["r"] for e in eps])) if eps else float("nan"),
                "ep_len_mean": float(np.mean([e["l"] for e in eps])) if eps else float("nan"),
                "success_rate": float(np.mean(m.ep_success_buffer)) if len(m.ep_success_buffer) else float("nan"),
            })
            self._report()

        def _on_training_end(self) -> None:
            self._report()

    return Budget()


def train_ppo(
    weights: Sequence[float],
    total_timesteps: int,
    budget_s: float | None = None,
    n_envs: int = 16,
    n_steps: int = 128,
    vec: str = "batched",
    seed: int = 0,
    ppo_kwargs: dict | None = None,
    env_kwargs: dict | None = None,
    tensorboard_log: str | Path | None = None,
    tb_log_name: str = "PPO",
    progress: Callable[[int], None] | None = None,
) -> TrainResult:
    """Train ``PPO("MlpPolicy", env)`` on the env scalarised with ``weights``.

    Stops after ``total_timesteps`` env steps or ``budget_s`` seconds of wall clock,
    whichever comes first (a rollout cut short by the budget is dropped, as SB3 does, but
    its steps are counted: they were spent). ``ppo_kwargs`` go to ``PPO`` unchanged
    (SB3's defaults otherwise); ``n_steps`` is per lane, so a rollout holds
    ``n_envs * n_steps`` samples (16 x 128 = SB3's default 2048). ``progress(n)`` is called
    with the number of new env steps after every rollout.
    """
    from stable_baselines3 import PPO

    if not isinstance(total_timesteps, (int, np.integer)) or total_timesteps < 1:
        raise ValueError(f"total_timesteps must be a positive int, got {total_timesteps!r}")
    if budget_s is not None and not budget_s > 0:
        raise ValueError(f"budget_s must be positive seconds or None, got {budget_s!r}")
    kwargs = dict(ppo_kwargs or {})
    for reserved in ("env", "policy", "n_steps", "seed", "tensorboard_log"):
        if reserved in kwargs:
            raise ValueError(f"ppo_kwargs may not set {reserved!r}; it has its own argument")
    t0 = time.perf_counter()
    env = make_vec_env(vec, n_envs, weights, seed, **(env_kwargs or {}))
    model = PPO("MlpPolicy", env, n_steps=n_steps, seed=seed, tensorboard_log=None if tensorboard_log is None else str(tensorboard_log),
                device="cpu", verbose=0, **kwargs)
    history: list[dict] = []
    callback = _budget_callback(budget_s, progress, history, t0)
    model.learn(total_timesteps=int(total_timesteps), callback=callback, tb_log_name=tb_log_name)
    env.close()
    return TrainResult(model, int(model.num_timesteps), time.perf_counter() - t0,
                       "budget" if callback.out_of_time else "timesteps", history)


# ---- policies and their evaluation ---------------------------------------------------------
@dataclass(frozen=True)
class Policy:
    """A named deterministic policy: ``act(obs (n, obs_dim)) -> action (n, 3)`` for ``obs_mode``."""

    name: str
    obs_mode: str
    act: Callable[[np.ndarray], np.ndarray]


def sb3_policy(policy, name: str, obs_mode: str) -> Policy:
    """Wrap an SB3 model or policy: its deterministic action (the Gaussian's mean, clipped)."""
    expected = core.obs_dim(obs_mode)
    shape = policy.observation_space.shape
    if shape != (expected,):
        raise ValueError(f"policy {name!r} takes observations of shape {shape}, obs_mode {obs_mode!r} gives ({expected},)")
    return Policy(name, obs_mode, lambda obs: policy.predict(obs, deterministic=True)[0])


def ffnn_policy(net, name: str) -> Policy:
    """Wrap an :class:`~assistive_arm_gym.controller.FFNN` controller."""
    return Policy(name, net.obs_mode, net.act)


def load_ppo_policy(path: str | Path, obs_mode: str, spec: ArmSpec | None = None, cfg: core.ObjectiveConfig | None = None):
    """The ``MlpPolicy`` network of an SB3 PPO zip, without unpickling anything.

    ``PPO.load`` would cloudpickle-load the zip's ``data``; this reads only the weights
    (torch ``weights_only=True``) into SB3's default ``ActorCriticPolicy`` built for this
    env's spaces, so a zip from elsewhere cannot run code. Raises ``ValueError`` if the
    weights do not fit (another observation mode, a custom net_arch).
    """
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.common.save_util import load_from_zip_file

    from .envs.reach_env import make_spaces

    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such PPO model file")
    try:
        _, params, _ = load_from_zip_file(path, load_data=False, device="cpu")
    except Exception as exc:  # zipfile, torch and SB3 each raise their own
        raise ValueError(f"{path}: not a readable SB3 model zip ({exc})") from None
    if not params or "policy" not in params:
        raise ValueError(f"{path}: SB3 zip without policy weights")
    obs_space, act_space, _ = make_spaces(spec or ArmSpec(), cfg or core.ObjectiveConfig(), obs_mode)
    policy = ActorCriticPolicy(obs_space, act_space, lambda _: 0.0)
    try:
        policy.load_state_dict(params["policy"], strict=True)
    except RuntimeError as exc:
        raise ValueError(f"{path}: weights do not fit SB3's default MlpPolicy for obs_mode {obs_mode!r} ({exc})") from None
    policy.set_training_mode(False)
    return policy


def evaluate_policies(
    policies: Sequence[Policy],
    tasks: Sequence[Task],
    spec: ArmSpec | None = None,
    cfg: core.ObjectiveConfig | None = None,
    max_steps: int = MAX_EPISODE_STEPS,
) -> Evaluation:
    """Every policy on every task: P x K lanes of the core stepped together, float64.

    Lane ``p * K + k`` is policy p on task k; each step every policy acts on its K lanes'
    observations, then one :func:`core.step` advances all lanes (done lanes stay frozen).
    Returns the evaluator's :class:`~assistive_arm_gym.evaluator.Evaluation`, same fields
    and meanings as :func:`~assistive_arm_gym.evaluator.evaluate_population`, except that
    ``steps`` counts only the steps of lanes still running (= Σ f_time over all lanes).
    """
    spec = spec or ArmSpec()
    cfg = cfg or core.ObjectiveConfig()
    policies, tasks = list(policies), list(tasks)
    if not policies:
        raise ValueError("need at least one policy")
    if not tasks:
        raise ValueError("need at least one task")
    for pol in policies:
        core.obs_dim(pol.obs_mode)
    P, K = len(policies), len(tasks)
    start_q = np.tile(np.array([t.start_q for t in tasks], dtype=np.float64), (P, 1))
    goal = np.tile(np.array([t.goal for t in tasks], dtype=np.float64), (P, 1))
    lanes = core.Lanes.start(spec, start_q, goal, dtype=np.float64)
    modes = sorted({pol.obs_mode for pol in policies})
    actions = np.zeros((P * K, 3))
    simulated = 0
    for _ in range(max_steps):
        active = ~lanes.done
        if not active.any():
            break
        obs = {m: core.observe(lanes, m, cfg) for m in modes}
        for p, pol in enumerate(policies):
            lo, hi = p * K, (p + 1) * K
            if not active[lo:hi].any():
                continue
            a = np.asarray(pol.act(obs[pol.obs_mode][lo:hi]), dtype=np.float64)
            if a.shape != (K, 3) or not np.all(np.isfinite(a)):
                raise ValueError(f"policy {pol.name!r} returned actions of shape {a.shape} (want ({K}, 3)) or non-finite values")
            actions[lo:hi] = a
        simulated += int(active.sum())
        core.step(lanes, actions, spec, cfg)
    return Evaluation.from_lanes(lanes, P, K, cfg, simulated, task_major=False)


# ---- set indicators ------------------------------------------------------------------------
def _as_points(F) -> np.ndarray:
    F = np.asarray(F, dtype=np.float64)
    if F.ndim != 2 or F.shape[1] != 3:
        raise ValueError(f"objective values must have shape (n, 3), got {F.shape}")
    if not np.all(np.isfinite(F)):
        raise ValueError("objective values must be finite")
    return F


def asf_pick(F, weights, scales=OBJECTIVE_SCALES) -> int:
    """Index of the row of ``F`` that pymoo's ``ASF`` picks for preference ``weights``.

    Objectives are divided by ``scales`` (the same normalisation as the PPO reward, so the
    pick answers the question PPO was trained on) and measured from the utopian point 0
    (every objective is ≥ 0). pymoo's ASF divides by its weights, so a preference ``w`` is
    passed as ``1 / w``: the larger ``w_i``, the less objective i may grow.
    """
    from pymoo.decomposition.asf import ASF

    F = _as_points(F)
    if len(F) == 0:
        raise ValueError("cannot pick from an empty set")
    scalar_weights(weights, scales)  # raises on bad weights or scales
    w = np.asarray(weights, dtype=np.float64)
    w = w / w.sum()
    Fn = F / np.asarray(scales, dtype=np.float64)
    return int(np.argmin(ASF().do(Fn, 1.0 / np.maximum(w, 1e-6), utopian_point=np.zeros(3))))


def weight_spread(n_partitions: int = 12) -> np.ndarray:
    """Evenly spread preferences on the simplex (pymoo's Das-Dennis), shape (n, 3)."""
    from pymoo.util.ref_dirs import get_reference_directions

    if not isinstance(n_partitions, (int, np.integer)) or n_partitions < 1:
        raise ValueError(f"n_partitions must be a positive int, got {n_partitions!r}")
    return get_reference_directions("das-dennis", 3, n_partitions=int(n_partitions))


def linear_utility(F, W, scales=OBJECTIVE_SCALES) -> np.ndarray:
    """``u[j, i] = -Σ_c W[j, c] F[i, c] / scales[c]``: policy i's utility under preference j."""
    F = _as_points(F)
    W = np.atleast_2d(np.asarray(W, dtype=np.float64))
    if W.shape[1] != 3 or np.any(W < 0):
        raise ValueError(f"preferences must be non-negative, shape (n, 3), got {W.shape}")
    return -(W / np.asarray(scales, dtype=np.float64)) @ F.T


def expected_utility(F_select, F_score, W, scales=OBJECTIVE_SCALES) -> float:
    """Mean over preferences ``W`` of the utility of the policy a user would pick.

    For each preference the user picks the best policy by ``F_select`` (e.g. objectives on
    the training tasks) and gets its utility on ``F_score`` (e.g. held-out tasks), so the
    choice never peeks at the tasks it is scored on. Pass the same array twice for the
    plain expected utility ``mean_w max_i u(F_i, w)``.
    """
    F_select, F_score = _as_points(F_select), _as_points(F_score)
    if F_select.shape != F_score.shape or len(F_select) == 0:
        raise ValueError(f"F_select and F_score must be the same non-empty (n, 3), got {F_select.shape} and {F_score.shape}")
    pick = np.argmax(linear_utility(F_select, W, scales), axis=1)
    score = linear_utility(F_score, W, scales)
    return float(score[np.arange(len(pick)), pick].mean())


# ---- run directories ----------------------------------------------------------------------
@dataclass
class RunSet:
    """The policies of one run directory, ready to evaluate.

    ``rows`` are the run's ``front.csv`` rows (dicts of strings) in the order of ``policies``;
    ``weights`` (n, 3) is each PPO policy's profile preference (NaN for MOEA controllers).
    """

    kind: str
    path: Path
    config: dict
    tasks: dict
    rows: list[dict]
    policies: list[Policy]
    spec: ArmSpec
    objective: core.ObjectiveConfig

    @property
    def weights(self) -> np.ndarray:
        keys = ("w_time", "w_distance", "w_stability")
        return np.array([[float(r.get(k, "nan")) for k in keys] for r in self.rows]).reshape(-1, 3)


def _read_run(path: str | Path, kind: str) -> tuple[Path, dict, dict, list[dict]]:
    import csv
    import json

    path = Path(path)
    missing = [n for n in ("config.json", "tasks.json", "front.csv") if not (path / n).is_file()]
    if missing:
        raise ValueError(f"{path}: not a finished {kind} run directory (missing {', '.join(missing)})")
    config = json.loads((path / "config.json").read_text())
    tasks = json.loads((path / "tasks.json").read_text())
    if not isinstance(tasks, dict) or not {"train", "heldout"} <= set(tasks):
        raise ValueError(f"{path}/tasks.json: expected an object with 'train' and 'heldout' task lists")
    with open(path / "front.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    return path, config, tasks, rows


def _spec_objective(path: Path, config: dict) -> tuple[ArmSpec, core.ObjectiveConfig]:
    try:
        return ArmSpec.from_dict(config["spec"]), core.ObjectiveConfig.from_dict(config["objective"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{path}/config.json: no usable 'spec' and 'objective' ({exc})") from None


def load_moea_run(path: str | Path) -> RunSet:
    """A MOEA run directory: ``front.csv`` rows and their ``controllers/<id>.safetensors``."""
    from .controller import load_controller

    path, config, tasks, rows = _read_run(path, "MOEA")
    spec, objective = _spec_objective(path, config)
    policies = []
    for r in rows:
        file = path / "controllers" / f"{r['id']}.safetensors"
        policies.append(ffnn_policy(load_controller(file), str(r["id"])))
    return RunSet("moea", path, config, tasks, rows, policies, spec, objective)


def load_ppo_run(path: str | Path) -> RunSet:
    """A PPO run directory written by ``training/rl_baseline.py``: rows and ``models/<id>.zip``."""
    path, config, tasks, rows = _read_run(path, "PPO")
    spec, objective = _spec_objective(path, config)
    policies = []
    for r in rows:
        net = load_ppo_policy(path / "models" / f"{r['id']}.zip", r["obs_mode"], spec, objective)
        policies.append(sb3_policy(net, str(r["id"]), r["obs_mode"]))
    return RunSet("ppo", path, config, tasks, rows, policies, spec, objective)


# ---- the comparison ------------------------------------------------------------------------
@dataclass
class Comparison:
    """Both sets evaluated by :func:`evaluate_policies` on the same tasks, and the indicators."""

    moea: RunSet
    ppo: RunSet
    heldout: Evaluation
    train: Evaluation
    asf_ids: list[int]
    asf_weights: np.ndarray
    asf_profiles: list[str]
    indicators: dict
    budgets: dict
    notes: list[str]
    hv_scale: np.ndarray
    hv_ref: np.ndarray
    utility_weights: np.ndarray


def compare_runs(moea_dir, ppo_dir, budget_minutes: float = 10.0, budget_tolerance: float = 0.1,
                 n_partitions: int = 12, max_heldout: int = 0) -> Comparison:
    """Evaluate a MOEA run and a PPO run on the MOEA run's tasks and compute the indicators.

    * Tasks: the MOEA run's ``tasks.json``; ``train`` is used only to choose (ASF picks and
      the choice inside the expected utility), ``heldout`` to score.
    * HV: pymoo ``HV`` on held-out mean objectives under the MOEA run's
      ``hv_normalisation`` (one scale and reference point for both sets); also for the
      ASF picks (as many MOEA controllers as there are PPO profiles) and PPO per seed.
    * Expected utility: over ``weight_spread(n_partitions)``, linear utility (the PPO return).
    """
    moea, ppo = load_moea_run(moea_dir), load_ppo_run(ppo_dir)
    if moea.spec != ppo.spec:
        raise ValueError(f"the runs simulate different arms ({moea.path} vs {ppo.path}: 'spec' in config.json differs)")
    if moea.objective != ppo.objective:
        raise ValueError(f"the runs measure different objectives ({moea.path} vs {ppo.path}: 'objective' in config.json differs)")
    if not ppo.policies:
        raise ValueError(f"{ppo.path}: front.csv holds no PPO policy")
    from .tasks import tasks_from_json

    train_tasks = tasks_from_json(moea.tasks["train"])
    heldout_tasks = tasks_from_json(moea.tasks["heldout"])
    if max_heldout:
        heldout_tasks = heldout_tasks[:max_heldout]
    if not heldout_tasks or not train_tasks:
        raise ValueError(f"{moea.path}/tasks.json: needs training and held-out tasks")
    notes = []
    same_train = tasks_from_json(ppo.tasks["train"]) == train_tasks
    if not same_train:
        notes.append("The PPO run's front.csv was measured on other training tasks than the MOEA's; "
                     "here both are re-evaluated on the MOEA run's tasks.")
    policies = moea.policies + ppo.policies
    ev_train = evaluate_policies(policies, train_tasks, moea.spec, moea.objective)
    ev_held = evaluate_policies(policies, heldout_tasks, moea.spec, moea.objective)
    n_moea = len(moea.policies)
    if n_moea:
        err = _reproduction_error(moea.rows, ev_train.objectives[:n_moea])
        notes.append(f"Re-evaluating the MOEA front on its training tasks reproduces its front.csv to a relative {err:.1e}.")

    from .moea import HV_REF, HV_SCALE, hypervolume

    hvn = moea.config.get("hv_normalisation")
    if hvn:
        hv_scale, hv_ref = np.asarray(hvn["scale"], float), np.asarray(hvn["ref_point"], float)
    else:
        hv_scale, hv_ref = HV_SCALE.astype(float), HV_REF.astype(float)
        notes.append("The MOEA config.json has no hv_normalisation; the package's HV_SCALE and HV_REF are used.")

    asf_weights = np.unique(ppo.weights, axis=0)
    if not np.all(np.isfinite(asf_weights)):
        raise ValueError(f"{ppo.path}/front.csv: every PPO row needs its profile weights w_time, w_distance, w_stability")
    asf_ids = [asf_pick(ev_train.objectives[:n_moea], w) for w in asf_weights] if n_moea else []
    asf_profiles = []
    for w in asf_weights:
        names = dict.fromkeys(r.get("profile", "") for r, pw in zip(ppo.rows, ppo.weights) if np.array_equal(pw, w))
        asf_profiles.append("/".join(n for n in names if n) or "/".join(f"{v:.3g}" for v in w))
    if same_train:
        err = _reproduction_error(ppo.rows, ev_train.objectives[n_moea:])
        notes.append(f"Re-evaluating the PPO models from their zips on the same training tasks reproduces the PPO "
                     f"front.csv to a relative {err:.1e}.")
    W = weight_spread(n_partitions)
    seeds = [r["seed"] for r in ppo.rows]

    feasible = ev_train.success.all(axis=1)  # the MOEA's own rule for a valid controller

    def indicators(idx: np.ndarray) -> tuple[float, float]:
        if not len(idx):
            return 0.0, float("nan")
        return (hypervolume(ev_held.objectives[idx], hv_scale, hv_ref),
                expected_utility(ev_train.objectives[idx], ev_held.objectives[idx], W))

    def block(idx: np.ndarray, label: str) -> dict:
        """Indicators of the policies ``idx`` (indices into the joint evaluation), all and feasible only."""
        hv, eu = indicators(idx)
        ok = idx[feasible[idx]]
        hv_ok, eu_ok = indicators(ok)
        return {"set": label, "size": len(idx), "hv": hv, "eu": eu, "feasible": len(ok), "hv_feasible": hv_ok,
                "eu_feasible": eu_ok, "success": float(ev_held.success_rate[idx].mean()) if len(idx) else float("nan")}

    moea_idx, ppo_idx = np.arange(n_moea), np.arange(n_moea, len(policies))
    picks = np.unique(asf_ids).astype(int)
    ind = {"moea_front": block(moea_idx, "MOEA front (all)"),
           "moea_asf": block(picks, "MOEA, ASF picks at the PPO weights"),
           "ppo": block(ppo_idx, "PPO (all policies)")}
    by_seed = [ppo_idx[[i for i, x in enumerate(seeds) if x == s]] for s in dict.fromkeys(seeds)]
    if len(by_seed) > 1:
        blocks = [block(idx, "") for idx in by_seed]
        row = {"set": f"PPO, one seed's policies (mean ± sd over {len(by_seed)} seeds)", "size": len(by_seed[0]),
               "feasible": float(np.mean([b["feasible"] for b in blocks])), "success": ind["ppo"]["success"]}
        for key in ("hv", "eu", "hv_feasible", "eu_feasible"):
            vals = np.array([b[key] for b in blocks])
            row[key] = float(np.mean(vals))  # nan if any seed has no feasible policy: shown as "–"
            row[key + "_sd"] = float(np.std(vals, ddof=1))
        ind["ppo_per_seed"] = row

    b_m = {"wall_clock_s": moea.config.get("wall_clock_s"), "env_steps": moea.config.get("env_steps")}
    b_p = {"wall_clock_s": ppo.config.get("wall_clock_s"), "env_steps": ppo.config.get("env_steps")}
    equal, verdict = budget_verdict(b_m["wall_clock_s"], b_p["wall_clock_s"], budget_minutes * 60.0, budget_tolerance)
    if not equal:
        verdict += f"; to give PPO the MOEA's wall clock, rerun it with `--match {moea.path}`"
    budgets = {"nominal_s": budget_minutes * 60.0, "tolerance": budget_tolerance, "moea": b_m, "ppo": b_p,
               "equal": equal, "verdict": verdict}
    m_plat = (moea.config.get("machine") or {}).get("platform")
    p_plat = (ppo.config.get("machine") or {}).get("platform")
    budgets["same_machine"] = m_plat is not None and m_plat == p_plat
    return Comparison(moea, ppo, ev_held, ev_train, asf_ids, asf_weights, asf_profiles, ind, budgets, notes, hv_scale, hv_ref, W)


def _reproduction_error(rows: list[dict], F: np.ndarray) -> float:
    """Largest relative difference between the objectives a front.csv reports and ``F``."""
    reported = np.array([[float(r[k]) for k in core.OBJECTIVE_NAMES] for r in rows])
    return float(np.max(np.abs(reported - F) / np.maximum(np.abs(reported), 1e-9)))


def budget_verdict(moea_s: float | None, ppo_s: float | None, nominal_s: float, tolerance: float = 0.1) -> tuple[bool, str]:
    """Whether two wall-clock spends count as one budget, and a sentence saying so.

    Equal: within ``tolerance`` (a fraction) of each other; "as intended" when both are
    also within ``tolerance`` of ``nominal_s``.
    """
    if moea_s is None or ppo_s is None:
        return False, "a run does not record its wall clock (wall_clock_s), so the budgets cannot be compared"
    moea_s, ppo_s = float(moea_s), float(ppo_s)
    if abs(moea_s - ppo_s) > tolerance * max(moea_s, ppo_s):
        return False, (f"NOT an equal-budget comparison: the MOEA spent {moea_s:.1f} s, PPO {ppo_s:.1f} s "
                       f"(more than {tolerance:.0%} apart)")
    if all(abs(w - nominal_s) <= tolerance * nominal_s for w in (moea_s, ppo_s)):
        return True, f"Equal wall-clock budgets of about {nominal_s / 60:g} min each, as intended ({moea_s:.0f} s vs {ppo_s:.0f} s)"
    return True, (f"Equal wall-clock budgets ({moea_s:.1f} s vs {ppo_s:.1f} s), but not the intended "
                  f"{nominal_s / 60:g} min each")


def _fmt(x, spec=".4f") -> str:
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return "–"
    return format(x, spec)


def write_comparison(cmp: Comparison, out: str | Path) -> Path:
    """Write ``comparison.md``, ``comparison.csv`` and ``figures/`` into ``out``; returns the .md path."""
    import csv

    out = Path(out)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    moea, ppo, held, train = cmp.moea, cmp.ppo, cmp.heldout, cmp.train
    n_m = len(moea.policies)
    picked: dict[int, list[str]] = {}
    for i, name in zip(cmp.asf_ids, cmp.asf_profiles):
        picked.setdefault(int(i), []).append(name)
    rows = []
    for i, pol in enumerate(moea.policies + ppo.policies):
        is_ppo = i >= n_m
        r = ppo.rows[i - n_m] if is_ppo else moea.rows[i]
        rows.append({
            "side": "ppo" if is_ppo else "moea", "id": pol.name,
            "profile": r.get("profile", ""), "seed": r.get("seed", ""),
            "asf_pick_for": "" if is_ppo else " and ".join(picked.get(i, [])),
            "heldout_success": held.success_rate[i],
            **{f"heldout_{k}": held.objectives[i, c] for c, k in enumerate(core.OBJECTIVE_NAMES)},
            "train_success": train.success_rate[i],
            **{f"train_{k}": train.objectives[i, c] for c, k in enumerate(core.OBJECTIVE_NAMES)},
        })
    with open(out / "comparison.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()} for r in rows)
    _plot_pareto(cmp, out / "figures" / "pareto.png")
    _plot_success(cmp, out / "figures" / "success.png")

    b = cmp.budgets
    K_h, K_t = held.success.shape[1], train.success.shape[1]
    L = [f"# MOEA vs PPO: `{moea.path.name}` vs `{ppo.path.name}`", "",
         f"Both sets evaluated by the same evaluator (`assistive_arm_gym.rl.evaluate_policies`: every policy x task "
         f"as lanes of the simulation core, float64, deterministic policies) on the MOEA run's {K_h} held-out tasks; "
         f"its {K_t} training tasks serve only to choose (ASF picks, the choice inside the expected utility). "
         "Objectives are means over tasks; a task not reached counts with f_time = the 200-step limit and "
         "f_distance including the distance left.", "",
         "## Budgets", "",
         f"**{b['verdict']}.** Nominal budget: {b['nominal_s'] / 60:g} min per side on this machine"
         f"{'' if b['same_machine'] else ' (the two runs do not record the same machine)'}.", "",
         "| side | wall clock (s) | env steps |", "|---|---|---|",
         f"| MOEA | {_fmt(b['moea']['wall_clock_s'], '.1f')} | {_fmt(b['moea']['env_steps'], ',')} |",
         f"| PPO | {_fmt(b['ppo']['wall_clock_s'], '.1f')} | {_fmt(b['ppo']['env_steps'], ',')} |", "",
         "Wall clock is the search/training time each run recorded (MOEA: the search loop; PPO: all PPO runs "
         "including their env and model set-up), not the final evaluations. Env steps are arm-steps simulated.", "",
         "## Indicators (held-out tasks)", "",
         f"HV: pymoo `HV`, objectives divided by {cmp.hv_scale.tolist()} with reference point {cmp.hv_ref.tolist()} "
         "(the MOEA run's `hv_normalisation`), the same for every set. HV grows with set size, so the MOEA front is "
         "also cut to the controllers pymoo's `ASF` picks at the PPO profile weights (objectives / "
         "`OBJECTIVE_SCALES`, utopian point 0, chosen on training tasks). Expected utility (EU): mean over "
         f"{len(cmp.utility_weights)} Das-Dennis preferences w of -Σ w_i f_i / scale_i (the return PPO maximises), "
         "for the policy each w would choose on the training tasks; higher is better. An arm that never moves "
         "scores f_distance = f_stability = 0 at f_time = 200, which distance- and stability-heavy preferences "
         "like, so the table also gives HV and EU over the *feasible* policies only: those that reached every "
         "training task (the MOEA's own rule for a valid controller).", "",
         "| set | size | HV | EU | feasible | HV (feasible) | EU (feasible) | mean held-out success |",
         "|---|---|---|---|---|---|---|---|"]

    def cell(v: dict, key: str) -> str:
        return _fmt(v[key]) + (f" ± {_fmt(v[key + '_sd'])}" if key + "_sd" in v else "")

    for v in cmp.indicators.values():
        L.append(f"| {v['set']} | {v['size']} | {cell(v, 'hv')} | {cell(v, 'eu')} | {_fmt(v['feasible'], 'g')} | "
                 f"{cell(v, 'hv_feasible')} | {cell(v, 'eu_feasible')} | {_fmt(v['success'], '.1%')} |")
    L += ["", "## Policies (held-out tasks)", "",
          "| side | id | profile / ASF pick for | success | f_time | f_distance | f_stability |", "|---|---|---|---|---|---|---|"]
    shown = [r for r in rows if r["side"] == "ppo" or r["asf_pick_for"] or n_m <= 30]
    for r in shown:
        label = r["profile"] if r["side"] == "ppo" else (f"ASF pick for {r['asf_pick_for']}" if r["asf_pick_for"] else "")
        L.append(f"| {r['side'].upper()} | {r['id']} | {label} | {r['heldout_success']:.1%} | {r['heldout_f_time']:.1f} | "
                 f"{r['heldout_f_distance']:.4f} | {r['heldout_f_stability']:.3f} |")
    if len(shown) < len(rows):
        L.append(f"\n({len(rows) - len(shown)} more MOEA controllers in `comparison.csv`.)")
    if not n_m:
        L.append("\nThe MOEA front is empty (no controller reached every training goal): its HV is 0.")
    L += ["", "## Figures", "", "![Pareto plot](figures/pareto.png)", "", "![Held-out success](figures/success.png)"]
    if cmp.notes:
        L += ["", "## Notes", ""] + [f"- {n}" for n in cmp.notes]
    md = out / "comparison.md"
    md.write_text("\n".join(L) + "\n")
    return md


def _plot_pareto(cmp: Comparison, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n_m = len(cmp.moea.policies)
    F = cmp.heldout.objectives
    Fm, Fp = F[:n_m], F[n_m:]
    picks = np.unique(cmp.asf_ids).astype(int)
    names = ("f_time (steps)", "f_distance (m)", "f_stability (m/s)")
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    profiles = [r.get("profile", "") for r in cmp.ppo.rows]
    colours = {p: f"C{i + 1}" for i, p in enumerate(dict.fromkeys(profiles))}
    for ax, (a, b) in zip(axes, ((0, 1), (0, 2), (1, 2))):
        if n_m:
            ax.scatter(Fm[:, a], Fm[:, b], s=14, c="0.6", label="MOEA front")
        if len(picks):
            ax.scatter(Fm[picks, a], Fm[picks, b], s=70, facecolors="none", edgecolors="C0", linewidths=1.8,
                       label="MOEA, ASF picks")
        for p in colours:
            idx = [i for i, x in enumerate(profiles) if x == p]
            ax.scatter(Fp[idx, a], Fp[idx, b], s=60, marker="^", c=colours[p], label=f"PPO {p}")
        ax.set_xlabel(names[a])
        ax.set_ylabel(names[b])
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("Held-out mean objectives (lower is better in each)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_success(cmp: Comparison, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n_m = len(cmp.moea.policies)
    rate = cmp.heldout.success_rate
    labels = [f"PPO {r.get('profile', '')} s{r.get('seed', '')}" for r in cmp.ppo.rows]
    values = list(rate[n_m:])
    colours = ["C1"] * len(values)
    for i, name in zip(cmp.asf_ids, cmp.asf_profiles):
        labels.append(f"MOEA {cmp.moea.policies[i].name} (ASF at {name})")
        values.append(rate[i])
        colours.append("C0")
    fig, ax = plt.subplots(figsize=(8, 0.4 * len(values) + 1.2))
    ax.barh(range(len(values)), values, color=colours)
    ax.set_yticks(range(len(values)), labels, fontsize=8)
    ax.set_xlim(0, 1)
    ax.set_xlabel("held-out success rate")
    ax.invert_yaxis()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
