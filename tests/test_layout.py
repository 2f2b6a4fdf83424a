"""The package's layout is its architecture: pipeline stages that import only from earlier stages.

The import graph is read from the source (every ``import`` and ``from ... import``, also those inside
functions), so a lazy import counts as much as a module-level one.
"""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

import pytest

import cpsdesign

SRC = Path(cpsdesign.__file__).resolve().parent

#: The pipeline's stages, earliest first; a module may import from its own stage and earlier ones.
STAGES = ("errors", "threads", "progress", "lti", "plantfile", "detectors", "synthesis", "bundle", "simulation",
          "verification", "report", "sweep", "cli")


def _modules() -> dict[str, Path]:
    out = {}
    for path in SRC.rglob("*.py"):
        parts = list(path.relative_to(SRC).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    """Modules of cpsdesign (dotted, relative to the package; "" for the package) that ``name`` imports."""
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    if not name:
        package = []
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            elif node.module and (node.module == "cpsdesign" or node.module.startswith("cpsdesign.")):
                target = node.module[len("cpsdesign."):] if node.module != "cpsdesign" else ""
            else:
                continue
            for alias in node.names:
                sub = f"{target}.{alias.name}" if target else alias.name
                found.add(sub if sub in MODULES else target)
        elif isinstance(node, ast.Import):
            found.update(a.name[len("cpsdesign."):] for a in node.names if a.name.startswith("cpsdesign."))
    return found - {name}


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def _stage(name: str) -> int:
    return STAGES.index(name.split(".")[0])


def test_every_top_level_entry_is_a_stage():
    top = {name.split(".")[0] for name in MODULES if name}
    assert top == set(STAGES)


@pytest.mark.parametrize("name", sorted(n for n in MODULES if n))
def test_imports_point_to_earlier_stages(name):
    later = {t for t in GRAPH[name] if t and _stage(t) > _stage(name)}
    assert not later, f"{name} (stage {name.split('.')[0]}) imports later stages: {sorted(later)}"


def test_no_import_cycles():
    # Depth-first search for a back edge; the package's facade ("") is lazy and not part of any cycle.
    state: dict[str, int] = {}
    cycles = []

    def visit(node: str, stack: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(GRAPH.get(node, ())):
            if not nxt:
                continue
            if state.get(nxt) == 1:
                cycles.append(stack[stack.index(nxt):] + [nxt])
            elif nxt not in state:
                visit(nxt, stack + [nxt])
        state[node] = 2

    for name in sorted(MODULES):
        if name and name not in state:
            visit(name, [name])
    assert not cycles, cycles


@pytest.mark.parametrize("name", sorted(MODULES))
def test_module_and_function_sizes(name):
    text = MODULES[name].read_text()
    assert len(text.splitlines()) <= 600, f"{name}: {len(text.splitlines())} lines"
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            # The code's length: the signature and body without the docstring (whose Examples may be long).
            doc = node.body[0] if ast.get_docstring(node) is not None else None
            lines = node.end_lineno - node.lineno + 1 - (doc.end_lineno - doc.lineno + 1 if doc else 0)
            assert lines <= 80, f"{name}.{node.name}: {lines} lines of code"


@pytest.mark.parametrize("name", sorted(n for n in MODULES if n.count(".") == 0 and n))
def test_every_stage_says_its_job_in_one_sentence(name):
    doc = ast.get_docstring(ast.parse(MODULES[name].read_text())) or ""
    first = " ".join(doc.split("\n\n")[0].split())
    assert first.endswith(".") and ". " not in first[:-1], f"{name}: the docstring opens with one sentence"


@pytest.mark.parametrize("name", ["design", "verify", "verify_bundle", "simulate", "load_plant", "read_bundle",
                                  "write_bundle", "diff_designs", "plant_from_statespace", "evaluate_on_member"])
def test_the_api_is_plain_functions(name):
    obj = getattr(cpsdesign, name)
    assert inspect.isfunction(obj)
    assert obj.__doc__ and obj.__module__.startswith("cpsdesign.")
    assert name in cpsdesign.__all__
