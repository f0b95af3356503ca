"""YAML loading with path-qualified, line-numbered error messages (never a traceback)."""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from uamflight.errors import ConfigError

M = TypeVar("M", bound=BaseModel)
MAX_FILE_BYTES = 1_000_000
MAX_DEPTH = 64  # our deepest file nests 5 levels
MAX_EXPANDED_NODES = 200_000  # values after alias expansion; the biggest shipped file has ~2 000


def shipped_dir(package: str, name: str) -> Path:
    """The data folder `name` shipped inside `package`, found by importlib.resources (wheel or editable).

    In the repository the folder is a relative symlink (uamflight/defaults -> ../config); a wheel copies
    the files. Resolved, so messages name the file users edit.
    """
    found = resources.files(package) / name
    if not isinstance(found, Path):  # a zipped install: the loaders need real files
        raise ConfigError([f"{package}/{name}: not on the file system ({found!r})"])
    return found.resolve()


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


class _Bounds:
    """What a config file may be: anything beyond is refused before it is built (never a hang or a crash)."""

    max_depth = MAX_DEPTH
    max_nodes = MAX_EXPANDED_NODES


def _check_events(text: str, name: str) -> None:
    """Nesting depth from the event stream: PyYAML's parser is iterative, its composer recursive."""
    depth = 0
    for ev in yaml.parse(text, Loader=yaml.SafeLoader):
        if isinstance(ev, yaml.CollectionStartEvent):
            depth += 1
            if depth > _Bounds.max_depth:
                line = ev.start_mark.line + 1 if ev.start_mark is not None else 0
                raise ConfigError([f"{name}: nested deeper than {_Bounds.max_depth} levels (line {line})"])
        elif isinstance(ev, yaml.CollectionEndEvent):
            depth -= 1


def _check_nodes(root: yaml.Node, name: str) -> None:
    """Alias expansion bounded (billion laughs), no recursive alias, no duplicate keys in a mapping.

    Expanded size is counted once per distinct node (memoized), so a bomb is measured in microseconds.
    Duplicate keys are refused: YAML says keys are unique and PyYAML would silently keep the last one,
    so a file that sets a value twice would fly a value its author may not have meant.
    """
    size: dict[int, int] = {}
    active: set[int] = set()

    def walk(node: yaml.Node) -> int:
        key = id(node)
        if key in size:
            return size[key]
        if key in active:
            raise ConfigError([f"{name}: recursive alias (line {node.start_mark.line + 1})"])
        active.add(key)
        total = 1
        if isinstance(node, yaml.MappingNode):
            seen: dict[str, int] = {}
            for k, v in node.value:
                if isinstance(k, yaml.ScalarNode) and k.value != "<<":
                    if k.value in seen:
                        raise ConfigError(
                            [
                                f"{name}: duplicate key '{k.value[:64]}' (line {k.start_mark.line + 1}, "
                                f"first on line {seen[k.value]})"
                            ]
                        )
                    seen[k.value] = k.start_mark.line + 1
                total += walk(k) + walk(v)
                if total > _Bounds.max_nodes:
                    break
        elif isinstance(node, yaml.SequenceNode):
            for item in node.value:
                total += walk(item)
                if total > _Bounds.max_nodes:
                    break
        active.discard(key)
        if total > _Bounds.max_nodes:
            raise ConfigError(
                [f"{name}: more than {_Bounds.max_nodes} values once aliases are expanded (alias bomb?)"]
            )
        size[key] = total
        return total

    walk(root)


def _parse(text: str, name: str) -> tuple[Any, yaml.Node | None]:
    """Bounded safe parse of one YAML document: (data, root node); ConfigError on any problem."""
    try:
        _check_events(text, name)
        loader = yaml.SafeLoader(text)
        try:
            node = loader.get_single_node()
            if node is not None:
                _check_nodes(node, name)
            data = loader.construct_document(node) if node is not None else None
        finally:
            loader.dispose()
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError([f"{name}: not valid YAML{where}: {problem}"]) from exc
    except (ValueError, TypeError, RecursionError) as exc:
        # e.g. an integer of more than 4300 digits (int() refuses it), an unhashable merge
        raise ConfigError([f"{name}: not a usable YAML value: {str(exc)[:200]}"]) from exc
    return data, node


def parse_value(text: str, name: str) -> Any:
    """One YAML value given on a command line (`--set key=VALUE`), with the same bounds as a file."""
    return _parse(text, name)[0]


def read_yaml(path: Path) -> tuple[Any, dict[tuple[Any, ...], int]]:
    """Parse a YAML file; return the data and a map from key paths to line numbers.

    Bounded: size, nesting depth, alias expansion; duplicate keys and recursive aliases are errors.
    """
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
    data, node = _parse(text, name)
    lines: dict[tuple[Any, ...], int] = {}
    if node is not None:
        _line_index(node, (), lines)
    return data, lines


def _line_for(loc: tuple[Any, ...], lines: dict[tuple[Any, ...], int]) -> int | None:
    for n in range(len(loc), 0, -1):
        if loc[:n] in lines:
            return lines[loc[:n]]
    return None


def _user_path(loc: tuple[Any, ...], lines: dict[tuple[Any, ...], int]) -> tuple[Any, ...]:
    """Drop what Pydantic adds that the user never wrote: the tag of a discriminated union
    (`flight.mavsdk.url` -> `flight.url`). A step is a tag when it is not in the file but the step after it
    is, directly under the same parent."""
    if not lines:
        return loc
    out: list[Any] = []
    for i, part in enumerate(loc):
        here = (*out, part)
        if here not in lines and i + 1 < len(loc) and (*out, loc[i + 1]) in lines:
            continue
        out.append(part)
    return tuple(out)


def format_validation(name: str, exc: ValidationError, lines: dict[tuple[Any, ...], int]) -> list[str]:
    problems = []
    for err in exc.errors(include_url=False):
        loc = _user_path(tuple(err["loc"]), lines)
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
