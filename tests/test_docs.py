"""What the README and docs/ show is in the repository: every relative link resolves to a tracked file.

A result that is linked but ignored by git (a report's metrics, a GIF) would be lost with the machine that
made it; this is checked here, not just that the file exists on this machine.
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
import runpy
import shlex
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from .links import LINK, broken_links

ROOT = Path(__file__).resolve().parents[1]
# The README, the packages' READMEs, docs/, and the reports of the benches kept under results/.
DOCS = [*ROOT.glob("packages/*/README.md"), *(ROOT / "docs").rglob("*.md"), *ROOT.glob("results/*/*.md")]
MARKDOWN = sorted([ROOT / "README.md", *DOCS])


@pytest.mark.parametrize("markdown", MARKDOWN, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves_to_a_file_git_keeps(markdown: Path) -> None:
    assert broken_links(markdown) == []
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        return
    targets = [
        str((markdown.parent / t.split("#")[0]).resolve().relative_to(ROOT))
        for t in LINK.findall(markdown.read_text())
        if not t.startswith(("http://", "https://", "mailto:", "#"))
    ]
    if not targets:
        return
    ignored = subprocess.run(
        ["git", "check-ignore", "--no-index", *targets], cwd=ROOT, capture_output=True, text=True
    ).stdout.split()
    assert ignored == [], f"linked from {markdown.name} but ignored by git (would not be committed): {ignored}"


# ---------------------------------------------------------------------------------------------------------
# Every shell command the docs show parses with the real parser of what it calls (nothing is run).

FENCE = re.compile(r"^```(\w*)[^\n]*\n(.*?)^```", re.MULTILINE | re.DOTALL)
SHELL_LANGUAGES = ("", "bash", "sh", "shell", "console")
MODULES = {
    "ai_agent": "ai_agent.cli",
    "baselines.bench": "baselines.bench.cli",
    "baselines.evaluate": "baselines.evaluate",
    "baselines.imagined": "baselines.imagined",
    "baselines.information_map": "baselines.information_map",
    "tilted_envs.demo": "tilted_envs.demo",
}
"""The ``python -m`` modules the docs show, and the module whose ``main`` parses their arguments."""


class _Parsed(Exception):
    """Raised by the patched ``parse_args`` once the arguments parsed: the command is not run."""

    def __init__(self, namespace: argparse.Namespace) -> None:
        super().__init__("parsed")
        self.namespace = namespace


def shell_commands(markdown: Path) -> list[str]:
    """The commands of ``markdown``'s shell blocks that call a module, a benchmark script or make."""
    commands: list[str] = []
    for language, body in FENCE.findall(markdown.read_text()):
        if language not in SHELL_LANGUAGES:
            continue
        for line in body.replace("\\\n", " ").splitlines():
            line = line.strip().removeprefix("$ ")
            words = _words(line)
            if not words:
                continue
            module = words[0].endswith("python") and len(words) > 2 and words[1] == "-m"
            script = words[0].endswith("python") and len(words) > 1 and words[1].startswith("benchmarks/")
            if module or script or words[0] == "make":
                commands.append(line)
    return commands


def _words(line: str) -> list[str]:
    try:
        words = shlex.split(line, comments=True)
    except ValueError:
        return []
    # Environment assignments before the command (MUJOCO_GL=egl python ...).
    while words and re.fullmatch(r"[A-Z_]+=\S*", words[0]):
        words = words[1:]
    # Only the first command of a pipeline or a list (`cmd && other`) is checked.
    for i, word in enumerate(words):
        if word in ("&&", "||", "|", ";"):
            return words[:i]
    return words


def parse_command(line: str) -> argparse.Namespace | None:
    """Parse ``line`` with the parser of what it calls; raises SystemExit (argparse's error) or ValueError."""
    words = _words(line)
    if words[0] == "make":
        return _parse_make(words[1:])
    if words[1] == "-m":
        module, args = words[2], words[3:]
        if module not in MODULES:
            raise ValueError(f"the docs call python -m {module}, which this test does not know: add it to MODULES")
        namespace = _parse_with_main(importlib.import_module(MODULES[module]).main, args)
    else:
        script = ROOT / words[1]
        if not script.exists():
            raise ValueError(f"{words[1]} does not exist")
        namespace = _parse_with_main(runpy.run_path(str(script), run_name="docs_test")["main"], words[2:])
    _check_settings(words, namespace)
    return namespace


def _parse_with_main(main: Any, args: list[str]) -> argparse.Namespace:
    original = argparse.ArgumentParser.parse_args

    def parse_then_stop(self: argparse.ArgumentParser, argv: Any = None, namespace: Any = None) -> Any:
        raise _Parsed(original(self, args, namespace))

    argparse.ArgumentParser.parse_args = parse_then_stop  # type: ignore[method-assign]
    saved = sys.argv
    sys.argv = ["docs", *args]
    try:
        main([*args]) if _takes_argv(main) else main()
    except _Parsed as parsed:
        return parsed.namespace
    finally:
        argparse.ArgumentParser.parse_args = original  # type: ignore[method-assign]
        sys.argv = saved
    raise AssertionError(f"{main.__module__}.main returned without parsing its arguments")


def _takes_argv(main: Any) -> bool:
    import inspect

    return bool(inspect.signature(main).parameters)


def _check_settings(words: list[str], namespace: argparse.Namespace) -> None:
    """``--set key=value``: the keys and values the config accepts (ValueError otherwise)."""
    overrides = getattr(namespace, "overrides", None)
    if not overrides:
        return
    if "baselines.bench" in words:
        from baselines.config import make_bench_config

        make_bench_config(namespace.preset or "default", overrides)
    else:
        from ai_agent.config import make_config

        make_config(namespace.preset, overrides)


def _parse_make(words: list[str]) -> argparse.Namespace | None:
    """``make TARGET VAR=value``: the target exists; ``make bench``'s variables make a bench command that parses."""
    makefile = (ROOT / "Makefile").read_text()
    targets = set(re.findall(r"^([a-z][\w-]*):", makefile, re.MULTILINE))
    variables = dict(w.split("=", 1) for w in words if "=" in w)
    named = [w for w in words if "=" not in w and not w.startswith("-")]
    for target in named:
        if target not in targets:
            raise ValueError(f"make {target}: the Makefile has no such target (it has {', '.join(sorted(targets))})")
    if "bench" not in named:
        return None
    args = ["--preset", variables.get("PRESET", "default"), "--out", "runs/" + variables.get("BENCH_ID", "x")]
    for variable, flag in (("SEEDS", "--seeds"), ("AGENTS", "--agents"), ("TASKS", "--tasks")):
        if variable in variables:
            args += [flag, variables[variable]]
    args += shlex.split(variables.get("ARGS", ""))
    return parse_command(shlex.join(["python", "-m", "baselines.bench", *args]))


COMMANDS = [(markdown, line) for markdown in MARKDOWN for line in shell_commands(markdown)]


def test_the_docs_show_commands_to_check() -> None:
    assert len(COMMANDS) > 20, COMMANDS


@pytest.mark.parametrize(
    ("markdown", "line"), COMMANDS, ids=[f"{m.relative_to(ROOT)}: {line[:60]}" for m, line in COMMANDS]
)
def test_every_command_the_docs_show_parses(markdown: Path, line: str, capsys: pytest.CaptureFixture[str]) -> None:
    try:
        parse_command(line)
    except SystemExit:
        pytest.fail(f"{markdown.relative_to(ROOT)}: `{line}` does not parse:\n{capsys.readouterr().err}")
    except ValueError as e:
        pytest.fail(f"{markdown.relative_to(ROOT)}: `{line}`: {e}")


def test_a_flag_that_does_not_exist_fails_the_check() -> None:
    with pytest.raises(SystemExit):
        parse_command("python -m baselines.bench --preset smoke --no-such-flag")
    with pytest.raises(ValueError, match="unknown"):
        parse_command("python -m ai_agent train --env Pendulum-v1 --out x --set planner.nope=1")
    with pytest.raises(ValueError, match="no such target"):
        parse_command("make benchmark")
    assert parse_command("python -m baselines.bench --preset smoke --set episodes=2").preset == "smoke"  # type: ignore[union-attr]


def test_every_command_of_the_project_runs_as_printed_in_a_fresh_shell() -> None:
    # make creates .venv and installs the packages there; a bare `python` of a fresh shell has none of them
    # (`No module named 'baselines'`). The environments' quickstart installs tilted_envs into the reader's
    # own Python (pip install ./packages/tilted_envs), so its demo runs with any `python`.
    bare = []
    for markdown, line in COMMANDS:
        words = _words(line)
        if words[0] == "make" or (words[1] == "-m" and words[2] == "tilted_envs.demo"):
            continue
        if words[0] != ".venv/bin/python":
            bare.append(f"{markdown.relative_to(ROOT)}: {line}")
    assert bare == [], "\n".join(bare)


# ---------------------------------------------------------------------------------------------------------
# The cheap commands also run, as printed: each program's --help, and each evaluation of a run the
# repository holds (one episode instead of the printed number). A command that parses but fails when run
# (an env that is not registered, a run folder that is not there) fails here.

# The scripts under benchmarks/ are left out: they are measurements, and a --help of theirs may build what
# they measure.
HELP_COMMANDS = sorted(
    {f".venv/bin/python -m {_words(line)[2]} --help" for _, line in COMMANDS if _words(line)[1:2] == ["-m"]}
)
"""``--help`` of every module the docs call with ``python -m``."""


def _run_as_printed(words: list[str], timeout: float) -> subprocess.CompletedProcess[str]:
    command = [sys.executable if words[0].endswith("python") else words[0], *words[1:]]
    env = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"}
    return subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True, timeout=timeout)


@pytest.mark.parametrize("line", HELP_COMMANDS)
def test_every_program_the_docs_call_prints_its_help(line: str) -> None:
    result = _run_as_printed(_words(line), timeout=120)
    assert result.returncode == 0 and result.stdout.startswith("usage: "), result.stderr[-3000:]


def evaluations(tmp: Path) -> list[tuple[str, list[str]]]:
    """The docs' evaluation commands (``ai_agent eval``, ``baselines.evaluate``) of a run folder the
    repository holds, once per program and run, as (the printed line, the words to run): with
    ``--episodes 1`` and ``--record`` into ``tmp``; ``--human`` ones (a window) and runs of a reader's own
    ``runs/`` are left out."""
    found: dict[tuple[str, str], tuple[str, list[str]]] = {}
    for _, line in COMMANDS:
        words = _words(line)
        program = words[2:4] if words[1:2] == ["-m"] else []
        if program[:2] != ["ai_agent", "eval"] and program[:1] != ["baselines.evaluate"]:
            continue
        namespace = parse_command(line)
        assert namespace is not None
        run = str(namespace.checkpoint if program[0] == "ai_agent" else namespace.run)
        if namespace.human or not (ROOT / run).exists() or (program[0], run) in found:
            continue
        argv = list(words)
        for flag, value in (("--episodes", "1"), ("--record", str(tmp / f"{len(found)}.gif"))):
            if flag in argv:
                argv[argv.index(flag) + 1] = value
            elif flag == "--episodes":
                argv += [flag, value]
        found[(program[0], run)] = (line, argv)
    return list(found.values())


def test_every_evaluation_the_docs_show_of_a_committed_run_runs_as_printed(tmp_path: Path) -> None:
    selected = evaluations(tmp_path)
    # The docs show both programs on the long bench's published agents (ai's and SAC's).
    assert {words[2] for _, words in selected} == {"ai_agent", "baselines.evaluate"}
    for line, words in selected:
        result = _run_as_printed(words, timeout=300)
        assert result.returncode == 0, f"`{line}` fails when run:\n{result.stderr[-3000:]}"
        assert "over 1 episodes" in result.stdout, result.stdout
