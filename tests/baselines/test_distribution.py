"""The bench's distribution has a name of its own on PyPI (``baselines`` there is OpenAI's, 2018)."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "packages" / "baselines"


@pytest.mark.slow
def test_the_wheel_is_tilted_baselines_and_installs_the_baselines_package(tmp_path: Path) -> None:
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(tmp_path), str(PACKAGE)],
        check=True,
        cwd=tmp_path,
    )
    (wheel,) = tmp_path.glob("*.whl")
    assert wheel.name.startswith("tilted_baselines-"), wheel.name
    with zipfile.ZipFile(wheel) as archive:
        names = archive.namelist()
        (metadata,) = [n for n in names if n.endswith(".dist-info/METADATA")]
        text = archive.read(metadata).decode()
    assert "Name: tilted-baselines\n" in text
    # The import name stays `baselines`, and the command is the bench's.
    assert "baselines/__init__.py" in names and "baselines/bench/cli.py" in names
    assert not any(n.startswith("tilted_baselines/") for n in names)


def test_no_install_instruction_names_the_other_distribution() -> None:
    texts = [ROOT / "README.md", ROOT / "Makefile", *ROOT.glob("packages/*/README.md"), *(ROOT / "docs").rglob("*.md")]
    texts += list((ROOT / "packages").rglob("*.py"))
    for path in texts:
        for line in path.read_text().splitlines():
            if "pip install" in line:
                assert "'baselines[" not in line and '"baselines[' not in line and " baselines " not in line, (
                    f"{path.relative_to(ROOT)}: {line.strip()}"
                )
