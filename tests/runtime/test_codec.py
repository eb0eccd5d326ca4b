"""The wire codec of readings and commands: what decodes, and what is refused."""

from __future__ import annotations

import math
from dataclasses import dataclass

import pytest

from distarch.runtime.codec import WireDecodeError, decode_value, encode_value, register


@dataclass(frozen=True)
class _Probe:
    x: float
    n: int
    tag: str
    inner: tuple[float, ...]


register(_Probe, "tests.codec.Probe")


def test_a_registered_value_round_trips() -> None:
    v = _Probe(1.5, 3, "a", (0.0, -2.5))
    assert decode_value(encode_value(v)) == v
    # Lists come back as tuples, plain maps as maps, nested values decoded too.
    assert decode_value({"a": [1, 2.5, None], "b": [encode_value(v)]}) == {
        "a": (1, 2.5, None),
        "b": (v,),
    }


@pytest.mark.parametrize("bad", [math.inf, -math.inf, math.nan])
def test_a_non_finite_number_is_refused_wherever_it_is(bad: float) -> None:
    with pytest.raises(WireDecodeError, match="non-finite"):
        decode_value({"$t": "tests.codec.Probe", "x": bad, "n": 1, "tag": "a", "inner": []})
    with pytest.raises(WireDecodeError, match="non-finite"):
        decode_value({"$t": "tests.codec.Probe", "x": 0.0, "n": 1, "tag": "a", "inner": [bad]})
    with pytest.raises(WireDecodeError, match="non-finite"):
        decode_value([1.0, bad])
    with pytest.raises(WireDecodeError, match="non-finite"):
        decode_value({"plain": bad})


@pytest.mark.parametrize(
    "wire",
    [
        {"$t": "tests.codec.Probe", "x": 0.0, "n": 1, "tag": "a"},  # a field missing
        {"$t": "tests.codec.Probe", "x": 0.0, "n": 1, "tag": "a", "inner": [], "y": 1},
        {"$t": "tests.codec.Probe", "x": 0.0, "n": 1, "tag": "a", "nner": []},  # misspelt
    ],
)
def test_fields_that_do_not_match_are_refused(wire: dict[str, object]) -> None:
    with pytest.raises(WireDecodeError, match="do not match"):
        decode_value(wire)


@pytest.mark.parametrize("name", ["os.system", None, 3, "tests.codec.probe"])
def test_only_registered_names_decode(name: object) -> None:
    with pytest.raises(WireDecodeError, match="unknown wire type"):
        decode_value({"$t": name, "x": 0.0})


def test_what_msgpack_cannot_make_is_refused() -> None:
    with pytest.raises(WireDecodeError, match="cannot decode"):
        decode_value(object())
