"""How well the search spends its evaluations: presets against single-population MOEAs.

    python bench/search.py                   # 112,000 evaluations each, seeds 0 1 2 (about 15 minutes)
    python bench/search.py --quick           # a tiny budget, for the tests
    python bench/search.py --overhead        # where the time goes: a paper-preset run and a 10-minute run

Every method searches the same problem (the run's training tasks of that seed, the paper's
59-weight controller, float32) under the same fixed hypervolume normalisation, through the
project's own island code (a single population is one island):

    paper        3 islands 500/500/400 x 80 generations, the paper's operators (Table 2)
    best         the best preset: 3 islands of 70 x 533 generations, sbx_pm1, first weights in [-0.1, 0.1],
                 the islands ranking on time-distance, distance-stability, time-stability
    best_push    the best preset's islands for 304 generations, then CMA-ES pushing the front's ends
                 (push_ends 312 / 875 / 312 generations of 32 for time / distance / stability)
    nsga2_1400   pymoo NSGA-II, one population of 1400 x 80 generations
    nsga2_100    pymoo NSGA-II, one population of 100 x 1120 generations (the best single size measured)
    nsga3_92     pymoo NSGA-III (91 Das-Dennis directions), 92 x 1217 generations
    smsemoa_100  pymoo SMS-EMOA, 100 x 1120 generations

The single populations start from the best preset's initial weights (uniform in [-0.1, 0.1]), so
that they differ from it only in the islands; the paper preset keeps the paper's start.

For each: hypervolume at 25 / 50 / 100 % of the budget (mean ± sd over seeds), evaluations
until the first feasible controller, the hypervolume of the final front re-evaluated on the
run's 200 held-out tasks (float64; a member that misses a held-out goal pays for it in its mean
objectives), held-out success of the balanced pick, wall clock. Writes ``search.md`` and ``search.png`` (hypervolume
against evaluations, a band over seeds) into ``--out`` and prints last
``best_hv=<mean> paper_hv=<mean> strongest_single_hv=<mean> best_minus_single=<float>``.
Figures are measured, never asserted. Each search's result is kept in ``--out``/runs/ as it ends:
the same command after an interruption runs only the searches still missing (``--rerun``: all).
"""

from __future__ import annotations

import functools
import hashlib
import os
import pickle
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Annotated

import numpy as np
import tyro

import assistive_arm_gym
from assistive_arm_gym import ArmSpec, FFNNArch, ObjectiveConfig
from assistive_arm_gym.evaluation.indicators import hypervolume, mean_interval
from assistive_arm_gym.evaluation.profiles import PROFILES, select_index
from assistive_arm_gym.moea.islands import IslandSearch
from assistive_arm_gym.moea.problem import ControllerProblem
from assistive_arm_gym.moea.search_settings import SearchSettings
from assistive_arm_gym.moea.train_config import preset_config
from assistive_arm_gym.report.figures import new_figure, save_figure
from assistive_arm_gym.rundir.files import write_atomic
from assistive_arm_gym.sim.tasks import make_run_tasks
from assistive_arm_gym.util.cli_help import optional
from assistive_arm_gym.util.limits import MAX_GENERATIONS

BUDGET = 112_000


def methods(budget: int) -> dict[str, SearchSettings]:
    """The compared searches, each given ``budget`` evaluations (generations rounded to fit)."""

    init_scale = preset_config("best").search.init_scale  # the same start as the best preset's (a fair baseline)

    def single(size: int, strategy: str) -> SearchSettings:
        generations = max(1, budget // size)
        return SearchSettings(
            islands=(size,), strategies=(strategy,), generations=generations, topology="none", init_scale=init_scale
        )

    def fit(s: SearchSettings) -> SearchSettings:
        # a CMA-ES end push keeps its share of the budget; the islands get the rest
        t, d, st = (int(round(g * budget / BUDGET)) for g in s.push_ends)
        s = replace(s, push_ends=(t, d, st))
        return replace(s, generations=island_generations(s, budget, s.population, 1))

    def preset(name: str) -> SearchSettings:
        return fit(preset_config(name).search)

    return {
        "paper": preset("paper"),
        "best": preset("best"),
        "best_push": fit(replace(preset_config("best").search, push_ends=(312, 875, 312))),
        "nsga2_1400": single(1400, "sbx_pm"),
        "nsga2_100": single(100, "sbx_pm"),
        "nsga3_92": single(92, "nsga3"),
        "smsemoa_100": single(100, "smsemoa"),
    }


@dataclass(frozen=True)
class SearchBench:
    """Presets against single-population MOEAs on the same budget."""

    seeds: Annotated[tuple[int, ...] | None, optional("SEED [SEED ...]")] = None
    """Seeds (each also draws its own training tasks, as a run does); default 0 1 2, with --quick 0."""
    budget: int = BUDGET
    """Evaluations per search."""
    only: tuple[str, ...] = ()
    """Run only these methods (default: all)."""
    out: str = "bench/results"
    """Where search.md and search.png go; each search's result is kept in its runs/ as the search ends,
    so that the same command after an interruption goes on where it stopped."""
    docs: Annotated[str | None, optional("PAGE")] = None
    """Also publish search.md as this docs page (the figure beside it as <page>.png)."""
    rerun: bool = False
    """Run the chosen searches again instead of taking the results kept in --out/runs/ (a kept result is
    taken only for the same settings, seed, task counts and code)."""
    workers: int = 0
    """Worker processes per search (0: one per core)."""
    quick: bool = False
    """A tiny budget (4,000 evaluations, seed 0 unless --seeds says, 2 training tasks; --overhead: 3 paper
    generations, 3 s), for the tests."""
    overhead: bool = False
    """Instead: the time split of a paper-preset run and of a --overhead-minutes run of the best preset."""
    overhead_minutes: float = 10.0
    """Length of the long run of --overhead."""


def run_search(
    settings: SearchSettings, seed: int, workers: int, train_tasks: int = 16, heldout_tasks: int = 200, budget_s: float = 0.0
) -> dict:
    """One search to its generations (or ``budget_s`` of wall clock): its history and measures."""
    spec, arch, cfg = ArmSpec(), FFNNArch(), ObjectiveConfig()
    train, heldout = make_run_tasks(seed, train_tasks, heldout_tasks, spec=spec)
    problem = ControllerProblem(train, arch, spec, cfg, 4.0, workers=workers or (os.cpu_count() or 1))
    t0, cpu0 = time.perf_counter(), time.process_time()
    search = IslandSearch(problem, settings, seed=seed)
    try:
        problem.start_workers()
        while search.generation < settings.total_generations and not (budget_s and time.perf_counter() - t0 >= budget_s):
            search.step(ahead=True)
        if search.in_flight:  # a budgeted run finishes the generation under way
            search.step()
        wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
        assert search.archive is not None  # IslandSearch makes one
        F = search.archive.F
        success, heldout_hv = float("nan"), float("nan")
        if len(F):  # the whole front on the held-out tasks: does what the search found hold there?
            ev = problem.evaluation(search.archive.X, heldout, dtype=np.float64)
            heldout_hv = hypervolume(ev.objectives)
            success = float(ev.success_rate[select_index(F, PROFILES["balanced"])])
    finally:
        problem.close()
    evals = np.array([r["evaluations"] for r in search.history])
    hv = np.array([r["hypervolume"] for r in search.history])
    feasible = [r["evaluations"] for r in search.history if r["front_size"] > 0]
    return {
        "evals": evals,
        "hv": hv,
        "first_feasible": feasible[0] if feasible else None,
        "front": F,
        "heldout_success": success,
        "heldout_hv": heldout_hv,
        "wall_s": wall,
        "main_cpu_s": cpu,
        "workers": problem.workers,
        "timings": dict(search.timings),
        "generations": search.generation,
    }


def island_generations(s: SearchSettings, budget: int, population: int, least: int) -> int:
    """The islands' generations that leave room in ``budget`` for the settings' CMA-ES end push."""
    left = budget - s.push_evaluations
    if left < population * least:
        raise ValueError(f"the end push {s.push_ends} x {s.push_popsize} leaves no room in a budget of {budget:,}")
    return left // population


@functools.cache
def code_hash() -> str:
    """A hash of the package's and this file's source (read once per bench)."""
    code = hashlib.sha256()
    for path in sorted(Path(assistive_arm_gym.__file__).parent.rglob("*.py")) + [Path(__file__)]:
        code.update(path.read_bytes())
    return code.hexdigest()


def search_key(settings: SearchSettings, seed: int, train_tasks: int, heldout_tasks: int) -> str:
    """What a search's result depends on: its settings, seed and task counts, and the code
    (:func:`code_hash`), so that a kept result is never taken after a change to either."""
    return hashlib.sha256(repr((settings, seed, train_tasks, heldout_tasks, code_hash())).encode()).hexdigest()


def keep(path: Path, key: str, result: dict) -> None:
    """Keep a search's result at ``path`` (atomically: an interruption leaves the last one or none)."""
    write_atomic(path, lambda f: pickle.dump({"key": key, "result": result}, f), binary=True)


def kept_result(path: Path, key: str) -> dict | None:
    """The result an earlier bench kept at ``path`` for the same search (``key``), if there is one."""
    try:
        with open(path, "rb") as f:
            kept = pickle.load(f)
    except FileNotFoundError:
        return None
    except Exception as exc:  # a file that is not a kept result: run the search again, say why
        print(f"{path}: not a kept result ({exc.__class__.__name__}); running the search again", flush=True)
        return None
    return kept.get("result") if isinstance(kept, dict) and kept.get("key") == key else None


def final_value(result: dict, key: str) -> float:
    """A search's final hypervolume (``"hv"``) or its front's on the held-out tasks (``"heldout_hv"``)."""
    return float(np.atleast_1d(result[key])[-1])


def hv_at(result: dict, evaluations: float) -> float:
    """The archive's hypervolume once ``evaluations`` were spent (0 before the first generation)."""
    i = np.searchsorted(result["evals"], evaluations, side="right") - 1
    return float(result["hv"][i]) if i >= 0 else 0.0


def _ms(values, fmt: str = ".4f") -> str:
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    if not len(v):
        return "–"
    return f"{v.mean():{fmt}} ± {v.std(ddof=1):{fmt}}" if len(v) > 1 else f"{v[0]:{fmt}}"


def compare(cfg: SearchBench) -> None:
    budget = 4_000 if cfg.quick else cfg.budget
    seeds = cfg.seeds if cfg.seeds is not None else (0,) if cfg.quick else (0, 1, 2)
    tasks = 2 if cfg.quick else 16
    chosen = {k: v for k, v in methods(budget).items() if not cfg.only or k in cfg.only}
    if cfg.quick:  # small islands, so that a tiny budget still runs generations
        chosen = {
            k: replace(
                v,
                islands=tuple(min(n, 40) for n in v.islands),
                generations=island_generations(v, budget, sum(min(n, 40) for n in v.islands), 2),
            )
            for k, v in chosen.items()
            if not k.startswith("nsga3")
        }
    out = Path(cfg.out)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    heldout = 20 if cfg.quick else 200
    results: dict[str, list[dict]] = {}
    taken: list[str] = []  # searches whose result an earlier bench kept
    for name, settings in chosen.items():
        for seed in seeds:
            key = search_key(settings, seed, tasks, heldout)
            path = out / "runs" / f"{name}-seed{seed}-{key[:12]}.pkl"  # a --quick bench keeps its own, beside the full one's
            r = None if cfg.rerun else kept_result(path, key)
            kept = r is not None
            if r is None:
                r = run_search(settings, seed, cfg.workers, train_tasks=tasks, heldout_tasks=heldout)
                keep(path, key, r)
            else:
                taken.append(f"{name} seed {seed}")
            results.setdefault(name, []).append(r)
            print(
                f"{name:12s} seed {seed}: HV {r['hv'][-1]:.4f} after {r['evals'][-1]:,} evaluations, {r['wall_s']:.1f} s"
                + (f" (kept from an earlier bench in {path}; --rerun to run it again)" if kept else ""),
                flush=True,
            )
    from assistive_arm_gym.report.sweep import commit_of, machine_line
    from assistive_arm_gym.util.machine import machine_info

    command = "python bench/search.py" + (f" --seeds {' '.join(map(str, seeds))}" if not cfg.quick else " --quick")
    command += (f" --budget {budget}" if budget != BUDGET and not cfg.quick else "") + (
        f" --only {' '.join(cfg.only)}" if cfg.only else ""
    )
    command += f" --docs {cfg.docs}" if cfg.docs else ""
    lines = [
        f"# Search benchmark: {budget:,} evaluations, seeds {list(seeds)}",
        "",
        f"{time.strftime('%Y-%m-%d')}, commit `{commit_of(Path(assistive_arm_gym.__file__).parent)}`, machine: "
        f"{machine_line([machine_info()])}. Regenerate: `{command}` (alone: it times the machine).",
        "",
        "Hypervolume of the archive (objectives / (200 steps, 1 m, 20 m/s), reference (1, 1, 1)), mean ± sd over seeds.",
        "",
        "| method | settings | HV @25 % | HV @50 % | HV @100 % | evals to 1st feasible | the front's HV on the held-out "
        "tasks | balanced pick held-out success | wall clock s |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, rs in results.items():
        s = chosen[name]
        desc = f"{'/'.join(map(str, s.islands))} x {s.generations} gen; {'+'.join(dict.fromkeys(s.strategies))}"
        desc += f"; ranks on {' '.join(s.ranks_on)}" if s.ranks_on else ""
        desc += f"; then CMA-ES end push {'/'.join(map(str, s.push_ends))} x {s.push_popsize}" if any(s.push_ends) else ""
        ff = [r["first_feasible"] for r in rs]
        lines.append(
            f"| {name} | {desc} | {_ms(hv_at(r, budget / 4) for r in rs)} | {_ms(hv_at(r, budget / 2) for r in rs)} | "
            f"{_ms(r['hv'][-1] for r in rs)} | {_ms(ff, ',.0f') if None not in ff else 'not on every seed'} | "
            f"{_ms(r['heldout_hv'] for r in rs)} | "
            f"{_ms((100 * r['heldout_success'] for r in rs), '.1f')} % | {_ms((r['wall_s'] for r in rs), '.1f')} |"
        )
    if "best" in results and len(seeds) > 1:  # the same seed draws the same training tasks: compare per seed
        lines += [
            "",
            "Paired with `best` on each seed: `best` minus the method, final HV and the front's HV on the held-out "
            "tasks, per seed and mean with 95 % t-interval.",
            "",
            "| method | final HV, per seed | mean [95 % interval] | held-out HV, per seed | mean [95 % interval] |",
            "|---|---|---|---|---|",
        ]
        for name, rs in results.items():
            if name != "best":
                cells = []
                for key in ("hv", "heldout_hv"):
                    d = [final_value(b, key) - final_value(r, key) for b, r in zip(results["best"], rs)]
                    mean, lo, hi = mean_interval(d)
                    cells += [" / ".join(f"{x:+.4f}" for x in d), f"{mean:+.4f} [{lo:+.4f}, {hi:+.4f}]"]
                lines.append(f"| {name} | {' | '.join(cells)} |")
    if taken:
        lines += ["", f"Taken from an earlier bench with the same code (their wall clock is that bench's): {', '.join(taken)}."]
    (out / "search.md").write_text("\n".join(lines) + "\n")
    fig = new_figure(13.0, 5.0)
    ax, ax_h = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.6, 1]})
    grid = np.linspace(0, budget, 200)
    for k, (name, rs) in enumerate(results.items()):
        curves = np.array([[hv_at(r, e) for e in grid] for r in rs])
        ax.plot(grid, curves.mean(axis=0), color=f"C{k}", label=name)
        ax.fill_between(grid, curves.min(axis=0), curves.max(axis=0), color=f"C{k}", alpha=0.2)
        # right: where each method ends, on the training tasks and on the held-out tasks, every seed
        for x, key, marker in ((0, "hv", "o"), (1, "heldout_hv", "s")):
            v = np.array([final_value(r, key) for r in rs])
            off = x + (k - (len(results) - 1) / 2) * 0.08
            ax_h.scatter(np.full(len(v), off), v, color=f"C{k}", marker=marker, s=18, alpha=0.6)
            ax_h.errorbar(off, np.nanmean(v), yerr=np.nanstd(v), color=f"C{k}", capsize=3, lw=1.5)
    ax.set_xlabel("evaluations")
    ax.set_ylabel("archive hypervolume (training tasks)")
    ax.set_ylim(bottom=max(0.0, min(float(np.min([r["hv"][-1] for rs in results.values() for r in rs])) - 0.1, 0.7)))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"Hypervolume against evaluations (line: mean, band: min-max over {len(seeds)} seeds)", fontsize=10)
    ax_h.set_xticks([0, 1], ["final front,\ntraining tasks", "the same front,\nheld-out tasks"])
    ax_h.set_xlim(-0.5, 1.5)
    ax_h.set_ylabel("hypervolume")
    ax_h.grid(alpha=0.3, axis="y")
    ax_h.set_title("Where each method ends (dots: seeds; bar: mean ± sd)", fontsize=10)
    save_figure(fig, out / "search.png")
    print(f"{out / 'search.md'} and {out / 'search.png'} written")
    if cfg.docs:
        import shutil

        page = Path(cfg.docs)
        page.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(out / "search.md", page)
        shutil.copyfile(out / "search.png", page.with_suffix(".png"))
        print(f"{page} and {page.with_suffix('.png')} written")
    final = {name: float(np.mean([r["hv"][-1] for r in rs])) for name, rs in results.items()}
    singles = {k: v for k, v in final.items() if len(chosen[k].islands) == 1}
    strongest = max(singles.values()) if singles else float("nan")
    best, paper = final.get("best", float("nan")), final.get("paper", float("nan"))
    print(f"best_hv={best:.4f} paper_hv={paper:.4f} strongest_single_hv={strongest:.4f} best_minus_single={best - strongest:.4f}")


def overhead(cfg: SearchBench) -> None:
    """Where the wall clock goes, outside the evaluation and in it."""
    minutes = 0.05 if cfg.quick else cfg.overhead_minutes
    runs = {
        "paper preset": (
            replace(preset_config("paper").search, generations=3) if cfg.quick else preset_config("paper").search,
            0.0,
        ),
        f"best preset, {minutes:g} min": (replace(preset_config("best").search, generations=MAX_GENERATIONS), minutes * 60),
    }
    for name, (settings, budget_s) in runs.items():
        r = run_search(settings, 0, cfg.workers, train_tasks=2 if cfg.quick else 16, heldout_tasks=20, budget_s=budget_s)
        t, wall, workers = r["timings"], r["wall_s"], r["workers"]
        parts = ", ".join(f"{k} {v:.1f} s" for k, v in t.items() if k not in ("evaluation_wait", "evaluation_work"))
        # The workers evaluate while the main process runs pymoo: what is outside evaluation is the
        # workers' idle time; the main process's own CPU time is what it takes from the machine.
        idle = 1.0 - t["evaluation_work"] / (workers * wall)
        cores = os.cpu_count() or 1
        print(
            f"{name}: {r['generations']} generations ({r['generations'] / wall:.2f}/s), {wall:.1f} s wall; "
            f"the {workers} workers evaluated {t['evaluation_work']:.1f} s, idle {idle:.1%} of their wall clock; "
            f"the main process waited for them {t['evaluation_wait']:.1f} s and used {r['main_cpu_s']:.1f} s of CPU "
            f"({r['main_cpu_s'] / (cores * wall):.1%} of {cores} cores): {parts}"
        )
        print(
            f"overhead {name!r}: workers_idle={idle:.4f} main_cpu_share={r['main_cpu_s'] / (cores * wall):.4f} wall_s={wall:.1f}"
        )


def main(argv: list[str] | None = None) -> None:
    cfg = tyro.cli(SearchBench, args=argv, description=__doc__)
    unknown = set(cfg.only) - set(methods(cfg.budget))
    if unknown:
        raise SystemExit(f"unknown method(s) {sorted(unknown)}; known: {sorted(methods(cfg.budget))}")
    if cfg.overhead:
        overhead(cfg)
    else:
        compare(cfg)


if __name__ == "__main__":
    main()
