"""YAML loading with path-qualified, line-numbered error messages (never a traceback)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from uamflight.errors import ConfigError

M = TypeVar("M", bound=BaseModel)
MAX_FILE_BYTES = 1_000_000


def _line_index(node: yaml.Node, prefix: tuple[Any, ...], out: dict[tuple[Any, ...], int]) -> None:
    out[prefix] = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        for key_node, value_node in node.value:
            key = key_node.value
            out[(*prefix, key)] = key_node.start_mark.line + 1
            _line_index(value_node, (*prefix, key), out)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            _line_index(item, (*prefix, i), out)


def read_yaml(path: Path) -> tuple[Any, dict[tuple[Any, ...], int]]:
    """Parse a YAML file; return the data and a map from key paths to line numbers."""
    name = str(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ConfigError([f"{name}: cannot read: {exc.strerror or exc}"]) from exc
    if len(raw) > MAX_FILE_BYTES:
        raise ConfigError([f"{name}: file is larger than {MAX_FILE_BYTES} bytes"])
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError([f"{name}: not UTF-8 text (byte {exc.start})"]) from exc
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError([f"{name}: not valid YAML{where}: {problem}"]) from exc
    lines: dict[tuple[Any, ...], int] = {}
    if node is not None:
        _line_index(node, (), lines)
    return data, lines


def _line_for(loc: tuple[Any, ...], lines: dict[tuple[Any, ...], int]) -> int | None:
    for n in range(len(loc), 0, -1):
        if loc[:n] in lines:
            return lines[loc[:n]]
    return None


def format_validation(name: str, exc: ValidationError, lines: dict[tuple[Any, ...], int]) -> list[str]:
    problems = []
    for err in exc.errors(include_url=False):
        loc = tuple(err["loc"])
        # Pydantic adds the union tag as a path element; it is not a key the user wrote.
        shown = ".".join(str(p) for p in loc) or "(top level)"
        line = _line_for(loc, lines)
        where = f" (line {line})" if line is not None else ""
        msg = err["msg"].removeprefix("Value error, ")
        problems.append(f"{name}: {shown}: {msg}{where}")
    return problems


def load_model(path: str | Path, model: type[M]) -> M:
    """Read `path` and validate it as `model`; raise `ConfigError` listing every problem."""
    p = Path(path)
    data, lines = read_yaml(p)
    if data is None:
        raise ConfigError([f"{p}: file is empty"])
    if not isinstance(data, dict):
        raise ConfigError([f"{p}: (top level): expected a mapping of keys, got {type(data).__name__}"])
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation(str(p), exc, lines)) from exc
