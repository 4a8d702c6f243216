"""Every bench folder committed under ``results/`` resumes with the command it records (``command.txt``): a
change of a preset that would make the bench refuse one of them (its settings no longer those of its
``bench.json``) fails here, not on the next machine that resumes it."""

from __future__ import annotations

import shlex
import shutil
from pathlib import Path

import pytest

from baselines.bench import prepare_out
from baselines.bench.cli import parser
from baselines.config import make_bench_config

REPO = Path(__file__).resolve().parents[2]
COMMITTED = sorted(p.parent for p in (REPO / "results").glob("**/bench.json") if (p.parent / "command.txt").exists())


def test_the_repository_holds_committed_benches() -> None:
    assert len(COMMITTED) >= 3, COMMITTED  # results/long, results/long-v1 and the screen at least


@pytest.mark.parametrize("folder", COMMITTED, ids=[str(p.relative_to(REPO)) for p in COMMITTED])
def test_a_committed_bench_resumes_with_its_recorded_command(folder: Path, tmp_path: Path) -> None:
    words = shlex.split((folder / "command.txt").read_text())
    assert words[:3] == ["python", "-m", "baselines.bench"], words
    args = parser().parse_args(words[3:])
    assert args.out == folder.relative_to(REPO), "the command resumes another folder"
    config = make_bench_config(args.preset or "default", args.overrides)
    shutil.copy(folder / "bench.json", tmp_path / "bench.json")
    prepare_out(tmp_path, config)  # a ValueError names every setting that differs
