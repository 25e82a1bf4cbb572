"""The floors of the house: a module imports only from its own floor or below, and no package
cycle, lazy imports inside functions included (they are read from the source with ``ast``)."""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "facesynth"

# The README's architecture section lists the same floors; a new top-level module or package
# must be placed here (the test below fails on one it does not know).
FLOORS: dict[str, int] = {
    "errors": 1,
    "oserrors": 1,
    "rotation": 1,
    "typing": 1,
    "checks": 1,
    "_threads": 1,
    "camera": 2,
    "geometry": 2,
    "fileio": 2,
    "paths": 2,
    "meshio": 2,
    "_numba": 2,
    "annotations": 3,
    "camera_file": 3,
    "images": 3,
    "template": 3,
    "lens": 3,
    "pose": 4,
    "landmarks": 4,
    "render": 4,
    "masks": 4,
    "fit": 5,
    "texture": 5,
    "expression": 6,
    "animation": 6,
    "rig": 6,
    "export": 7,
    "project": 7,
    "studio": 8,
    "batch": 8,
    "cli": 8,
    "__main__": 9,
    "__init__": 9,  # facesynth's own __init__: the public re-exports
    # Synthetic scenes with ground truth for tests and benchmarks: a leaf above everything.
    # Only the command line's `synth` / `demo` commands (cli.synthetic) import it.
    "synth": 10,
}
SYNTH_IMPORTERS = {"facesynth.cli.synthetic"}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__" and len(parts) > 1:
        parts = parts[:-1]
    return ".".join(parts)


def _unit(module: str) -> str:
    """The floor unit of a module: its top-level module or subpackage under facesynth."""
    parts = module.split(".")
    return "__init__" if len(parts) == 1 else parts[1]


def _imports() -> dict[str, set[str]]:
    out: dict[str, set[str]] = defaultdict(set)
    for path in PACKAGE.rglob("*.py"):
        if "node_modules" in path.parts:
            continue
        module = _module_name(path)
        is_package = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                out[module].update(a.name for a in node.names if a.name.split(".")[0] == "facesynth")
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = module.split(".")
                    base = base[: len(base) - node.level + (1 if is_package else 0)]
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                if target.split(".")[0] == "facesynth":
                    out[module].add(target)
    return out


IMPORTS = _imports()


def test_every_unit_has_a_floor() -> None:
    units = {_unit(m) for m in IMPORTS} | {_unit(t) for ts in IMPORTS.values() for t in ts}
    assert units <= set(FLOORS), f"place these in FLOORS (and the README): {sorted(units - set(FLOORS))}"


@pytest.mark.parametrize("module", sorted(IMPORTS))
def test_imports_only_from_its_floor_or_below(module: str) -> None:
    floor = FLOORS[_unit(module)]
    upward = []
    for target in sorted(IMPORTS[module]):
        unit = _unit(target)
        if unit == "synth" and _unit(module) != "synth":
            if module not in SYNTH_IMPORTERS:
                upward.append(f"{target} (synth/ is a leaf for tests and benchmarks)")
            continue
        if FLOORS[unit] > floor:
            upward.append(f"{target} (floor {FLOORS[unit]} > {floor})")
    assert not upward, f"{module} imports from above: {upward}"


def test_no_package_cycle() -> None:
    graph: dict[str, set[str]] = defaultdict(set)
    for module, targets in IMPORTS.items():
        for target in targets:
            a, b = _unit(module), _unit(target)
            if a != b and "__init__" not in (a, b):
                graph[a].add(b)
    # Depth-first search for a back edge; report the cycle found.
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return [*stack[stack.index(nxt) :], nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            cycle = visit(node)
            assert cycle is None, f"package cycle: {' -> '.join(cycle)}"


def test_the_checker_sees_lazy_imports() -> None:
    # The architecture check must see imports inside functions too (they once hid a cycle).
    lazy = [
        m
        for m, ts in IMPORTS.items()
        if any(t.startswith("facesynth.template") for t in ts) and m.startswith("facesynth.cli")
    ]
    assert lazy, "the import scan found no facesynth.template import in the command line"
