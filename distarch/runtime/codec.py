"""Plain-data forms of sensor readings and actuator commands, for the wire.

Readings and commands are frozen dataclasses (see :mod:`distarch.devices`). On
the wire they are dicts ``{"$t": <registered name>, <field>: <value>, ...}``;
only registered classes decode, so a message can never make a host build an
arbitrary object. Register your own device types with :func:`register`: a robot's
plugin (a device set, see :mod:`distarch.plugins`) registers its own value types when
its module is imported, and the deployment loader loads the device set of every host
of a file, so that every host of the deployment can decode them. This module knows
only the core's value types (:mod:`distarch.devices`); it imports no robot.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from distarch import devices
from distarch.errors import DistarchError

__all__ = ["WireDecodeError", "decode_value", "encode_value", "register", "registered"]

_TYPES: dict[str, type] = {}
_NAMES: dict[type, str] = {}
# Field names per registered class: dataclasses.fields() per value is a hot cost.
_FIELDS: dict[type, tuple[str, ...]] = {}


class WireDecodeError(DistarchError):
    """A value on the wire that is not a registered type or does not fit it."""


def register(cls: type, name: str | None = None) -> type:
    """Allow dataclass ``cls`` on the wire under ``name`` (default: its class name)."""
    if not dataclasses.is_dataclass(cls):
        raise TypeError(f"{cls!r} is not a dataclass")
    key = name or cls.__name__
    other = _TYPES.get(key)
    if other is not None and other is not cls:
        raise ValueError(f"wire type name {key!r} is taken by {other!r}")
    _TYPES[key] = cls
    _NAMES[cls] = key
    _FIELDS[cls] = tuple(f.name for f in dataclasses.fields(cls))
    return cls


def registered() -> dict[str, type]:
    """The registered wire types by name."""
    return dict(_TYPES)


for _cls in devices.DEVICE_TYPES.values():
    register(_cls)


def _all_floats(seq: Any) -> bool:
    # Exact float type only (not bool/int, which must keep their own path).
    return bool(seq) and all(type(v) is float for v in seq)


def encode_value(obj: Any) -> Any:
    """A registered dataclass (or a plain value) as msgpack-ready data."""
    name = _NAMES.get(type(obj))
    if name is not None:  # a reading or a command: the usual value, looked up first
        out: dict[str, Any] = {"$t": name}
        for f in _FIELDS[type(obj)]:
            v = getattr(obj, f)
            out[f] = v if type(v) is float else encode_value(v)
        return out
    if obj is None or isinstance(obj, bool | int | str):
        return obj
    if isinstance(obj, float):
        return obj
    if isinstance(obj, tuple | list):
        if _all_floats(obj):
            return list(obj)  # a laser scan: 181 numbers, no call per number
        return [encode_value(v) for v in obj]
    if isinstance(obj, dict):
        return {str(k): encode_value(v) for k, v in obj.items()}
    raise TypeError(
        f"{type(obj).__name__} cannot travel: register it with distarch.runtime.codec.register"
    )


def decode_value(data: Any) -> Any:
    """The inverse of :func:`encode_value`; lists come back as tuples.

    Raises :class:`WireDecodeError` for an unknown type, missing or extra fields,
    or a non-finite float.
    """
    t = type(data)
    if t is dict:  # a reading or a command, or a plain map: the usual value, first
        name = data.get("$t")
        if name is None and "$t" not in data:
            return {str(k): decode_value(v) for k, v in data.items()}
        cls = _TYPES.get(name) if type(name) is str else None
        if cls is None:
            raise WireDecodeError(f"unknown wire type {name!r}")
        fields = _FIELDS[cls]
        if len(data) != len(fields) + 1 or not all(f in data for f in fields):
            given = sorted(data.keys() - {"$t"})
            raise WireDecodeError(f"{name}: fields {given} do not match {sorted(fields)}")
        kw = {}
        for f in fields:
            v = data[f]
            # A finite float (most fields) needs no call; inf - inf is nan for both
            # infinities, and nan - nan is nan: v - v == 0.0 only for finite v.
            kw[f] = v if type(v) is float and v - v == 0.0 else decode_value(v)
        try:
            return cls(**kw)
        except (TypeError, ValueError) as e:
            raise WireDecodeError(f"{name}: {e}") from None
    if t is float or t is int or t is str or t is bool or data is None:
        if t is float and not math.isfinite(data):
            raise WireDecodeError(f"non-finite number {data!r}")
        return data
    if t is list or t is tuple:
        if _all_floats(data):
            if not all(map(math.isfinite, data)):
                bad = next(v for v in data if not math.isfinite(v))
                raise WireDecodeError(f"non-finite number {bad!r}")
            return tuple(data)
        return tuple(decode_value(v) for v in data)
    # Not what msgpack makes (a subclass, a value built in process): the general path.
    if isinstance(data, bool | int | str):
        return data
    if isinstance(data, float):
        if not math.isfinite(data):
            raise WireDecodeError(f"non-finite number {data!r}")
        return data
    if isinstance(data, list | tuple):
        return tuple(decode_value(v) for v in data)
    if isinstance(data, dict):
        return decode_value(dict(data))
    raise WireDecodeError(f"cannot decode a {type(data).__name__}")
