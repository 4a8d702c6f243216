"""Config that documents itself: every field has a docstring, and --help shows every --set key."""

from __future__ import annotations

import dataclasses
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from ai_agent.config import AgentConfig, all_keys, describe_keys, field_docs, flatten, make_config
from baselines.config import BenchConfig, HERConfig, SACConfig, make_bench_config

ROOT = Path(__file__).resolve().parents[2]


def _all_dataclasses(cls: type) -> list[type]:
    found = [cls]
    for f in dataclasses.fields(cls):
        default = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
        if dataclasses.is_dataclass(default):
            found += _all_dataclasses(type(default))
    return found


@pytest.mark.parametrize("root", [AgentConfig, BenchConfig])
def test_every_config_field_has_a_docstring(root: type) -> None:
    for cls in {*_all_dataclasses(root), SACConfig, HERConfig}:
        docs = field_docs(cls)
        missing = [f.name for f in dataclasses.fields(cls) if not docs.get(f.name)]
        assert not missing, f"{cls.__name__} fields without a docstring: {missing}"


def _documented_keys(help_text: str) -> dict[str, str]:
    """The ``--set`` keys a --help lists after its "--set keys" heading (``  key = default: doc``), with their docs."""
    section = help_text[help_text.index("--set keys") :]
    lines = re.findall(r"^  ([a-z_][\w.]*) = (.*)$", section, flags=re.MULTILINE)
    return {key: rest.split(": ", 1)[1] if ": " in rest else "" for key, rest in lines}


def test_help_lists_every_key_with_its_default_and_doc() -> None:
    agent = subprocess.run(
        [sys.executable, "-m", "ai_agent", "train", "--help"], capture_output=True, text=True, check=True
    ).stdout
    # Every key of the agent's config is listed with a doc, and every listed key is one.
    documented = _documented_keys(agent)
    assert set(documented) == set(all_keys(make_config("fast")))
    assert all(documented.values()), [k for k, doc in documented.items() if not doc]
    for line in describe_keys(make_config("fast")):  # with the fast preset's value
        assert line in agent
    assert "objective.reward_weight = 1000000.0: w in" in agent
    bench = subprocess.run(
        [sys.executable, "-m", "baselines.bench", "--help"], capture_output=True, text=True, check=True
    ).stdout
    # The bench lists its keys but the three with options of their own (--tasks, --agents, agent.KEY).
    documented = _documented_keys(bench)
    config = make_bench_config("default")
    assert set(documented) == set(all_keys(config)) - {"tasks", "agents", "agent"}
    assert all(documented.values()), [k for k, doc in documented.items() if not doc]
    for key in ("eval_episodes = 5", "sac.learning_starts = 1000", "sac_her.n_sampled_goal = 4", "agent.KEY"):
        assert key in bench
    assert "non_intrinsic_actions = 'sample'" in bench
    assert "information_maps = ()" in bench


def test_every_no_argument_construction_is_the_fast_preset() -> None:
    # Agent(...) and the command line: tests/ai_agent/test_agent.py.
    assert AgentConfig() == make_config() == make_config("fast") != make_config("paper")
    for preset in ("fast", "paper"):
        assert AgentConfig.from_dict(make_config(preset).to_dict()) == make_config(preset)


RECORDS = sorted((ROOT / "results").glob("**/config.json")) + sorted((ROOT / "docs").glob("**/config.json"))


@pytest.mark.parametrize(
    "record", [p for p in RECORDS if "planner" in json.loads(p.read_text()).get("agent_config", {})]
)
def test_a_recorded_run_s_config_reads_back_as_it_was_recorded(record: Path) -> None:
    # Whatever AgentConfig()'s defaults are, a recorded run (kept under results/ or docs/) reads back to its
    # own values, and a key added after it was recorded to the paper preset's value, as it always has.
    recorded = flatten(json.loads(record.read_text())["agent_config"])
    read = flatten(json.loads(json.dumps(AgentConfig.from_dict(recorded).to_dict())))
    assert {k: v for k, v in read.items() if k in recorded} == recorded
    paper = flatten(json.loads(json.dumps(make_config("paper").to_dict())))
    assert {k: v for k, v in read.items() if k not in recorded} == {k: paper[k] for k in read if k not in recorded}


def test_changed_settings_names_each_difference_and_reads_old_records_by_their_table() -> None:
    from ai_agent.config import ANY_VALUE, changed_settings, flatten

    assert flatten({"a": {"b": 1, "c": {}}, "d": (1, 2)}) == {"a.b": 1, "a.c": {}, "d": (1, 2)}
    recorded = {"run": {"episodes": 10, "eval_every": 5}, "agent": {"planner": {"horizon": 30}}}
    current = {
        "run": {"episodes": 20, "eval_every": 5, "eval_episodes": 1},
        "agent": {"planner": {"horizon": (25,)}, "new": {"x": 3}},
    }
    added_later = {"run.eval_episodes": 1, "agent.new": ANY_VALUE}
    # The budget is ignored; the added keys count as what the old run did; a tuple compares as its JSON list.
    assert changed_settings(recorded, current, added_later, ignored=("run.episodes",)) == [
        ("agent.planner.horizon", 30, [25])
    ]
    assert changed_settings(recorded, {**current, "run": {"eval_every": 5, "eval_episodes": 5}}, added_later) == [
        ("agent.planner.horizon", 30, [25]),
        ("run.episodes", 10, None),
        ("run.eval_episodes", 1, 5),
    ]
