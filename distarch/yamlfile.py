"""YAML files validated by pydantic, with errors that name the file, the line and the key.

Both the world file (``sim.config``) and the deployment file
(``distarch.runtime.deployment``) load through :func:`parse_yaml_model`: the YAML
is composed to a node tree first (which keeps the line of every key), checked for
duplicate keys (PyYAML would silently keep the last), built into plain data, and
validated by a pydantic model whose errors are mapped back to lines::

    deploy/a.yaml:12: hosts[1].goals[0].behavior: unknown key (known: type, params)

Files are read by :func:`read_text_file` and parsed by :func:`load_yaml_model`,
within fixed bounds, so that no file can take unbounded memory or time and every
bad one is refused with one line per problem (never a traceback):

* at most :data:`MAX_FILE_BYTES` (1 MiB), read in chunks of 64 KiB, and only regular
  files (not ``/dev/zero``, a FIFO, a directory or a socket);
* UTF-8 text (a byte-order mark is allowed);
* nesting at most :data:`MAX_DEPTH` (64) levels deep, checked as each node is
  composed, before anything recurses; at most :data:`MAX_NODES` (50 000) values;
* aliases (``*name``) that add at most :data:`MAX_ALIAS_NODES` (10 000) nodes in
  all when expanded (a "billion laughs" file is refused at the alias that crosses
  the budget), and no alias inside its own anchor;
* dates stay strings, and a value PyYAML cannot build (an integer of more than 4300
  digits, say) is an error with its line.

The bounded PyYAML loader itself is :mod:`distarch.yamlloader` (its bounds are
re-exported here).

This module and :mod:`distarch.plugins` are the only modules of ``distarch/*.py``
that touch the file system; the core (activation, auctions, goals, the engine) never
imports them.
"""

from __future__ import annotations

import os
import stat
import typing
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import pydantic
import yaml
from pydantic import BaseModel

from .errors import ConfigError
from .yamlloader import LIBYAML, MAX_ALIAS_NODES, MAX_DEPTH, MAX_NODES, BoundedLoader

__all__ = [
    "MAX_ALIAS_NODES",
    "MAX_DEPTH",
    "MAX_FILE_BYTES",
    "MAX_NODES",
    "ConfigIssue",
    "FileConfigError",
    "Loc",
    "format_loc",
    "line_of",
    "load_yaml",
    "load_yaml_model",
    "parse_yaml",
    "parse_yaml_model",
    "read_text_file",
]

MAX_FILE_BYTES = 1 << 20
"""The largest deployment, world or goal file read (1 MiB; the largest shipped is 8 KiB)."""
MAX_ISSUES = 20
"""Problems listed one per line; beyond, one more line says how many were left out."""
_CHUNK = 1 << 16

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
        for issue in self.issues[:MAX_ISSUES]:
            where = self.source if issue.line is None else f"{self.source}:{issue.line}"
            lines.append(f"{where}: {issue.path}: {issue.message}")
        if len(self.issues) > MAX_ISSUES:
            lines.append(f"{self.source}: ... and {len(self.issues) - MAX_ISSUES} more problems")
        return "\n".join(lines)


# -- reading a file, within bounds ------------------------------------------------------


def read_text_file(
    path: str | Path,
    *,
    error: Callable[[list[ConfigIssue], str], FileConfigError] = FileConfigError,
    limit: int = MAX_FILE_BYTES,
    what: str = "file",
) -> str:
    """The UTF-8 text of the regular file at ``path``, at most ``limit`` bytes.

    Opened without blocking (a FIFO with no writer does not hang the caller), checked
    to be a regular file on the open descriptor, and read in chunks up to one byte
    past the limit. Raises ``error`` (a :class:`FileConfigError`) with one line.
    """
    source = str(path)

    def refuse(message: str, line: int | None = None) -> FileConfigError:
        return error([ConfigIssue((), message, line)], source)

    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
    except FileNotFoundError:
        raise refuse(f"no such {what}") from None
    except IsADirectoryError:
        raise refuse(f"is a directory, not a {what}") from None
    except OSError as e:
        raise refuse(f"cannot open: {e.strerror or e}") from None
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            kind = (
                "a directory"
                if stat.S_ISDIR(mode)
                else "a FIFO"
                if stat.S_ISFIFO(mode)
                else "a device"
                if stat.S_ISCHR(mode) or stat.S_ISBLK(mode)
                else "a socket"
                if stat.S_ISSOCK(mode)
                else "not a regular file"
            )
            raise refuse(f"is {kind}, not a regular {what}")
        chunks: list[bytes] = []
        size = 0
        while size <= limit:
            chunk = os.read(fd, min(_CHUNK, limit + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    except OSError as e:
        raise refuse(f"cannot read: {e.strerror or e}") from None
    finally:
        os.close(fd)
    if size > limit:
        raise refuse(f"larger than {limit} bytes, the limit for a {what}")
    data = b"".join(chunks)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        raise refuse(
            f"not UTF-8 text (byte 0x{data[e.start]:02x} at offset {e.start}): a {what}"
            " is a YAML text file",
            line,
        ) from None


def load_yaml_model(
    path: str | Path,
    model: type[M],
    *,
    error: Callable[[list[ConfigIssue], str], FileConfigError] = FileConfigError,
    what: str = "file",
) -> tuple[M, dict[Loc, int]]:
    """:func:`read_text_file`, then :func:`parse_yaml_model`."""
    text = read_text_file(path, error=error, what=what)
    return parse_yaml_model(text, model, str(path), error=error, what=what)


def load_yaml(
    path: str | Path,
    *,
    error: Callable[[list[ConfigIssue], str], FileConfigError] = FileConfigError,
    what: str = "file",
) -> Any:
    """Plain data from the YAML file at ``path`` (within the bounds of this module)."""
    text = read_text_file(path, error=error, what=what)
    return parse_yaml(text, str(path), error=error, what=what)


def parse_yaml(
    text: str,
    source: str = "<file>",
    *,
    error: Callable[[list[ConfigIssue], str], FileConfigError] = FileConfigError,
    what: str = "file",
    lines: dict[Loc, int] | None = None,
) -> Any:
    """Plain data from YAML ``text``: one document, duplicate keys refused, within the
    bounds above; ``lines`` (if given) receives the line of every key.

    Raises ``error`` (a :class:`FileConfigError`) and nothing else.
    """
    if len(text) > MAX_FILE_BYTES:
        raise error([ConfigIssue((), f"larger than {MAX_FILE_BYTES} characters")], source)
    try:
        # The reader checks the characters (as it is built, or as it reads): inside
        # the try, so that a control character is a clear error too.
        loader: Any = BoundedLoader(text)
    except yaml.YAMLError as e:
        raise _yaml_error(e, text, source, error) from None
    try:
        node = loader.get_single_node()
        if node is None:
            raise error([ConfigIssue((), f"empty {what}", 1)], source)
        found: dict[Loc, int] = {} if lines is None else lines
        dups: list[ConfigIssue] = []
        _map_lines(node, (), found, dups)
        if dups:
            raise error(dups, source)
        return loader.construct_document(node)
    except yaml.YAMLError as e:
        raise _yaml_error(e, text, source, error) from None
    finally:
        loader.dispose()


def _yaml_error(
    e: yaml.YAMLError,
    text: str,
    source: str,
    error: Callable[[list[ConfigIssue], str], FileConfigError],
) -> FileConfigError:
    """PyYAML's error as one line with its line number."""
    if isinstance(e, yaml.reader.ReaderError):
        # Its position counts characters (PyYAML's reader) or UTF-8 bytes (libyaml's).
        pos = e.position
        before = text.encode("utf-8")[:pos].count(b"\n") if LIBYAML else text.count("\n", 0, pos)
        char = e.character if isinstance(e.character, int) else ord(e.character)
        message = f"not valid YAML: control character #x{char:04x} is not allowed"
        return error([ConfigIssue((), message, before + 1)], source)
    if isinstance(e, yaml.MarkedYAMLError):
        mark = e.problem_mark or e.context_mark
        at = None if mark is None else mark.line + 1
        problem = e.problem if not e.context else f"{e.context}, {e.problem}"
        return error([ConfigIssue((), f"not valid YAML: {_one_line(str(problem))}", at)], source)
    return error([ConfigIssue((), f"not valid YAML: {_one_line(str(e))}")], source)


def _one_line(text: str) -> str:
    return " ".join(text.split())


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
    lines: dict[Loc, int] = {}
    data = parse_yaml(text, source, error=error, what=what, lines=lines)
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
