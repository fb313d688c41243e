"""The README's and the docs' code blocks, run as a reader runs them: in file order, in a fresh
working directory beside the repository's scripts and examples. A block that works on the main
job's run carries ``<!-- given: runs/paper -->`` on the line before its fence: the test puts a
``--quick`` run there first (the session's shared one, copied), as the README's first command
would have. A block that cannot run in a test (a server that runs until Ctrl-C, a paper-scale
job, a cluster, the test suite itself) carries ``<!-- not run: why -->`` and is checked
otherwise (below)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(
    r"(?:^<!-- (?:not run: (?P<why>[^>]+)|given: (?P<given>runs/paper)) -->\n)?^```(?P<lang>python|bash)\n(?P<code>.*?)^```$",
    re.M | re.S,
)
SHARED = ("training", "deploy", "examples", "bench")


def blocks(page: Path) -> list[tuple[str, str, str | None]]:
    return [(m["lang"], m["code"], m["why"]) for m in FENCE.finditer(page.read_text())]


def given(page: Path) -> bool:
    """Whether a block of ``page`` works on the main job's ``runs/paper``."""
    return any(m["given"] for m in FENCE.finditer(page.read_text()))


def _run(lang: str, code: str, cwd: Path) -> subprocess.CompletedProcess:
    argv = [sys.executable, "-c", code] if lang == "python" else ["bash", "-euo", "pipefail", "-c", code]
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONPATH": str(ROOT)}
    return subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True, timeout=600)


@pytest.mark.parametrize("page", [p for p in PAGES if blocks(p)], ids=lambda p: p.name)
def test_every_code_block_runs(page, tmp_path, request):
    for name in SHARED:
        (tmp_path / name).symlink_to(ROOT / name)
    if given(page):
        shutil.copytree(request.getfixturevalue("quick_moea_run"), tmp_path / "runs" / "paper")
    ran = 0
    for i, (lang, code, why) in enumerate(blocks(page)):
        if why:
            continue
        proc = _run(lang, code, tmp_path)
        tail = f"{proc.stdout[-2000:]}\n{proc.stderr[-3000:]}"
        assert proc.returncode == 0, f"{page.name} block {i + 1} ({lang}) failed:\n{code}\n{tail}"
        ran += 1
    assert ran or all(why for *_, why in blocks(page))


def test_blocks_not_run_are_the_two_commands_and_named_servers_and_long_jobs():
    readme = blocks(ROOT / "README.md")
    skipped = [code for _, code, why in readme if why]
    # the two commands: the test command is exactly .ci/run's, the main job is the training script's default run
    (two,) = [c for c in skipped if "pip install" in c and "pytest" in c]
    test_cmd = [line for line in two.splitlines() if "pytest" in line][0]
    assert test_cmd.split(" && ", 1)[1] in (ROOT / ".ci" / "run").read_text()
    assert "python training/moea_ffnn.py" in two
    for page in PAGES:
        for *_, why in blocks(page):
            if why:
                assert len(why.strip()) > 10, f"{page.name}: say why a block is not run"
