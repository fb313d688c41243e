"""The clearance field of each example arm in each example scene: what building it costs, how wide its
bound is, and whether it is safe on poses near contact.

    python bench/field.py                              # the paper's arm in three scenes, the SO-101 in two
    python bench/field.py --poses 200000 --docs docs/results/field.md

For each arm and scene, in a fresh cache folder: the build's seconds (one process) and vertices, each
group's width (how far below the truth its bound may be), and the lookup's cost for 11,200 float32 poses.
Then ``--poses`` poses, half drawn within 5 mm of contact (either side), judged by the exact clearance:
how many bounds lie above the truth (the field's promise is none), the share of free poses whose bound
is zero or less (they are computed exactly: the price of the margin, not a false verdict), and how many
collision verdicts differ from the exact ones. Figures are printed, never asserted. The last line is
machine-readable: ``max_build_s=<f> violations=<n> verdict_mismatches=<n> max_exact_share=<f>``.
"""

from __future__ import annotations

import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import numpy as np
import tyro

from assistive_arm_gym.sim import field
from assistive_arm_gym.sim.arm import ArmSpec
from assistive_arm_gym.sim.scene import Scene, clearance
from assistive_arm_gym.util.cli_help import optional

EXAMPLES = Path(__file__).resolve().parents[1] / "assistive_arm_gym" / "examples"


@dataclass(frozen=True)
class FieldBench:
    """Build, width, lookup cost and safety of the clearance field."""

    poses: int = 20_000
    """Poses judged per arm and scene, half of them within 5 mm of contact."""
    seed: int = 0
    docs: Annotated[str | None, optional("FILE")] = None
    """Also write the table as a markdown page here."""


def _near_contact(spec: ArmSpec, scene: Scene, n: int, rng: np.random.Generator) -> np.ndarray:
    lim = spec.qlim
    draw = lambda k: rng.uniform(lim[:, :1], lim[:, 1:], (3, k))
    out, got = [draw(n // 2)], 0
    for _ in range(100):
        if got >= n - n // 2:
            break
        q = draw(200_000)
        keep = q[:, np.abs(clearance(q, spec, scene, exact_below=0.005)) < 0.005]  # a mesh's bound above: not near
        out.append(keep)
        got += keep.shape[1]
    else:
        raise SystemExit(f"{scene.name}: fewer than {n - n // 2} of 20 M poses come within 5 mm of it: out of the arm's reach?")
    return np.concatenate(out, axis=1)[:, :n]


def measure(spec: ArmSpec, arm: str, scene: Scene, poses: int, rng: np.random.Generator) -> dict:
    t0 = time.perf_counter()
    f = field.field_for(spec, scene, progress=False)
    build = time.perf_counter() - t0
    q32 = rng.uniform(spec.qlim[:, :1], spec.qlim[:, 1:], (3, 11_200)).astype(np.float32)
    f.bounds(q32)
    t0 = time.perf_counter()
    for _ in range(50):
        f.bounds(q32)
    lookup = (time.perf_counter() - t0) / 50
    q = _near_contact(spec, scene, poses, rng)
    exact = clearance(q, spec, scene)
    bound = f.bounds(q).min(axis=0)
    verdict = field.arm_clearance(q, spec, scene) <= 0
    free = exact > 0
    return {
        "arm": arm,
        "scene": scene.name,
        "shapes": len(scene.shapes),
        "build_s": build,
        "vertices": sum(int(np.prod(g.shape)) for g in f.groups),
        "widths_mm": [g.width * 1000 for g in f.groups if g.joints],
        "lookup_ms": lookup * 1000,
        "violations": int((bound > exact).sum()),
        "exact_share": float((bound[free] <= 0).mean()),
        "mismatches": int((verdict != (exact <= 0)).sum()),
        "near": int((np.abs(exact) < 0.005).sum()),
    }


def _shapes(n: int) -> str:
    return f"{n} shape" if n == 1 else f"{n} shapes"


def main(argv: list[str] | None = None) -> None:
    args = tyro.cli(FieldBench, args=argv, description=__doc__)
    rng = np.random.default_rng(args.seed)
    arms = {"paper": ArmSpec(), "so101": ArmSpec.from_file(EXAMPLES / "arms" / "so101.toml")}
    scenes = {s: Scene.from_file(EXAMPLES / "scenes" / f"{s}.toml") for s in ("table", "torso", "tray_table")}
    # the example scenes are in the paper arm's frame; the tray table lies beyond the desktop SO-101's reach
    pairs = {"paper": ("table", "torso", "tray_table"), "so101": ("table", "torso")}
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["ASSISTIVE_ARM_CACHE"] = tmp  # every build from nothing
        for arm, spec in arms.items():
            for scene in (scenes[name] for name in pairs[arm]):
                r = measure(spec, arm, scene, args.poses, rng)
                rows.append(r)
                widths = ", ".join(f"{w:.1f}" for w in r["widths_mm"])
                print(
                    f"{arm} in {r['scene']} ({_shapes(r['shapes'])}): build {r['build_s']:.1f} s for {r['vertices']:,} vertices; "
                    f"widths {widths} mm; lookup {r['lookup_ms']:.3f} ms for 11,200 poses; "
                    f"{args.poses:,} poses ({r['near']:,} within 5 mm): {r['violations']} bounds above the truth, "
                    f"{r['exact_share'] * 100:.1f} % of free poses computed exactly, {r['mismatches']} verdicts differ"
                )
    if args.docs:
        write_page(Path(args.docs), args, rows, argv)
    print(
        f"max_build_s={max(r['build_s'] for r in rows):.3g} violations={sum(r['violations'] for r in rows)} "
        f"verdict_mismatches={sum(r['mismatches'] for r in rows)} max_exact_share={max(r['exact_share'] for r in rows):.3g}"
    )


def write_page(page: Path, args: FieldBench, rows: list[dict], argv: list[str] | None) -> None:
    import datetime
    import sys

    import assistive_arm_gym
    from assistive_arm_gym.report.sweep import commit_of, machine_line
    from assistive_arm_gym.rundir.files import write_text
    from assistive_arm_gym.util.machine import machine_info

    given = " ".join(sys.argv[1:] if argv is None else argv)
    lines = [
        "# The clearance field: build, width, safety",
        "",
        f"`python bench/field.py {given}` on {datetime.date.today().isoformat()}, "
        f"commit `{commit_of(Path(assistive_arm_gym.__file__).parent)}`; {machine_line([machine_info()])}. "
        "Each build from an empty cache, one process. "
        f"{args.poses:,} poses per arm and scene, half within 5 mm of contact, judged by the exact clearance.",
        "",
        "| arm | scene | build | vertices | widths (mm) | lookup, 11,200 poses | bounds above the truth "
        "| free poses computed exactly | verdicts that differ |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        widths = ", ".join(f"{w:.1f}" for w in r["widths_mm"])
        lines.append(
            f"| {r['arm']} | {r['scene']} ({_shapes(r['shapes'])}) | {r['build_s']:.1f} s | {r['vertices']:,} | {widths} "
            f"| {r['lookup_ms']:.3f} ms | {r['violations']} | {r['exact_share'] * 100:.1f} % | {r['mismatches']} |"
        )
    lines += [
        "",
        "A width is how far below the truth a group's bound may lie (its Lipschitz constants times the cell "
        "size); the widest group decides how near contact a pose must come before it is computed exactly. "
        "For a mesh (the tray table) the field holds the mesh's fast bound, about 1 cm below the truth, so more "
        "free poses near it are computed exactly.",
    ]
    write_text(page, "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
