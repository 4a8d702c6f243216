"""The ``--set key=value`` machinery of every config dataclass (the agent's, the bench's).

Parsing an override (the value read as JSON, else kept as a string), setting a dotted key on nested
dataclasses with its type checked and coerced, the validators' helpers, comparing a recorded run's settings
with the current ones, and the keys' help (their defaults and the docstrings under the fields).
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import types
import typing
from typing import Any, Literal, TypeVar

__all__ = [
    "ANY_VALUE",
    "KEYS_LISTED",
    "all_keys",
    "apply_overrides",
    "changed_settings",
    "check_literals",
    "describe_changes",
    "describe_keys",
    "field_docs",
    "flatten",
    "parse_input_differences",
    "parse_override",
    "require",
    "set_key",
    "unknown_key",
]


_Config = TypeVar("_Config")
"""Any config dataclass (the agent's, the bench's): overrides apply to the fields of nested dataclasses."""


def apply_overrides(config: _Config, overrides: list[str]) -> _Config:
    """Set each ``key=value`` (the value read as JSON, else as a string) on ``config``, then check the result
    with its ``validate()``: a dataclass checks its fields at construction only. The check runs once all are
    set, since some settings go together (``objective.estimator=pairwise_kl`` needs
    ``objective.propagation=sample``, and neither alone is valid after the other). Raises ValueError naming
    the key and the value."""
    for item in overrides:
        key, value = parse_override(item)
        set_key(config, key, value)
    validate = getattr(config, "validate", None)
    if callable(validate):
        validate()
    return config


def parse_override(item: str, example: str = "planner.iterations=6") -> tuple[str, Any]:
    """``key=value`` as the key and the value (read as JSON, else kept as a string); ValueError, showing
    ``example``, for an item without ``=``."""
    if "=" not in item:
        raise ValueError(f"override {item!r} must look like key=value, e.g. {example}")
    key, raw = item.split("=", 1)
    return key.strip(), _parse(raw.strip())


def _parse(raw: str) -> Any:
    try:
        return json.loads(raw)
    except json.JSONDecodeError:
        return raw


def flatten(data: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested dicts as one dict of dotted keys (``{"planner": {"horizon": 30}}`` -> ``{"planner.horizon": 30}``);
    an empty dict stays a value of its own."""
    out: dict[str, Any] = {}
    for key, value in data.items():
        if isinstance(value, dict) and value:
            out.update(flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


ANY_VALUE: Any = object()
"""In ``changed_settings``' ``added_later``: a setting that shaped none of the recorded runs, any value goes."""
_MISSING: Any = object()


def changed_settings(
    recorded: dict[str, Any],
    current: dict[str, Any],
    added_later: dict[str, Any] | None = None,
    ignored: tuple[str, ...] = (),
) -> list[tuple[str, Any, Any]]:
    """The settings that differ between a recorded run (or bench) and the current one: (dotted key, recorded
    value, current value), sorted by key; a value one side lacks is None.

    Both sides are compared as JSON would write them (flattened). A key the record lacks that ``added_later``
    names (itself or a section above it) counts as what the recorded run did before the setting existed:
    that value, or ``ANY_VALUE`` for a section that could not have shaped it. ``ignored`` keys (and the keys
    under them) never count: what a resume may change, such as the episode budget.
    """
    added_later = added_later or {}

    def under(key: str, names: Any) -> Any:
        return next((names[n] for n in names if key == n or key.startswith(n + ".")), _MISSING)

    theirs, ours = flatten(json.loads(json.dumps(recorded))), flatten(json.loads(json.dumps(current)))
    ignore = dict.fromkeys(ignored, True)
    differ = []
    for key in sorted(set(theirs) | set(ours)):
        if under(key, ignore) is not _MISSING:
            continue
        old = theirs[key] if key in theirs else under(key, added_later)
        new = ours.get(key, _MISSING)
        if old is not ANY_VALUE and old != new:
            differ.append((key, None if old is _MISSING else old, None if new is _MISSING else new))
    return differ


def describe_changes(differ: list[tuple[str, Any, Any]], most: int = 6) -> str:
    """``changed_settings``' differences as the text of an error: ``key: old there, new now``, the first ``most``."""
    shown = ", ".join(f"{k}: {old!r} there, {new!r} now" for k, old, new in differ[:most])
    return shown + (f" and {len(differ) - most} more" if len(differ) > most else "")


KEYS_LISTED = "python -m ai_agent train --help lists every key with its default"
"""Where an unknown agent key's error sends the user for the full list."""


def unknown_key(key: str, keys: list[str], noun: str = "config key", listed: str = KEYS_LISTED) -> str:
    """The error for a ``--set`` key that is not one of ``keys``: the closest key, if one is close, and the
    keys of the section it names (``planner.``), else the top-level keys and the sections; ``listed`` says
    where the full list is.

    ``unknown config key 'planner.iteration'; did you mean 'planner.iterations'? The keys of planner:
    planner.{horizon, candidates, ...} (...)``
    """
    import difflib

    section, _, name = key.rpartition(".")
    in_section = [k[len(section) + 1 :] for k in keys if section and k.startswith(section + ".")]
    # Within a known section the name alone is compared: the section's prefix would make any name look close.
    if in_section:
        close = [f"{section}.{k}" for k in difflib.get_close_matches(name, in_section, n=1)]
    else:
        close = difflib.get_close_matches(key, keys, n=1)
    message = f"unknown {noun} {key!r}" + (f"; did you mean {close[0]!r}? The" if close else "; the")
    if in_section:
        message += f" keys of {section}: {section}.{{{', '.join(in_section)}}}"
    else:
        top = [k for k in keys if "." not in k]
        sections = list(dict.fromkeys(k.split(".")[0] + ".*" for k in keys if "." in k))
        message += f" keys: {', '.join([*top, *sections])}"
    return f"{message} ({listed})"


def require(condition: bool, message: str) -> None:
    """The validators' one way to fail: ValueError with a message that names the key and its value."""
    if not condition:
        raise ValueError(message)


def check_literals(config: Any, section: str) -> None:
    """Every ``Literal`` field of a config dataclass holds one of its values (``--set`` checks them as it sets
    them, a constructor's arguments are checked here)."""
    for name, hint in typing.get_type_hints(type(config)).items():
        if typing.get_origin(hint) is Literal and getattr(config, name) not in typing.get_args(hint):
            allowed = ", ".join(map(repr, typing.get_args(hint)))
            raise ValueError(f"{section}.{name}={getattr(config, name)!r} is not allowed; choose one of {allowed}")


def set_key(config: Any, key: str, value: Any) -> None:
    target = config
    parts = key.split(".")
    for part in parts[:-1]:
        if not dataclasses.is_dataclass(target) or part not in {f.name for f in dataclasses.fields(target)}:
            raise ValueError(unknown_key(key, all_keys(config)))
        target = getattr(target, part)
    fields = {f.name: f for f in dataclasses.fields(target)} if dataclasses.is_dataclass(target) else {}
    name = parts[-1]
    if name not in fields or dataclasses.is_dataclass(getattr(target, name)):
        raise ValueError(unknown_key(key, all_keys(config)))
    hint = typing.get_type_hints(type(target))[name]
    setattr(target, name, _coerce(key, value, hint))


def parse_input_differences(key: str, value: Any) -> tuple[tuple[int, int, float], ...]:
    """``model.input_differences`` as ``(i, j, k)`` triples, from a list of ``[i, j]`` or ``[i, j, k]`` entries
    (columns i, j ints, k a number, 1 where left out)."""
    example = "e.g. [[0, 6, 0.652], [1, 7, 0.698]]"
    if not isinstance(value, list | tuple):
        raise ValueError(f"{key} must be a list of [i, j] or [i, j, k] entries, {example}; got {value!r}")
    out = []
    for entry in value:
        ok = isinstance(entry, list | tuple) and len(entry) in (2, 3)
        ok = ok and all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in entry[:2])
        ok = ok and (len(entry) == 2 or (isinstance(entry[2], int | float) and not isinstance(entry[2], bool)))
        if not ok:
            raise ValueError(
                f"{key}: entry {entry!r} must be [i, j] or [i, j, k] with columns i, j >= 0 and a number k, {example}"
            )
        out.append((int(entry[0]), int(entry[1]), float(entry[2]) if len(entry) == 3 else 1.0))
    return tuple(out)


def _coerce(key: str, value: Any, hint: Any) -> Any:
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is Literal:
        if value not in args:
            raise ValueError(f"{key}={value!r} is not allowed; choose one of {', '.join(map(repr, args))}")
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _coerce(key, value, arg)
            except ValueError as e:
                errors.append(str(e))
        raise ValueError("; ".join(errors))
    if origin is tuple and args and typing.get_origin(args[0]) is tuple:
        return parse_input_differences(key, value)
    if origin is tuple:
        if not isinstance(value, list | tuple) or not all(isinstance(v, int) for v in value):
            raise ValueError(f"{key} must be a list of ints, e.g. [64, 64]; got {value!r}")
        return tuple(value)
    if hint is bool:
        if not isinstance(value, bool):
            raise ValueError(f"{key} must be true or false, got {value!r}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{key} must be an integer, got {value!r}")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ValueError(f"{key} must be a number, got {value!r}")
        return float(value)
    if hint is str:
        return str(value)
    return value


def all_keys(config: Any, prefix: str = "") -> list[str]:
    keys: list[str] = []
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if dataclasses.is_dataclass(value):
            keys += all_keys(value, f"{prefix}{f.name}.")
        else:
            keys.append(f"{prefix}{f.name}")
    return keys


def field_docs(cls: type) -> dict[str, str]:
    """The docstrings written under the fields of a dataclass (and its bases), by field name.

    Python keeps no attribute docstrings at run time, so they are read from the class's source.
    """
    import ast
    import inspect
    import textwrap

    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass):
            continue
        try:
            tree = ast.parse(textwrap.dedent(inspect.getsource(klass)))
        except (OSError, TypeError):  # no source (e.g. a frozen application): no docs
            continue
        body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
        for node, following in itertools.pairwise(body):
            if (
                isinstance(node, ast.AnnAssign)
                and isinstance(node.target, ast.Name)
                and isinstance(following, ast.Expr)
                and isinstance(following.value, ast.Constant)
                and isinstance(following.value.value, str)
            ):
                docs[node.target.id] = " ".join(following.value.value.split())
    return docs


def describe_keys(config: Any, prefix: str = "") -> list[str]:
    """One line per ``--set`` key of a config dataclass: ``key = default: docstring``."""
    lines = []
    docs = field_docs(type(config))
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if dataclasses.is_dataclass(value):
            lines += describe_keys(value, f"{prefix}{f.name}.")
        else:
            doc = docs.get(f.name)
            lines.append(f"  {prefix}{f.name} = {value!r}" + (f": {doc}" if doc else ""))
    return lines
