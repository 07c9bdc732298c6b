"""The import layers of the package: every module imports only its own layer or lower ones, no cycles.

Every ``import`` of every module under ``src/boresight`` is read with :mod:`ast` (function-level
imports included) and mapped to its subpackage. The order, lowest first (``docs/architecture.md``)::

    constants, errors, _checks, _lexing, _atomic, _toml  <-  attitude  <-  smoothing  <-  sky, frames
    <-  instruments  <-  simulation, calibration  <-  io, plots  <-  jobs  <-  studies  <-  cli

Subpackages that share a layer may import one another, but the graph of imports between different
subpackages has no cycle.
"""

import ast
import pathlib

import pytest

import boresight

PACKAGE = pathlib.Path(boresight.__file__).parent

LAYERS = (
    ("boresight", "constants", "errors", "_checks", "_lexing", "_atomic", "_toml"),
    ("attitude",),
    ("smoothing",),
    ("sky", "frames"),
    ("instruments",),
    ("simulation", "calibration"),
    ("io", "plots"),
    ("jobs",),
    ("studies",),
    ("cli", "__main__"),
)
LAYER_OF = {unit: k for k, units in enumerate(LAYERS) for unit in units}


def _module_name(path):
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts), path.name == "__init__.py"


def _unit(module):
    """The subpackage (or bottom module) ``boresight.X...`` belongs to; None outside the package."""
    parts = module.split(".")
    if parts[0] != "boresight":
        return None
    return parts[1] if len(parts) > 1 else "boresight"


def _imports(path):
    """``(line, imported module)`` of every import statement of ``path``, relative ones resolved."""
    name, is_pkg = _module_name(path)
    here = name.split(".") if is_pkg else name.split(".")[:-1]
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                base = node.module
            else:
                stem = here[: len(here) - (node.level - 1)]
                base = ".".join(stem + ([node.module] if node.module else []))
            for alias in node.names:  # ``from . import x``: x may be a module of that package
                sub = PACKAGE.parent.joinpath(*f"{base}.{alias.name}".split("."))
                is_module = sub.is_dir() or sub.with_suffix(".py").is_file()
                out.append((node.lineno, f"{base}.{alias.name}" if is_module else base))
    return out


def _edges():
    edges = []
    for path in sorted(PACKAGE.rglob("*.py")):
        name, _ = _module_name(path)
        src = _unit(name)
        for line, module in _imports(path):
            dst = _unit(module)
            if dst is not None and dst != src:
                edges.append((src, dst, f"{path.relative_to(PACKAGE.parent)}:{line} imports {module}"))
    return edges


def test_every_unit_has_a_layer():
    units = {_unit(_module_name(p)[0]) for p in PACKAGE.rglob("*.py")}
    assert units <= set(LAYER_OF), f"subpackages without a layer: {sorted(units - set(LAYER_OF))}"


def test_no_module_imports_a_higher_layer():
    edges = _edges()
    unknown = sorted({dst for _, dst, _ in edges} - set(LAYER_OF))
    assert not unknown, f"imports of units without a layer: {unknown}"
    bad = [where for src, dst, where in edges if LAYER_OF[dst] > LAYER_OF[src]]
    assert not bad, "imports of a higher layer:\n" + "\n".join(bad)


def test_no_import_cycle_between_subpackages():
    graph = {}
    for src, dst, _ in _edges():
        graph.setdefault(src, set()).add(dst)
    state = {}

    def visit(node, stack):
        state[node] = "open"
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == "open":
                pytest.fail("import cycle between subpackages: " + " -> ".join([*stack, node, nxt]))
            if nxt not in state:
                visit(nxt, [*stack, node])
        state[node] = "done"

    for node in sorted(graph):
        if node not in state:
            visit(node, [])


def test_the_reader_sees_function_level_imports():
    """The parser finds the imports inside functions, not only those at the top of a module."""
    path = PACKAGE / "cli" / "study.py"
    assert any(module == "boresight.studies.runner" for _, module in _imports(path))
