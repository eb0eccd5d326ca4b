"""PyYAML's loader with bounds: a depth limit, a node budget and an alias budget.

The composer and safe constructor of PyYAML, counting as they go, on libyaml's
scanner and parser where PyYAML has them (ten times as fast as its own): a file
nested deeper than :data:`MAX_DEPTH`, with more than :data:`MAX_NODES` values, or
whose aliases would expand past :data:`MAX_ALIAS_NODES` nodes is refused at the
node that crosses the bound, before anything recurses or expands. Dates stay
strings. :mod:`distarch.yamlfile` reads files through :data:`BoundedLoader` (and
re-exports the bounds); this module is PyYAML's machinery only, apart so that one
reads as files, errors and lines.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import yaml

__all__ = ["LIBYAML", "MAX_ALIAS_NODES", "MAX_DEPTH", "MAX_NODES", "BoundedLoader"]

MAX_DEPTH = 64
"""The deepest nesting of lists and mappings (the deepest shipped file has 7 levels)."""
MAX_NODES = 50_000
"""The most values (scalars, lists, mappings) a file may hold (a world of 500 walls
has about 8000)."""
MAX_ALIAS_NODES = 10_000
"""The nodes that aliases may add in all, counted as if every alias were expanded."""


class _Refused(yaml.MarkedYAMLError):
    """A bound of this module crossed while composing (a YAML error with a mark)."""

    def __init__(self, problem: str, mark: Any) -> None:
        super().__init__(None, None, problem, mark)


class _Bounds(yaml.composer.Composer, yaml.constructor.SafeConstructor):
    """PyYAML's composer and safe constructor with a depth limit, a node budget and an
    alias budget.

    ``compose_node`` is where PyYAML recurses (one call per level); each call is
    counted before it goes deeper. Every composed node gets its expanded size and
    depth (as if its aliases were copies) from its children's, so an alias is
    charged what it would expand to, and a chain of aliases cannot build deep or
    wide data from a small file.
    """

    def _start_bounds(self) -> None:
        self._depth = 0
        self._nodes = 0
        self._aliased = 0
        self._stats: dict[int, tuple[int, int]] = {}  # id(node) -> (size, depth)

    def compose_node(self, parent: Any, index: Any) -> Any:
        event: Any = self.peek_event()  # type: ignore[attr-defined]  # the parser's
        if isinstance(event, yaml.AliasEvent):
            node = super().compose_node(parent, index)
            stats = self._stats.get(id(node))
            if stats is None:
                raise _Refused(f"alias *{event.anchor} inside its own anchor", event.start_mark)
            self._aliased += stats[0]
            if self._aliased > MAX_ALIAS_NODES:
                raise _Refused(
                    f"aliases expand to more than {MAX_ALIAS_NODES} nodes",
                    event.start_mark,
                )
            return node
        self._nodes += 1
        if self._nodes > MAX_NODES:
            raise _Refused(f"more than {MAX_NODES} values", event.start_mark)
        self._depth += 1
        if self._depth > MAX_DEPTH:
            raise _Refused(f"nested more than {MAX_DEPTH} levels deep", event.start_mark)
        try:
            node = super().compose_node(parent, index)
        finally:
            self._depth -= 1
        children: list[Any]
        if isinstance(node, yaml.MappingNode):
            children = [n for pair in node.value for n in pair]
        elif isinstance(node, yaml.SequenceNode):
            children = list(node.value)
        else:
            children = []
        size, depth = 1, 1
        for c in children:
            cs, cd = self._stats[id(c)]
            size += cs
            depth = max(depth, cd + 1)
        if depth > MAX_DEPTH:
            raise _Refused(
                f"nested more than {MAX_DEPTH} levels deep (aliases expanded)",
                event.start_mark,
            )
        self._stats[id(node)] = (size, depth)
        return node

    def construct_object(self, node: Any, deep: bool = False) -> Any:
        try:
            return super().construct_object(node, deep)
        except yaml.YAMLError:
            raise
        except (ValueError, TypeError, OverflowError) as e:
            # An integer of more than 4300 digits (Python's limit), say.
            raise yaml.constructor.ConstructorError(
                None, None, f"cannot read this value: {e}", node.start_mark
            ) from None


# Dates stay strings: no file of ours has a date, and `2024-13-45` is not one.
def _date_as_str(loader: _Bounds, node: yaml.Node) -> str:
    return str(loader.construct_scalar(node))  # type: ignore[arg-type]


_Bounds.add_constructor("tag:yaml.org,2002:timestamp", _date_as_str)  # type: ignore[type-var]


class _PureLoader(_Bounds, yaml.SafeLoader):
    """PyYAML's own reader, scanner and parser (where PyYAML has no libyaml)."""

    def __init__(self, stream: str) -> None:
        yaml.SafeLoader.__init__(self, stream)
        self._start_bounds()


_CParser: Any
try:
    from yaml._yaml import CParser as _CParser
except ImportError:  # pragma: no cover - PyYAML built without libyaml
    _CParser = None

BoundedLoader: Callable[[str], _Bounds]
"""The bounded loader: ``BoundedLoader(text).get_single_node()`` and so on."""
#: Whether it runs on libyaml (whose error positions count UTF-8 bytes, not characters).
LIBYAML: bool
if _CParser is not None:
    LIBYAML = True

    class _FastLoader(_Bounds, yaml.resolver.Resolver, _CParser):  # type: ignore[misc]
        """libyaml's scanner and parser (ten times as fast as PyYAML's own) under the
        bounded composer: ``check_event``/``peek_event``/``get_event`` are libyaml's."""

        def __init__(self, stream: str) -> None:
            _CParser.__init__(self, stream)
            yaml.composer.Composer.__init__(self)
            yaml.constructor.SafeConstructor.__init__(self)
            yaml.resolver.Resolver.__init__(self)
            self._start_bounds()

    BoundedLoader = _FastLoader
else:  # pragma: no cover
    LIBYAML = False
    BoundedLoader = _PureLoader
