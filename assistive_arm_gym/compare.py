"""Compare a MOEA run with an RL run (PPO or CAPQL): same evaluator, same held-out tasks, same indicators.

    python training/compare.py runs/paper runs/ppo                 # writes runs/ppo/comparison/
    python training/compare.py runs/paper runs/ppo --out report/   # elsewhere

Writes comparison.md (budgets, HV, ASF-matched HV, expected utility, per-policy table),
comparison.csv (every policy) and figures/pareto.png, figures/success.png, figures/learning_curves.png.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import tyro

from . import core
from .evaluator import Evaluation, Policy, evaluate_policies
from .indicators import HV_REF, HV_SCALE, asf_pick, expected_utility, hypervolume, non_dominated, weight_spread, wilson_interval
from .reference import SPACES, MinimumJerkPlanner
from .report.figures import new_figure, save_figure
from .runs import RunError, RunSet, load_run, read_csv, read_json, write_csv, write_text

REFERENCE_STEPS = tuple(range(4, 81, 2))
"""Durations (control periods) of the classical reference's sweep, as every MOEA run's reference.csv."""
NEVER_MOVES = Policy("never_moves", "paper", lambda obs: np.zeros((len(obs), 3)))
"""The arm that stands still: the trivial optimum of an unconstrained scalarised reward."""

__all__ = ["CompareConfig", "Comparison", "compare_runs", "budget_verdict", "write_comparison", "main"]


@dataclass(frozen=True)
class CompareConfig:
    """MOEA run vs PPO run on the MOEA run's held-out tasks."""

    moea_run: tyro.conf.Positional[str]
    """MOEA run directory (training/moea_ffnn.py)."""
    ppo_run: tyro.conf.Positional[str]
    """RL run directory (training/rl_baseline.py: PPO, or CAPQL with --algo capql)."""
    out: str | None = None
    """Where to write comparison.md and figures/ (default: <ppo_run>/comparison)."""
    budget_minutes: float = 10.0
    """The wall-clock budget per side the comparison is meant to be at; comparison.md says whether both runs kept it."""
    budget_tolerance: float = 0.1
    """Budgets within this fraction of each other (and of --budget-minutes) count as equal."""
    n_partitions: int = 12
    """Das-Dennis partitions of the preference simplex for the expected utility (12: 91 preferences)."""
    max_heldout: int = 0
    """Use only the first N held-out tasks (0: all)."""
    quick: bool = False
    """For tests: at most 20 held-out tasks and 4 partitions."""

    def __post_init__(self) -> None:
        if self.budget_minutes <= 0 or not 0 <= self.budget_tolerance < 1:
            raise ValueError("--budget-minutes must be > 0 and --budget-tolerance in [0, 1)")
        if self.n_partitions < 1 or self.max_heldout < 0:
            raise ValueError("--n-partitions must be >= 1 and --max-heldout >= 0")

    def effective(self) -> CompareConfig:
        if not self.quick:
            return self
        return replace(self, max_heldout=min(self.max_heldout or 20, 20), n_partitions=min(self.n_partitions, 4))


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
    reference_names: list[str]
    reference_idx: np.ndarray
    """Indices (into the joint evaluation) of the classical reference's front, then "never moves" is the last."""

    @property
    def rl(self) -> str:
        """The RL side's algorithm as tables name it ("PPO" or "CAPQL")."""
        return _rl_name(self.ppo)


def _rl_name(run: RunSet) -> str:
    """An RL run's algorithm as tables name it: its config.json's ``algo_name`` (runs before CAPQL: "PPO")."""
    return str(run.config.get("algo_name", "PPO"))


def compare_runs(
    moea_dir, ppo_dir, budget_minutes: float = 10.0, budget_tolerance: float = 0.1, n_partitions: int = 12, max_heldout: int = 0
) -> Comparison:
    """Evaluate a MOEA run and a PPO run on the MOEA run's tasks and compute the indicators.

    * Tasks: the MOEA run's ``tasks.json``; ``train`` is used only to choose (ASF picks and
      the choice inside the expected utility), ``heldout`` to score.
    * HV: pymoo ``HV`` on held-out mean objectives under the MOEA run's
      ``hv_normalisation`` (one scale and reference point for both sets); also for the
      ASF picks (as many MOEA controllers as there are PPO profiles) and PPO per seed.
    * Expected utility: over ``weight_spread(n_partitions)``, linear utility (the PPO return).
    """
    moea, ppo = load_run(moea_dir, "moea"), load_run(ppo_dir, "ppo")
    if moea.spec != ppo.spec:
        raise ValueError(f"the runs simulate different arms ({moea.path} vs {ppo.path}: 'spec' in config.json differs)")
    if moea.objective != ppo.objective:
        raise ValueError(f"the runs measure different objectives ({moea.path} vs {ppo.path}: 'objective' in config.json differs)")
    rl = _rl_name(ppo)
    if not ppo.policies:
        raise ValueError(f"{ppo.path}: front.csv holds no {rl} policy")
    train_tasks, heldout_tasks = moea.train_tasks, moea.heldout_tasks
    if max_heldout:
        heldout_tasks = heldout_tasks[:max_heldout]
    if not heldout_tasks or not train_tasks:
        raise ValueError(f"{moea.path}/tasks.json: needs training and held-out tasks")
    notes = []
    same_train = ppo.train_tasks == train_tasks
    if not same_train:
        notes.append(
            f"The {rl} run's front.csv was measured on other training tasks than the MOEA's; "
            "here both are re-evaluated on the MOEA run's tasks."
        )
    planners = [MinimumJerkPlanner(space, n, moea.spec) for space in SPACES for n in REFERENCE_STEPS]  # type: ignore[arg-type]
    policies = moea.policies + ppo.policies + planners + [NEVER_MOVES]
    ev_train = evaluate_policies(policies, train_tasks, moea.spec, moea.objective)
    ev_held = evaluate_policies(policies, heldout_tasks, moea.spec, moea.objective)
    n_moea, n_ppo = len(moea.policies), len(ppo.policies)
    ref_idx = n_moea + n_ppo + np.arange(len(planners))
    # the reference family's own front, chosen on the training tasks like the ASF picks
    ref_front = ref_idx[non_dominated(ev_train.objectives[ref_idx])]
    still_idx = np.array([len(policies) - 1])
    if n_moea:
        err = _reproduction_error(moea.front.F, ev_train.objectives[:n_moea])
        notes.append(f"Re-evaluating the MOEA front on its training tasks reproduces its front.csv to a relative {err:.1e}.")

    hvn = moea.config.get("hv_normalisation")
    if hvn:
        hv_scale, hv_ref = np.asarray(hvn["scale"], float), np.asarray(hvn["ref_point"], float)
    else:
        hv_scale, hv_ref = HV_SCALE.astype(float), HV_REF.astype(float)
        notes.append("The MOEA config.json has no hv_normalisation; the package's HV_SCALE and HV_REF are used.")

    asf_weights = np.unique(ppo.weights, axis=0)
    if not np.all(np.isfinite(asf_weights)):
        raise ValueError(f"{ppo.path}/front.csv: every {rl} row needs its profile weights w_time, w_distance, w_stability")
    asf_ids = [asf_pick(ev_train.objectives[:n_moea], w) for w in asf_weights] if n_moea else []
    asf_profiles = []
    for w in asf_weights:
        names = dict.fromkeys(r.get("profile", "") for r, pw in zip(ppo.rows, ppo.weights) if np.array_equal(pw, w))
        asf_profiles.append("/".join(n for n in names if n) or "/".join(f"{v:.3g}" for v in w))
    if same_train:
        err = _reproduction_error(ppo.front.F, ev_train.objectives[n_moea : n_moea + n_ppo])
        notes.append(
            f"Re-evaluating the {rl} models from their files on the same training tasks reproduces the {rl} "
            f"front.csv to a relative {err:.1e}."
        )
    W = weight_spread(n_partitions)
    seeds = [r["seed"] for r in ppo.rows]

    feasible = np.asarray(ev_train.success.all(axis=1), dtype=bool)  # the MOEA's own rule for a valid controller

    def indicators(idx: np.ndarray) -> tuple[float, float]:
        if not len(idx):
            return 0.0, float("nan")
        return (
            hypervolume(ev_held.objectives[idx], hv_scale, hv_ref),
            expected_utility(ev_train.objectives[idx], ev_held.objectives[idx], W),
        )

    def block(idx: np.ndarray, label: str) -> dict:
        """Indicators of the policies ``idx`` (indices into the joint evaluation), all and feasible only."""
        hv, eu = indicators(idx)
        ok = idx[feasible[idx]]
        hv_ok, eu_ok = indicators(ok)
        return {
            "set": label,
            "size": len(idx),
            "hv": hv,
            "eu": eu,
            "feasible": len(ok),
            "hv_feasible": hv_ok,
            "eu_feasible": eu_ok,
            "success": float(ev_held.success_rate[idx].mean()) if len(idx) else float("nan"),
        }

    moea_idx, ppo_idx = np.arange(n_moea), np.arange(n_moea, n_moea + n_ppo)
    picks = np.unique(asf_ids).astype(int)
    selected = moea.path / "selected.json"
    ids = moea.front.ids
    profile_picks = (
        np.unique([ids.index(s["id"]) for s in read_json(selected).values() if s.get("id") in ids]).astype(int)
        if selected.is_file()
        else np.zeros(0, int)
    )
    ind = {
        "moea_front": block(moea_idx, "MOEA front (all)"),
        "moea_picks": block(profile_picks, "MOEA, its profile picks (selected.json)"),
        "moea_asf": block(picks, f"MOEA, ASF picks at the {rl} weights"),
        "ppo": block(ppo_idx, f"{rl} (all policies)"),
        "reference": block(ref_front, "Classical reference (IK + minimum jerk, its front)"),
        "never_moves": block(still_idx, "Never moves"),
    }
    by_seed = [ppo_idx[[i for i, x in enumerate(seeds) if x == s]] for s in dict.fromkeys(seeds)]
    if len(by_seed) > 1:
        blocks = [block(idx, "") for idx in by_seed]
        row = {
            "set": f"{rl}, one seed's policies (mean ± sd over {len(by_seed)} seeds)",
            "size": len(by_seed[0]),
            "feasible": float(np.mean([b["feasible"] for b in blocks])),
            "success": ind["ppo"]["success"],
        }
        for key in ("hv", "eu", "hv_feasible", "eu_feasible"):
            vals = np.array([b[key] for b in blocks])
            row[key] = float(np.mean(vals))  # nan if any seed has no feasible policy: shown as "–"
            row[key + "_sd"] = float(np.std(vals, ddof=1))
        ind["ppo_per_seed"] = row

    b_m = {"wall_clock_s": moea.config.get("wall_clock_s"), "env_steps": moea.config.get("env_steps")}
    b_p = {"wall_clock_s": ppo.config.get("wall_clock_s"), "env_steps": ppo.config.get("env_steps")}
    equal, verdict = budget_verdict(b_m["wall_clock_s"], b_p["wall_clock_s"], budget_minutes * 60.0, budget_tolerance, rl)
    if not equal:
        verdict += f"; to give {rl} the MOEA's wall clock, rerun it with `--match {moea.path}`"
    budgets = {
        "nominal_s": budget_minutes * 60.0,
        "tolerance": budget_tolerance,
        "moea": b_m,
        "ppo": b_p,
        "equal": equal,
        "verdict": verdict,
    }
    m_plat = (moea.config.get("machine") or {}).get("platform")
    p_plat = (ppo.config.get("machine") or {}).get("platform")
    budgets["same_machine"] = m_plat is not None and m_plat == p_plat
    return Comparison(
        moea,
        ppo,
        ev_held,
        ev_train,
        asf_ids,
        asf_weights,
        asf_profiles,
        ind,
        budgets,
        notes,
        hv_scale,
        hv_ref,
        W,
        [policies[i].name for i in ref_front],
        ref_front,
    )


def _reproduction_error(reported: np.ndarray, F: np.ndarray) -> float:
    """Largest relative difference between the objectives a front.csv reports and ``F``."""
    return float(np.max(np.abs(reported - F) / np.maximum(np.abs(reported), 1e-9)))


def budget_verdict(
    moea_s: float | None, ppo_s: float | None, nominal_s: float, tolerance: float = 0.1, rl: str = "PPO"
) -> tuple[bool, str]:
    """Whether two wall-clock spends count as one budget, and a sentence saying so.

    Equal: within ``tolerance`` (a fraction) of each other; "as intended" when both are
    also within ``tolerance`` of ``nominal_s``.
    """
    if moea_s is None or ppo_s is None:
        return False, "a run does not record its wall clock (wall_clock_s), so the budgets cannot be compared"
    moea_s, ppo_s = float(moea_s), float(ppo_s)
    if abs(moea_s - ppo_s) > tolerance * max(moea_s, ppo_s):
        return False, (
            f"NOT an equal-budget comparison: the MOEA spent {moea_s:.1f} s, {rl} {ppo_s:.1f} s (more than {tolerance:.0%} apart)"
        )
    if all(abs(w - nominal_s) <= tolerance * nominal_s for w in (moea_s, ppo_s)):
        return (
            True,
            f"Equal wall-clock budgets of about {nominal_s / 60:g} min each, as intended ({moea_s:.0f} s vs {ppo_s:.0f} s)",
        )
    return True, (f"Equal wall-clock budgets ({moea_s:.1f} s vs {ppo_s:.1f} s), but not the intended {nominal_s / 60:g} min each")


def _fmt(x, spec=".4f") -> str:
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return "–"
    return format(x, spec)


def write_comparison(cmp: Comparison, out: str | Path) -> Path:
    """Write ``comparison.md``, ``comparison.csv`` and ``figures/`` into ``out``; returns the .md path."""
    out = Path(out)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    moea, ppo, held, train, rl = cmp.moea, cmp.ppo, cmp.heldout, cmp.train, cmp.rl
    n_m = len(moea.policies)
    picked: dict[int, list[str]] = {}
    for i, name in zip(cmp.asf_ids, cmp.asf_profiles):
        picked.setdefault(int(i), []).append(name)
    rows = []
    K_h = held.success.shape[1]
    lo, hi = wilson_interval(held.success.sum(axis=1), K_h)
    n_p = len(ppo.policies)
    named = [(i, p.name) for i, p in enumerate(moea.policies + ppo.policies)]
    named += [(int(i), cmp.reference_names[k]) for k, i in enumerate(cmp.reference_idx)]
    named.append((len(held.success_rate) - 1, NEVER_MOVES.name))
    for i, name in named:
        side = "moea" if i < n_m else "ppo" if i < n_m + n_p else "baseline"
        r = moea.rows[i] if side == "moea" else ppo.rows[i - n_m] if side == "ppo" else {}
        rows.append(
            {
                "side": side,
                "id": name,
                "profile": r.get("profile", "") if side != "baseline" else ("reference" if i != named[-1][0] else "never moves"),
                "seed": r.get("seed", ""),
                "asf_pick_for": " and ".join(picked.get(i, [])) if side == "moea" else "",
                "heldout_success": held.success_rate[i],
                "heldout_success_low": float(lo[i]),
                "heldout_success_high": float(hi[i]),
                **{f"heldout_{k}": held.objectives[i, c] for c, k in enumerate(core.OBJECTIVE_NAMES)},
                "train_success": train.success_rate[i],
                **{f"train_{k}": train.objectives[i, c] for c, k in enumerate(core.OBJECTIVE_NAMES)},
            }
        )
    write_csv(
        out / "comparison.csv",
        list(rows[0]),
        [{k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()} for r in rows],
    )
    _plot_pareto(cmp, out / "figures" / "pareto.png")
    _plot_success(cmp, out / "figures" / "success.png")
    _plot_curves(cmp, out / "figures" / "learning_curves.png")

    b = cmp.budgets
    K_t = train.success.shape[1]
    L = [
        f"# MOEA vs {rl}: `{moea.path.name}` vs `{ppo.path.name}`",
        "",
        f"Both sets evaluated by the same evaluator (`assistive_arm_gym.evaluator.evaluate_policies`: every policy x task "
        f"as lanes of the simulation core, float64, deterministic policies) on the MOEA run's {K_h} held-out tasks; "
        f"its {K_t} training tasks serve only to choose (ASF picks, the choice inside the expected utility). "
        "Objectives are means over tasks; a task not reached counts with f_time = the 200-step limit and "
        "f_distance including the distance left.",
        "",
        "## Budgets",
        "",
        f"**{b['verdict']}.** Nominal budget: {b['nominal_s'] / 60:g} min per side on this machine"
        f"{'' if b['same_machine'] else ' (the two runs do not record the same machine)'}.",
        "",
        "| side | wall clock (s) | env steps |",
        "|---|---|---|",
        f"| MOEA | {_fmt(b['moea']['wall_clock_s'], '.1f')} | {_fmt(b['moea']['env_steps'], ',')} |",
        f"| {rl} | {_fmt(b['ppo']['wall_clock_s'], '.1f')} | {_fmt(b['ppo']['env_steps'], ',')} |",
        "",
        f"Wall clock is the search/training time each run recorded (MOEA: the search loop; {rl}: all {rl} runs "
        "including their env and model set-up), not the final evaluations. Env steps are arm-steps simulated.",
        "",
        "## Indicators (held-out tasks)",
        "",
        f"HV: pymoo `HV`, objectives divided by {cmp.hv_scale.tolist()} with reference point {cmp.hv_ref.tolist()} "
        "(the MOEA run's `hv_normalisation`), the same for every set. HV grows with set size, so the MOEA front is "
        f"also cut to the controllers pymoo's `ASF` picks at the {rl} profile weights (objectives / "
        "`OBJECTIVE_SCALES`, utopian point 0, chosen on training tasks). Expected utility (EU): mean over "
        f"{len(cmp.utility_weights)} Das-Dennis preferences w of -Σ w_i f_i / scale_i (the return the RL side maximises), "
        "for the policy each w would choose on the training tasks; higher is better. An arm that never moves "
        "scores f_distance = f_stability = 0 at f_time = 200, which distance- and stability-heavy preferences "
        "like, so the table also gives HV and EU over the *feasible* policies only: those that reached every "
        "training task (the MOEA's own rule for a valid controller).",
        "",
        "| set | size | HV | EU | feasible | HV (feasible) | EU (feasible) | mean held-out success |",
        "|---|---|---|---|---|---|---|---|",
    ]

    def cell(v: dict, key: str) -> str:
        return _fmt(v[key]) + (f" ± {_fmt(v[key + '_sd'])}" if key + "_sd" in v else "")

    for v in cmp.indicators.values():
        L.append(
            f"| {v['set']} | {v['size']} | {cell(v, 'hv')} | {cell(v, 'eu')} | {_fmt(v['feasible'], 'g')} | "
            f"{cell(v, 'hv_feasible')} | {cell(v, 'eu_feasible')} | {_fmt(v['success'], '.1%')} |"
        )
    L += [
        "",
        "## Policies (held-out tasks)",
        "",
        "Success with its 95 % Wilson interval over the held-out tasks.",
        "",
        "| side | id | profile / ASF pick for | success (95 % CI) | f_time | f_distance | f_stability |",
        "|---|---|---|---|---|---|---|",
    ]
    shown = [r for r in rows if r["side"] != "moea" or r["asf_pick_for"] or n_m <= 30]
    for r in shown:
        label = r["profile"] if r["side"] != "moea" else (f"ASF pick for {r['asf_pick_for']}" if r["asf_pick_for"] else "")
        L.append(
            f"| {r['side'].upper()} | {r['id']} | {label} | {r['heldout_success']:.1%} "
            f"({r['heldout_success_low']:.1%}–{r['heldout_success_high']:.1%}) | {r['heldout_f_time']:.1f} | "
            f"{r['heldout_f_distance']:.4f} | {r['heldout_f_stability']:.3f} |"
        )
    if len(shown) < len(rows):
        L.append(f"\n({len(rows) - len(shown)} more MOEA controllers in `comparison.csv`.)")
    if not n_m:
        L.append("\nThe MOEA front is empty (no controller reached every training goal): its HV is 0.")
    L += ["", "## Figures", "", "![Pareto plot](figures/pareto.png)", "", "![Held-out success](figures/success.png)"]
    L += ["", "![Learning curves of both sides against wall clock](figures/learning_curves.png)"]
    if cmp.notes:
        L += ["", "## Notes", ""] + [f"- {n}" for n in cmp.notes]
    return write_text(out / "comparison.md", "\n".join(L) + "\n")


def _plot_pareto(cmp: Comparison, path: Path) -> None:
    n_m = len(cmp.moea.policies)
    F = cmp.heldout.objectives
    Fm, Fp = F[:n_m], F[n_m : n_m + len(cmp.ppo.policies)]
    Fr, Fs = F[cmp.reference_idx], F[-1]
    picks = np.unique(cmp.asf_ids).astype(int)
    names = ("f_time (steps)", "f_distance (m)", "f_stability (m/s)")
    fig = new_figure(15, 4.6)
    axes = fig.subplots(1, 3)
    profiles = [r.get("profile", "") for r in cmp.ppo.rows]
    colours = {p: f"C{i + 1}" for i, p in enumerate(dict.fromkeys(profiles))}
    for ax, (a, b) in zip(axes, ((0, 1), (0, 2), (1, 2))):
        if n_m:
            ax.scatter(Fm[:, a], Fm[:, b], s=14, c="0.6", label="MOEA front")
        if len(picks):
            ax.scatter(
                Fm[picks, a], Fm[picks, b], s=70, facecolors="none", edgecolors="C0", linewidths=1.8, label="MOEA, ASF picks"
            )
        for p in colours:
            idx = [i for i, x in enumerate(profiles) if x == p]
            ax.scatter(Fp[idx, a], Fp[idx, b], s=60, marker="^", c=colours[p], label=f"{cmp.rl} {p}")
        ax.scatter(Fr[:, a], Fr[:, b], s=30, marker="s", facecolors="none", edgecolors="k", label="classical reference")
        ax.scatter([Fs[a]], [Fs[b]], s=80, marker="x", c="r", label="never moves")
        ax.set_xlabel(names[a])
        ax.set_ylabel(names[b])
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("Held-out mean objectives (lower is better in each)")
    save_figure(fig, path)


def _plot_success(cmp: Comparison, path: Path) -> None:
    n_m = len(cmp.moea.policies)
    rate = cmp.heldout.success_rate
    labels = [f"{cmp.rl} {r.get('profile', '')} s{r.get('seed', '')}" for r in cmp.ppo.rows]
    values = list(rate[n_m : n_m + len(cmp.ppo.policies)])
    colours = ["C1"] * len(values)
    for i, name in zip(cmp.asf_ids, cmp.asf_profiles):
        labels.append(f"MOEA {cmp.moea.policies[i].name} (ASF at {name})")
        values.append(rate[i])
        colours.append("C0")
    fig = new_figure(8, 0.4 * len(values) + 1.2)
    ax = fig.subplots()
    ax.barh(range(len(values)), values, color=colours)
    ax.set_yticks(range(len(values)), labels, fontsize=8)
    ax.set_xlim(0, 1)
    ax.set_xlabel("held-out success rate")
    ax.invert_yaxis()
    save_figure(fig, path)


def main(argv: list[str] | None = None) -> int:
    """``compare.py`` / ``assistive-arm compare``: exit 0 written, 2 bad input."""
    try:
        cfg = tyro.cli(CompareConfig, args=argv, prog="compare.py", description=__doc__).effective()
        cmp = compare_runs(cfg.moea_run, cfg.ppo_run, cfg.budget_minutes, cfg.budget_tolerance, cfg.n_partitions, cfg.max_heldout)
        md = write_comparison(cmp, cfg.out or Path(cfg.ppo_run) / "comparison")
    except (RunError, ValueError, OSError, KeyError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"{md} written ({cmp.budgets['verdict']})")
    return 0


def _plot_curves(cmp: Comparison, path: Path) -> None:
    """Both sides against wall clock: the MOEA archive's hypervolume per generation (history.csv) and
    each PPO policy's held-out success during training (its history.csv's learning-curve points)."""
    fig = new_figure(12, 4.2)
    left, right = fig.subplots(1, 2, sharex=False)
    hist = cmp.moea.path / "history.csv"
    if hist.is_file():
        rows = read_csv(hist)
        left.plot([float(r["wall_s"]) for r in rows], [float(r["hypervolume"]) for r in rows], "C0-")
    left.set_xlabel("wall clock (s)")
    left.set_ylabel("archive hypervolume (training tasks)")
    left.set_title(f"MOEA {cmp.moea.path.name}", fontsize=10)
    hist = cmp.ppo.path / "history.csv"
    if hist.is_file():
        rows = [r for r in read_csv(hist) if r.get("heldout_success", "") != ""]
        for k, pid in enumerate(dict.fromkeys(r["id"] for r in rows)):
            mine = [r for r in rows if r["id"] == pid]
            right.plot(
                [float(r["wall_clock_s"]) for r in mine], [float(r["heldout_success"]) for r in mine], f"C{k % 10}-", label=pid
            )
        if rows:
            right.legend(fontsize=7, ncol=2)
    right.set_xlabel("wall clock of the run (s)")
    right.set_ylabel("held-out success (learning-curve tasks)")
    right.set_title(f"{cmp.rl} {cmp.ppo.path.name}", fontsize=10)
    for ax in (left, right):
        ax.grid(alpha=0.3)
    save_figure(fig, path)
