"""The one registry: every type a deployment file or a goal change may name.

A deployment names behaviors, conditions, discovery rules, goal factories and device
sets by ``type``. Nothing is ever imported because a file or a message names it:
names come from this registry, which is filled from two places only.

1. **Entry points** of the installed distributions, one group per kind:

   ===========  =====================  ===============================================
   kind         entry-point group      what the name gives
   ===========  =====================  ===============================================
   behavior     ``distarch.behaviors``   ``cls(name=<goal or behavior name>, **params)``,
                                         a :class:`~distarch.behavior.Behavior`
   condition    ``distarch.conditions``  ``factory(**params)``: a condition
                                         (``snapshot -> bool``)
   discovery    ``distarch.discovery``   ``factory(name=..., **params)``, a
                                         :class:`~distarch.goals.DiscoveryRule`
   goal         ``distarch.goals``       ``factory(name=..., **params)``, a whole
                                         :class:`~distarch.goals.Goal` tree
   devices      ``distarch.devices``     ``factory(**params)``, a device set (a robot's
                                         drivers, stub devices, the simulator); it may
                                         have ``check(**params)``, which ``distarch
                                         check`` calls instead of building it
   ===========  =====================  ===============================================

   distarch registers its own types the same way (``pyproject.toml``: the paper's
   behaviors, the corridor example, the simulator as device set ``sim``). An entry
   point is loaded when a name is first used; one that fails to load is a
   :class:`PluginError` naming the entry point and its distribution. A package of
   your own registers with, in its ``pyproject.toml``::

       [project.entry-points."distarch.behaviors"]
       go_to_dock = "mypkg.dock:GoToDock"

2. **A deployment file's ``plugins:`` list**: modules that the person who runs the
   file chooses to import, as they would choose to run a script. Their attributes
   are named ``module:attribute`` (``type: mypkg.dock:GoToDock``), and only for a
   module on the list (else an error says to add it). :meth:`Registry.resolve`
   with ``trusted=False`` (what arrives over the network: a person's goal change)
   accepts registered names only and refuses any ``module:attribute`` before
   anything is imported.

This module reads package metadata and imports plugins; the core never imports it.
"""

from __future__ import annotations

import importlib
import importlib.metadata as metadata
import importlib.util
import re
import sys
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any, Literal

from .errors import ConfigError

__all__ = [
    "GROUPS",
    "KINDS",
    "Kind",
    "PluginError",
    "Registry",
    "installed",
]

Kind = Literal["behavior", "condition", "discovery", "goal", "devices"]
KINDS: tuple[Kind, ...] = ("behavior", "condition", "discovery", "goal", "devices")
GROUPS: Mapping[Kind, str] = {
    "behavior": "distarch.behaviors",
    "condition": "distarch.conditions",
    "discovery": "distarch.discovery",
    "goal": "distarch.goals",
    "devices": "distarch.devices",
}
"""The entry-point group of each kind."""

_MODULE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")
_ATTR = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")


class PluginError(ConfigError):
    """A type that is not registered, refused where it is named, or fails to load."""


@dataclass(frozen=True)
class _Entry:
    """One registered name: an entry point, loaded on first use."""

    kind: Kind
    name: str
    point: metadata.EntryPoint

    @property
    def origin(self) -> str:
        dist = getattr(self.point, "dist", None)
        where = f" of {dist.name} {dist.version}" if dist is not None else ""
        return f"entry point {self.point.name} = {self.point.value!r} in {GROUPS[self.kind]}{where}"


@dataclass
class Registry:
    """Types by kind and name: entry points, and the modules of a file's ``plugins:``.

    One registry belongs to one deployment (a :class:`~distarch.runtime.deployment.Plan`);
    it caches what it has loaded. Build it with :func:`installed` and
    :meth:`with_modules`.
    """

    entries: Mapping[Kind, Mapping[str, _Entry]]
    modules: Mapping[str, ModuleType] = field(default_factory=dict)
    """The trusted modules of the file's ``plugins:`` list, imported."""
    _loaded: dict[tuple[Kind, str], Any] = field(default_factory=dict, repr=False)

    # -- building ------------------------------------------------------------------------
    def with_modules(self, names: Iterable[str], beside: Path | None = None) -> Registry:
        """This registry and the modules ``names`` (a file's ``plugins:``), imported now.

        ``beside``: the deployment file's folder. A module found nowhere on the path but
        there (``mydock.py`` next to the file, as a user writes it) is imported from it:
        the folder goes at the *end* of ``sys.path``, so an installed module of the same
        name still wins.

        Raises :class:`PluginError` for a name that is not a module name or a module
        that fails to import (the error names it and says why).
        """
        mods = dict(self.modules)
        for name in names:
            if not _MODULE.match(name):
                raise PluginError(f"plugin {name!r} is not a module name (a.b.c)")
            if name in mods:
                continue
            top = name.split(".")[0]
            if (
                beside is not None
                and importlib.util.find_spec(top) is None
                and ((beside / f"{top}.py").is_file() or (beside / top / "__init__.py").is_file())
                and str(beside) not in sys.path
            ):
                sys.path.append(str(beside))
            try:
                mods[name] = importlib.import_module(name)
            except Exception as e:  # a plugin's own import-time code may raise anything
                raise PluginError(
                    f"plugin module {name!r} cannot be imported: {type(e).__name__}: {e}"
                ) from None
        return Registry(self.entries, mods)

    # -- looking up ----------------------------------------------------------------------
    def names(self, kind: Kind) -> list[str]:
        """The registered names of ``kind``, sorted."""
        return sorted(self.entries.get(kind, {}))

    def resolve(self, kind: Kind, name: str, *, trusted: bool = True) -> Any:
        """The callable that ``name`` names as a ``kind``.

        ``trusted``: ``name`` comes from a file the person running it chose (then a
        ``module:attribute`` of a module on its ``plugins:`` list is allowed);
        ``False`` for anything from the network: registered names only, and a
        ``module:attribute`` is refused without importing anything.
        """
        if ":" in name:
            return self._attribute(kind, name, trusted)
        key = (kind, name)
        if key in self._loaded:
            return self._loaded[key]
        entry = self.entries.get(kind, {}).get(name)
        if entry is None:
            known = ", ".join(self.names(kind)) or "none"
            hint = "" if trusted else "; a goal change may name only registered types"
            raise PluginError(f"unknown {kind} type {name!r} (registered: {known}{hint})")
        try:
            obj = entry.point.load()
        except Exception as e:
            raise PluginError(
                f"{kind} type {name!r}: its plugin fails to load ({entry.origin}):"
                f" {type(e).__name__}: {e}"
            ) from None
        if not callable(obj):
            raise PluginError(f"{kind} type {name!r} ({entry.origin}) is not callable")
        self._loaded[key] = obj
        return obj

    def _attribute(self, kind: Kind, name: str, trusted: bool) -> Any:
        mod_name, _, attr = name.partition(":")
        if not trusted:
            raise PluginError(
                f"{kind} type {name!r}: a goal change may name only registered types"
                f" (registered: {', '.join(self.names(kind)) or 'none'}); module:attribute"
                " is refused here and nothing was imported"
            )
        if not _MODULE.match(mod_name) or not _ATTR.match(attr):
            raise PluginError(f"{kind} type {name!r}: give module:attribute (a.b:Name)")
        module = self.modules.get(mod_name)
        if module is None:
            raise PluginError(
                f"{kind} type {name!r}: module {mod_name!r} is not imported; add it to the"
                f" file's plugins list (plugins: [{mod_name}]) to import it, or register"
                " the type as an entry point"
            )
        obj: Any = module
        for part in attr.split("."):
            try:
                obj = getattr(obj, part)
            except AttributeError:
                raise PluginError(
                    f"{kind} type {name!r}: module {mod_name!r} has no {attr!r}"
                ) from None
        if not callable(obj):
            raise PluginError(f"{kind} type {name!r} is not callable")
        return obj

    def table(self, kind: Kind) -> dict[str, Callable[..., Any]]:
        """Every registered ``kind`` by name, loaded (a broken plugin raises)."""
        return {n: self.resolve(kind, n) for n in self.names(kind)}


def installed() -> Registry:
    """A registry of the entry points of the installed distributions (not loaded yet).

    When two distributions register the same name of a kind, the first found wins
    (the order of ``sys.path``), as Python's import does for modules.
    """
    found = metadata.entry_points()
    entries: dict[Kind, dict[str, _Entry]] = {}
    for kind in KINDS:
        table: dict[str, _Entry] = {}
        for ep in found.select(group=GROUPS[kind]):
            table.setdefault(ep.name, _Entry(kind, ep.name, ep))
        entries[kind] = table
    return Registry(entries)
