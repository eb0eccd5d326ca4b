"""YAML files validated by pydantic, with errors that name the file, the line and the key.

Both the world file (``sim.config``) and the deployment file
(``distarch.runtime.deployment``) load through :func:`parse_yaml_model`: the YAML
is composed to a node tree first (which keeps the line of every key), checked for
duplicate keys (PyYAML would silently keep the last), built into plain data, and
validated by a pydantic model whose errors are mapped back to lines::

    deploy/a.yaml:12: hosts[1].goals[0].behavior: unknown key (known: type, params)
"""

from __future__ import annotations

import typing
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

import pydantic
import yaml
from pydantic import BaseModel

from .errors import ConfigError

__all__ = [
    "ConfigIssue",
    "FileConfigError",
    "Loc",
    "format_loc",
    "line_of",
    "parse_yaml_model",
]

Loc = tuple[str | int, ...]
M = TypeVar("M", bound=BaseModel)


@dataclass(frozen=True)
class ConfigIssue:
    """One problem in a file: where (key path and, if known, line) and what."""

    loc: Loc
    message: str
    line: int | None = None

    @property
    def path(self) -> str:
        """The key path, e.g. ``walls[3].from``."""
        return format_loc(self.loc)


def format_loc(loc: Loc) -> str:
    """``("walls", 3, "from")`` -> ``"walls[3].from"``; ``()`` -> ``"(top level)"``."""
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else part)
    return out or "(top level)"


class FileConfigError(ConfigError, ValueError):
    """A file that is not valid. ``str()`` is one line per problem:
    ``<file>:<line>: <key path>: <message>``."""

    def __init__(self, issues: list[ConfigIssue], source: str = "<file>") -> None:
        self.issues = issues
        self.source = source
        super().__init__(self._text())

    def _text(self) -> str:
        lines = []
        for issue in self.issues:
            where = self.source if issue.line is None else f"{self.source}:{issue.line}"
            lines.append(f"{where}: {issue.path}: {issue.message}")
        return "\n".join(lines)


def parse_yaml_model(
    text: str,
    model: type[M],
    source: str,
    *,
    error: Callable[[list[ConfigIssue], str], FileConfigError] = FileConfigError,
    what: str = "file",
) -> tuple[M, dict[Loc, int]]:
    """Validate YAML ``text`` against ``model``; return it and the line of every key.

    Raises the ``error`` class (a :class:`FileConfigError`) listing every problem.
    """
    try:
        # The reader checks the characters as it is built: inside the try, so that a
        # control character is a clear error too.
        loader = yaml.SafeLoader(text)
    except yaml.YAMLError as e:
        raise error([ConfigIssue((), f"not valid YAML: {e}")], source) from None
    try:
        node = loader.get_single_node()
        if node is None:
            raise error([ConfigIssue((), f"empty {what}", 1)], source)
        lines: dict[Loc, int] = {}
        dups: list[ConfigIssue] = []
        _map_lines(node, (), lines, dups)
        if dups:
            raise error(dups, source)
        data: Any = loader.construct_document(node)
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        line = None if mark is None else mark.line + 1
        raise error([ConfigIssue((), f"not valid YAML: {e.problem}", line)], source) from e
    except yaml.YAMLError as e:
        raise error([ConfigIssue((), f"not valid YAML: {e}")], source) from e
    finally:
        loader.dispose()
    if not isinstance(data, dict):
        raise error([ConfigIssue((), f"a {what} is a mapping of keys", 1)], source)
    try:
        return model.model_validate(data), lines
    except pydantic.ValidationError as e:
        issues = [_issue_from_pydantic(model, err, lines) for err in e.errors()]
        raise error(issues, source) from e


def _map_lines(node: yaml.Node, loc: Loc, out: dict[Loc, int], dups: list[ConfigIssue]) -> None:
    """Record the (1-based) line of every key and list item under ``node``."""
    out.setdefault(loc, node.start_mark.line + 1)
    if isinstance(node, yaml.MappingNode):
        for key_node, value_node in node.value:
            line = key_node.start_mark.line + 1
            if not isinstance(key_node, yaml.ScalarNode):
                # `[]: x` or `{a: 1}: x`: YAML allows it, no file of ours means it.
                dups.append(
                    ConfigIssue(loc, "a key must be a plain name, not a list or a mapping", line)
                )
                continue
            key = key_node.value
            sub = (*loc, key)
            if sub in out:
                # PyYAML keeps the last of duplicate keys without a word; a file with
                # two `robot:` keys is a mistake worth naming.
                dups.append(ConfigIssue(sub, f"duplicate key (first on line {out[sub]})", line))
                continue
            out[sub] = line
            _map_lines(value_node, sub, out, dups)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            sub = (*loc, i)
            out[sub] = item.start_mark.line + 1
            _map_lines(item, sub, out, dups)


def line_of(loc: Loc, lines: dict[Loc, int]) -> int | None:
    """The line of ``loc``, or of the nearest enclosing key that has one."""
    for n in range(len(loc), -1, -1):
        if loc[:n] in lines:
            return lines[loc[:n]]
    return None


def _issue_from_pydantic(model: type[BaseModel], err: Any, lines: dict[Loc, int]) -> ConfigIssue:
    loc: Loc = tuple(err["loc"])
    kind = err["type"]
    if kind == "extra_forbidden":
        known = _known_keys(model, loc[:-1])
        message = "unknown key" + (f" (known: {', '.join(known)})" if known else "")
    elif kind == "missing":
        message = "missing key"
    else:
        message = str(err["msg"])
    return ConfigIssue(loc, message, line_of(loc, lines))


def _known_keys(root: type[BaseModel], loc: Loc) -> list[str]:
    """The keys the model at ``loc`` accepts (for a helpful 'unknown key' message)."""
    model: Any = root
    for part in loc:
        if isinstance(part, int):
            continue  # an index into a sequence of models: the element type was taken
        fields = getattr(model, "model_fields", {})
        field = next((f for n, f in fields.items() if (f.alias or n) == part), None)
        if field is None:
            return []
        model = _element_model(field.annotation)
        if model is None:
            return []
    return [f.alias or n for n, f in model.model_fields.items()]


def _element_model(ann: Any) -> Any:
    """The model type inside an annotation such as ``Model``, ``tuple[Model, ...]``,
    ``list[Model]``, ``Model | None`` or ``dict[str, Model]``."""
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return ann
    for arg in typing.get_args(ann):
        found = _element_model(arg)
        if found is not None:
            return found
    return None
