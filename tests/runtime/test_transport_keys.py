"""Key builders, parsing, and the key-expression matcher checked against Zenoh itself."""

from __future__ import annotations

import pytest
import zenoh
from hypothesis import given, settings
from hypothesis import strategies as st

from distarch.runtime import keys


def test_layout_of_concrete_keys() -> None:
    assert keys.key("d", "tick", "sim") == "distarch/d/tick/sim"
    assert keys.key("d", keys.Kind.REQUESTS, "nav") == "distarch/d/requests/nav"
    assert keys.host_token("d", "h1") == "distarch/d/host/h1"
    with pytest.raises(keys.InvalidNameError, match="unknown message kind"):
        keys.key("d", "gossip", "h1")


def test_wildcards_match_their_concrete_keys_and_nothing_else() -> None:
    for kind in keys.Kind:
        wild, concrete = keys.of_kind("d", kind), keys.key("d", kind, "h")
        assert keys.intersects(wild, concrete)
        assert zenoh.KeyExpr(wild).intersects(concrete)
        assert keys.intersects(keys.deployment("d"), concrete)
        others = [k for k in keys.Kind if k is not kind]
        for other in others:
            assert not keys.intersects(wild, keys.key("d", other, "h"))
    assert not keys.intersects(keys.deployment("d"), keys.key("e", "tick", "h"))


@pytest.mark.parametrize("bad", ["", "a/b", "*", "**", "a b", "é", "@x", "x$", "a#", "x" * 129])
def test_invalid_names_are_rejected(bad: str) -> None:
    with pytest.raises(keys.InvalidNameError):
        keys.key("d", "tick", bad)
    with pytest.raises(keys.InvalidNameError):
        keys.key(bad, "tick", "h")


def test_parse_round_trips() -> None:
    assert keys.parse(keys.key("d", "requests", "b")) == keys.ParsedKey(
        "d", keys.Kind.REQUESTS, "b"
    )
    assert keys.parse(keys.host_token("d", "h.1")).host == "h.1"
    for bad in [
        "x/d/tick/h",
        "distarch/d",
        "distarch/d/nope/h",
        "distarch/d/tick",
        "distarch/*/tick/h",
        "distarch/d/tick/h/x",
    ]:
        with pytest.raises(keys.InvalidKeyExprError):
            keys.parse(bad)


@pytest.mark.parametrize("bad", ["", "a//b", "/a", "a/", "a*", "a/**/**", "a/**/*", "a/$*", "a?"])
def test_non_canonical_keyexprs_are_rejected(bad: str) -> None:
    with pytest.raises(keys.InvalidKeyExprError):
        keys.validate_keyexpr(bad)


# Chunks drawn from a tiny alphabet so that random pairs often intersect; '@x' is a
# verbatim chunk (wildcards never match it in Zenoh 1.x).
_chunk = st.sampled_from(["a", "b", "ab", "a.b", "a-b", "@v", "*", "**"])
_keyexpr = st.lists(_chunk, min_size=1, max_size=5).map("/".join)


def _zenoh_canonical(ke: str) -> bool:
    try:
        zenoh.KeyExpr(ke)
    except zenoh.ZError:
        return False
    return True


@settings(max_examples=400, deadline=None)
@given(_keyexpr)
def test_validation_agrees_with_zenoh(ke: str) -> None:
    try:
        keys.validate_keyexpr(ke)
        ours = True
    except keys.InvalidKeyExprError:
        ours = False
    assert ours == _zenoh_canonical(ke), ke


@settings(max_examples=1500, deadline=None)
@given(_keyexpr, _keyexpr)
def test_intersects_agrees_with_zenoh(a: str, b: str) -> None:
    if not (_zenoh_canonical(a) and _zenoh_canonical(b)):
        return
    expected = zenoh.KeyExpr(a).intersects(zenoh.KeyExpr(b))
    assert keys.intersects(a, b) == expected, (a, b)
    assert keys.intersects(b, a) == expected, (b, a)


@pytest.mark.parametrize(
    ("a", "b", "expected"),
    [
        ("a/*", "a/b", True),
        ("a/*", "a/b/c", False),
        ("a/**", "a", True),
        ("a/**/c", "a/c", True),
        ("a/**/c", "a/b/x/c", True),
        ("*/**", "a", True),
        ("*", "a/b", False),
        ("**", "@v", False),
        ("*", "@v", False),
        ("**/@v", "@v", True),
        ("a/**", "a/@v/b", False),
    ],
)
def test_intersects_examples(a: str, b: str, expected: bool) -> None:
    assert keys.intersects(a, b) is expected
    assert zenoh.KeyExpr(a).intersects(zenoh.KeyExpr(b)) is expected
