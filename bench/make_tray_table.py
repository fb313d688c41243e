"""Make ``examples/scenes/tray_table.stl``: a tray table as one watertight triangle mesh (6,592 triangles).

    python bench/make_tray_table.py

A 60 x 45 cm top whose upper face is 42 cm below the shoulder (where the example table's is), a 3 cm
rim round it, a pedestal leg and a foot on the floor 1.10 m below the shoulder; in the paper's frame
(x forward, y left, z up), beside the robot like ``table.toml``'s table. Each part is a closed box or
cylinder, cut into smaller triangles (a CAD export has many, so the scene exercises a mesh of
thousands), and sinks 1 mm into the part it stands on, as parts of an assembly often do: the scene
reads the file as the union of its closed bodies.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import numpy as np
import trimesh
import tyro

OUT = Path(__file__).resolve().parent.parent / "assistive_arm_gym" / "examples" / "scenes" / "tray_table.stl"


def _box(size, centre, subdivisions):
    m = trimesh.creation.box(extents=size)
    for _ in range(subdivisions):
        m = m.subdivide()
    m.apply_translation(centre)
    return m


@dataclass
class MakeTrayTable:
    out: Annotated[Path, tyro.conf.arg(metavar="FILE")] = OUT
    """Where to write the mesh (STL)."""


def main(argv: list[str] | None = None) -> None:
    out = tyro.cli(MakeTrayTable, args=argv, description=__doc__).out
    x, y, top = 0.15, 0.5, -0.42
    slab, rim_h, rim_t, sink = 0.025, 0.03, 0.015, 0.001
    parts = [
        _box([0.6, 0.45, slab], [x, y, top - slab / 2], 4),  # the top
        _box([0.6, rim_t, rim_h + sink], [x, y - 0.225 + rim_t / 2, top + (rim_h - sink) / 2], 3),  # the rim's long sides
        _box([0.6, rim_t, rim_h + sink], [x, y + 0.225 - rim_t / 2, top + (rim_h - sink) / 2], 3),
        _box([rim_t, 0.45 - 2 * rim_t - 2 * sink, rim_h + sink], [x - 0.3 + rim_t / 2, y, top + (rim_h - sink) / 2], 3),
        _box([rim_t, 0.45 - 2 * rim_t - 2 * sink, rim_h + sink], [x + 0.3 - rim_t / 2, y, top + (rim_h - sink) / 2], 3),
        _box([0.4, 0.3, 0.02], [x, y, -1.09], 2),  # the foot
    ]
    leg_top, leg_foot = top - slab + sink, -1.08 - sink
    leg = trimesh.creation.cylinder(radius=0.03, height=leg_top - leg_foot, sections=64)
    leg.apply_translation([x, y, (leg_top + leg_foot) / 2])
    mesh = trimesh.util.concatenate(parts + [leg])
    assert all(b.is_watertight for b in mesh.split(only_watertight=False)), "every part is closed"
    mesh.export(out)
    print(
        f"{out.name}: {len(mesh.faces)} triangles, {out.stat().st_size / 1024:.0f} KiB, "
        f"bounds {np.round(mesh.bounds, 3).tolist()}"
    )


if __name__ == "__main__":
    main()
