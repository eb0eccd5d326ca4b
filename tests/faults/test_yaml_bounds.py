"""Generated YAML against the bounded loader (distarch.yamlfile): structure, anchors and
aliases, nesting and sizes.

A document is generated as a tree (with anchors and aliases to earlier anchors), its
expanded size and depth are computed from the tree independently of the loader, and
the loader must refuse it exactly when a bound is crossed, and otherwise give the
tree's value. Anything else it raises is a bug. A few generated documents also go
through ``distarch check`` as processes under the memory cap.
"""

from __future__ import annotations

import contextlib
import math
import random
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from distarch.errors import ConfigError
from distarch.runtime.deployment import DeploymentError, parse_deployment
from distarch.yamlfile import (
    MAX_ALIAS_NODES,
    MAX_DEPTH,
    MAX_NODES,
    FileConfigError,
    parse_yaml,
)
from sim.config import (
    MAX_LASER_TESTS,
    WorldConfigError,
    laser_tests,
    parse_world_config,
)
from sim.world import World

from .test_bad_files import ROOT, run_capped

# -- a document as a tree ---------------------------------------------------------------


@dataclass
class Node:
    kind: str  # "scalar", "seq", "map", "alias"
    value: Any = None  # scalar text, list of Node, list of (key, Node), or the target
    anchor: str | None = None
    size: int = 1  # expanded: as if every alias were a copy (keys count, as nodes)
    depth: int = 1


@dataclass
class Doc:
    root: Node
    nodes: int = 0  # composed nodes (aliases not counted)
    charged: int = 0  # what the aliases add, expanded
    anchors: list[Node] = field(default_factory=list)


def generate(rng: random.Random, budget: int, depth: int, alias_rate: float) -> Doc:
    """A random tree of about ``budget`` nodes, at most ``depth`` deep."""
    doc = Doc(Node("scalar"))
    left = [budget]

    def node(d: int) -> Node:
        left[0] -= 1
        if doc.anchors and rng.random() < alias_rate:
            # Half the time the largest so far: aliases of aliases grow as laughs do.
            if rng.random() < 0.5:
                target = max(doc.anchors, key=lambda a: a.size)
            else:
                target = rng.choice(doc.anchors)
            doc.charged += target.size
            return Node("alias", target, size=target.size, depth=target.depth)
        doc.nodes += 1
        kind = "scalar" if d >= depth or left[0] <= 0 else rng.choice(["scalar", "seq", "map"])
        if kind == "scalar":
            n = Node("scalar", rng.choice(["x", "1", "2.5", "true", "null", "'a b'", "-3"]))
        elif kind == "seq":
            items = [node(d + 1) for _ in range(rng.randrange(0, 5))]
            n = Node("seq", items, size=1 + sum(i.size for i in items))
            n.depth = 1 + max((i.depth for i in items), default=0)
        else:
            pairs = []
            for k in range(rng.randrange(0, 5)):
                doc.nodes += 1  # the key's scalar node
                pairs.append((f"k{k}", node(d + 1)))
            n = Node("map", pairs, size=1 + sum(1 + v.size for _, v in pairs))
            n.depth = 1 + max((max(1, v.depth) for _, v in pairs), default=0)
        if rng.random() < 0.3:
            n.anchor = f"a{len(doc.anchors)}"
            doc.anchors.append(n)  # complete now: later nodes may refer to it
        return n

    doc.root = node(1)
    return doc


def render(n: Node) -> str:
    head = f"&{n.anchor} " if n.anchor else ""
    if n.kind == "alias":
        return f"*{n.value.anchor}"
    if n.kind == "scalar":
        return head + n.value
    if n.kind == "seq":
        return head + "[" + ", ".join(render(i) for i in n.value) + "]"
    return head + "{" + ", ".join(f"{k}: {render(v)}" for k, v in n.value) + "}"


def value(n: Node) -> Any:
    if n.kind == "alias":
        return value(n.value)
    if n.kind == "scalar":
        return yaml.safe_load(n.value)
    if n.kind == "seq":
        return [value(i) for i in n.value]
    return {k: value(v) for k, v in n.value}


def over_bounds(doc: Doc) -> bool:
    r = doc.root
    return r.depth > MAX_DEPTH or doc.nodes > MAX_NODES or doc.charged > MAX_ALIAS_NODES


# -- the properties -----------------------------------------------------------------------


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**32),
    budget=st.integers(1, 400),
    depth=st.integers(1, 80),
    alias_rate=st.sampled_from([0.0, 0.05, 0.2, 0.5, 0.8]),
)
def test_a_generated_document_is_refused_exactly_when_over_a_bound(
    seed: int, budget: int, depth: int, alias_rate: float
) -> None:
    doc = generate(random.Random(seed), budget, depth, alias_rate)
    text = render(doc.root)
    # CPU seconds, not wall: the bound is on the parser's work, and a loaded machine
    # (the suite shares 2 cores) once stalled this process 7.5 s of wall time.
    t0 = time.process_time()
    try:
        got = parse_yaml(text, "gen.yaml")
    except FileConfigError as e:
        assert over_bounds(doc), str(e)
        assert len(str(e).splitlines()) == 1
        assert str(e).startswith("gen.yaml:")
    else:
        assert not over_bounds(doc)
        assert got == value(doc.root)
    assert time.process_time() - t0 < 5.0


@settings(max_examples=60, deadline=None)
@given(levels=st.integers(1, 12), fanout=st.integers(1, 12))
def test_billion_laughs_are_refused_by_what_they_expand_to(levels: int, fanout: int) -> None:
    lines = [f"l0: &l0 [{', '.join(['x'] * fanout)}]"]
    for i in range(1, levels + 1):
        lines.append(f"l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * fanout)}]")
    size = [1 + fanout]  # expanded size of l0, l1, ...
    for _ in range(levels):
        size.append(1 + fanout * size[-1])
    charged = sum(fanout * size[i - 1] for i in range(1, levels + 1))
    try:
        got = parse_yaml("\n".join(lines), "lol.yaml")
    except FileConfigError as e:
        assert charged > MAX_ALIAS_NODES or levels + 2 > MAX_DEPTH, str(e)
        assert "aliases expand to more than 10000 nodes" in str(e)
    else:
        assert charged <= MAX_ALIAS_NODES
        assert len(got) == levels + 1


@pytest.mark.parametrize("n", [0, 1000, MAX_NODES - 3, MAX_NODES - 2])
def test_at_most_so_many_values(n: int) -> None:
    text = "a: [" + ", ".join(["1"] * n) + "]"
    nodes = n + 3  # the mapping, its key, the list
    try:
        got = parse_yaml(text, "big.yaml")
    except FileConfigError as e:
        assert nodes > MAX_NODES and "more than 50000 values" in str(e)
    else:
        assert nodes <= MAX_NODES and len(got["a"]) == n


YAMLISH = st.text(
    alphabet=st.sampled_from([*list("[]{}:,-?&*!|>'\"%@`#\n\t ab1.=<"), "\x00", "\x85", "é"]),
    max_size=300,
)


@settings(max_examples=400, deadline=None)
@given(text=YAMLISH)
def test_yaml_ish_text_gives_data_or_one_file_error(text: str) -> None:
    try:
        parse_yaml(text, "t.yaml")
    except FileConfigError as e:
        assert str(e).startswith("t.yaml")
        assert all(line.startswith("t.yaml") for line in str(e).splitlines())
    with contextlib.suppress(DeploymentError):
        parse_deployment(text, "t.yaml")
    with contextlib.suppress(WorldConfigError):
        parse_world_config(text, "t.yaml")


# -- worlds within their ranges take bounded time per step --------------------------------

NUMBER = (
    st.floats(allow_nan=True, allow_infinity=True)
    | st.floats(-1e4, 1e4)
    | st.sampled_from([0, 1e-9, 1e-4, 0.05, 1, 1e9, -1])
)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    dt=NUMBER,
    substeps=st.integers(-5, 10**6),
    rays=st.integers(-5, 10**8) | st.integers(2, 4096),
    fov=NUMBER,
    range_max=NUMBER,
    width=NUMBER | st.floats(1, 100),
    walls=st.integers(0, 20) | st.sampled_from([120, 501]),
    radius=NUMBER,
)
def test_a_world_in_range_steps_in_bounded_time(
    dt: float,
    substeps: int,
    rays: int,
    fov: float,
    range_max: float,
    width: float,
    walls: int,
    radius: float,
) -> None:
    world = {
        "arena": {"width": width, "height": 8.0},
        "walls": [
            {"from": [0.5, 0.5 + 0.01 * i], "to": [0.6, 0.5 + 0.01 * i]} for i in range(walls)
        ],
        "robot": {"x": 5.0, "y": 7.0, "radius": radius},
        "sensors": {"laser": {"rays": rays, "fov_deg": fov, "range_max": range_max}},
        "physics": {"dt": dt, "substeps": substeps},
    }
    text = yaml.dump(world, Dumper=yaml.CSafeDumper)
    try:
        cfg = parse_world_config(text, "w.yaml")
    except WorldConfigError as e:
        assert all(line.startswith("w.yaml") for line in str(e).splitlines())
        return
    assert laser_tests(cfg) <= MAX_LASER_TESTS
    assert 1e-4 <= cfg.physics.dt <= 1 and cfg.physics.substeps <= 100
    assert all(math.isfinite(v) for v in (cfg.arena.width, cfg.robot.radius))
    w = World(cfg)
    t0 = time.process_time()  # the world's work (CPU seconds), not the machine's load
    w.step()
    w.snapshot()
    assert time.process_time() - t0 < 2.0


# -- a few generated documents as processes under the cap ---------------------------------


def _refused_docs() -> list[tuple[int, Doc]]:
    out = []
    seed = 0
    while len(out) < 2:
        doc = generate(random.Random(seed), 3000, 90, 0.3)
        if over_bounds(doc):
            out.append((seed, doc))
        seed += 1
    return out


@pytest.mark.parametrize("seed", [s for s, _ in _refused_docs()])
def test_generated_bad_files_under_the_cap(seed: int, tmp_path: Path) -> None:
    doc = dict(_refused_docs())[seed]
    path = tmp_path / "gen.yaml"
    path.write_text("name: gen\nhosts: " + render(doc.root) + "\n")
    got = run_capped(["check", str(path)], ROOT)
    assert got.code == 2 and got.stdout == "" and not got.timed_out
    lines = got.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"distarch check: {path}:"), lines
    assert "Traceback" not in got.stderr


def test_config_error_is_what_the_loader_raises() -> None:
    assert issubclass(FileConfigError, ConfigError)
