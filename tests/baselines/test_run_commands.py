"""The commands that read one bench run (evaluate, imagined, information_map): the torch threads they use by
default and what they say about a folder that is not a run."""

from __future__ import annotations

import inspect
from pathlib import Path
from typing import Any

import pytest

import baselines.evaluate
import baselines.imagined
import baselines.information_map

COMMANDS = {
    "evaluate": (baselines.evaluate, "evaluate_run"),
    "imagined": (baselines.imagined, "record"),
    "information_map": (baselines.information_map, "map_run"),
}


@pytest.mark.parametrize("name", COMMANDS)
def test_each_command_runs_torch_on_one_thread_unless_told(
    name: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    module, function = COMMANDS[name]
    signature = inspect.signature(getattr(module, function))
    seen: list[int] = []

    def instead(*args: Any, **kwargs: Any) -> Any:
        seen.append(signature.bind(*args, **kwargs).arguments["threads"])
        raise ValueError("stopped before loading anything")

    monkeypatch.setattr(module, function, instead)
    (tmp_path / "config.json").write_text("{}")
    for extra, threads in (([], 1), (["--threads", "3"], 3)):
        with pytest.raises(SystemExit):
            module.main([str(tmp_path), *extra])
        assert seen.pop() == threads


@pytest.mark.parametrize("name", COMMANDS)
def test_each_command_names_a_missing_folder_as_missing_and_an_empty_one_as_no_run(
    name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    module, _ = COMMANDS[name]
    missing = tmp_path / "runs" / "TiltedPushing-v0" / "ai" / "seed0"
    with pytest.raises(SystemExit) as stopped:
        module.main([str(missing)])
    assert stopped.value.code == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert f"{missing} does not exist (expected a bench run folder: <bench>/<task>/<agent>/seed<k>)" in last, last
    with pytest.raises(SystemExit):
        module.main([str(tmp_path)])
    assert f"{tmp_path} is not a bench run folder (no config.json)" in capsys.readouterr().err
