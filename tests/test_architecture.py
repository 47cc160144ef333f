"""The house's import direction (docs/architecture.md): which room may import which.

Imports are read from the source (``ast``), counting those inside functions, so a lazy import
cannot hide an arrow that runs the wrong way.  A room is a first-level package of ``hevval``.
"""

import ast
from collections import defaultdict
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "hevval"

#: room -> the rooms it may import (besides itself); docs/architecture.md draws the same table
ALLOWED = {
    "core": set(),
    "ingest": {"core"},
    "metrics": {"core"},
    "models": {"core"},
    "sim": {"core", "models"},
    "ems": {"core", "models", "sim"},
    "validation": {"core", "ingest", "metrics", "models"},
    "report": {"core", "ingest", "metrics", "validation"},
    "identify": {"core", "ingest", "metrics", "models", "validation", "report"},
    "emulate": {"core", "ingest", "models", "sim"},
    "bench": {"core", "ingest", "sim"},
    "campaign": {"core", "ingest", "metrics", "models", "sim", "validation", "report", "identify"},
    "scaffold": {"core", "ingest", "validation"},
    "cli": {"core", "ingest", "metrics", "models", "sim", "ems", "validation", "report", "identify", "emulate",
            "bench", "campaign", "scaffold"},
}


def _modules() -> dict[str, Path]:
    mods = {}
    for f in PKG.rglob("*.py"):
        parts = f.relative_to(PKG.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        mods[name] = f
    return mods


def _imports(mods: dict[str, Path]) -> dict[str, set[str]]:
    edges = defaultdict(set)
    for m, f in mods.items():
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                targets = [f"{node.module}.{a.name}" for a in node.names] + [node.module]
            elif isinstance(node, ast.ImportFrom):
                raise AssertionError(f"{f}: relative import (hevval uses absolute imports only)")
            for t in targets:
                if not t.startswith("hevval"):
                    continue
                while t not in mods and "." in t:
                    t = t.rsplit(".", 1)[0]
                if t in mods and t != m and t != "hevval":
                    edges[m].add(t)
    return edges


def _room(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 2 or (PKG / parts[-1]).is_dir() else "(top)"


def test_every_room_is_known():
    rooms = {p.name for p in PKG.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    assert rooms <= set(ALLOWED), f"a new room needs its line in ALLOWED and docs/architecture.md: {rooms - set(ALLOWED)}"


def test_imports_run_one_way():
    wrong = []
    for m, targets in _imports(_modules()).items():
        a = _room(m)
        for t in targets:
            b = _room(t)
            if a in ALLOWED and b != a and b not in ALLOWED[a]:
                wrong.append(f"{m} -> {t}")
    assert not wrong, "imports against the direction of docs/architecture.md:\n" + "\n".join(sorted(wrong))


def test_the_top_level_holds_only_the_package_entry():
    top = sorted(p.name for p in PKG.glob("*.py"))
    assert top == ["__init__.py", "__main__.py"], top


def test_the_allowed_graph_has_no_cycle():
    seen, done = set(), set()

    def visit(r, path):
        assert r not in path, f"ALLOWED has a cycle: {' -> '.join(path + [r])}"
        if r in done:
            return
        for s in ALLOWED[r]:
            visit(s, path + [r])
        done.add(r)

    for r in ALLOWED:
        visit(r, [])


#: module import cycles still to untangle (issue 22); the test fails on any other, and on one of
#: these once it is gone (so the list only shrinks)
KNOWN_CYCLES = [
    ["hevval.core.errors", "hevval.core.limits", "hevval.core.schema"],
    ["hevval.emulate.sensors", "hevval.emulate.truth"],
    ["hevval.ingest.candecode", "hevval.ingest.isotp"],
]


def _cycles(edges):
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def sc(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                sc(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in list(edges):
        if v not in index:
            sc(v)
    return sorted(out)


def test_no_new_import_cycle():
    found = _cycles(_imports(_modules()))
    assert found == sorted(KNOWN_CYCLES), f"module import cycles (imports inside functions count): {found}"


@pytest.mark.parametrize("room,target", [("core", "hevval.validation.pipeline"), ("models", "hevval.sim.loop")])
def test_a_wrong_arrow_is_caught(tmp_path, room, target, monkeypatch):
    """The checker itself: a module of ``room`` importing ``target`` is reported."""
    mods = _modules()
    fake = tmp_path / "fake.py"
    fake.write_text(f"def f():\n    import {target}\n")
    mods[f"hevval.{room}.fake"] = fake
    edges = _imports(mods)
    assert target in edges[f"hevval.{room}.fake"]
    assert _room(target) not in ALLOWED[room]
