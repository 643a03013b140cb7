"""Imports run one way, down: no cycle between subpackages, none between modules, and the
top-level packages import as the architecture says, beyond listed allowances that may only shrink.

The graph is read from the source (`ast`), not by importing it: every import a module makes
when it runs, at its top or inside a function, except those under `if TYPE_CHECKING:` (they
never run); in a module that calls `importlib.import_module`, every dotted string naming a
project module counts as an import of it (the command line registers its subcommands so). An
edge goes to the module imported (`from service.params import table` → the module
`service.params.table`; `from service.params.table import Effect` → the same module). A cycle is
a strongly connected component of more than one node. The cycles of today are listed in
`MODULE_CYCLES` and `SUBPACKAGE_CYCLES`, the imports against the layering in `UPWARD_IMPORTS`:
the test fails when a cycle appears that is not inside one of them, one of them takes in
another member, or a new upward import appears. Remove an entry (or a member of one) when it is
gone.
"""

from __future__ import annotations

import ast
import functools
from collections.abc import Iterable, Mapping
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
PACKAGES = ("allocator", "mavlink_bridge", "service", "simulator", "demo")

# Cycles between modules: none today, so none is allowed.
MODULE_CYCLES: tuple[frozenset[str], ...] = ()
# Cycles between subpackages (a folder one level down: service.daemon, service.params, ...; a
# package's own top-level modules count as the package, e.g. simulator.config as `simulator`),
# each with the imports that close it. None today, so none is allowed.
SUBPACKAGE_CYCLES: tuple[frozenset[str], ...] = ()


# Who may import whom among the top-level packages (docs/interfaces.md, the architecture's
# table); `demo` runs the simulator and the daemon together.
MAY_IMPORT: Mapping[str, frozenset[str]] = {
    "allocator": frozenset(),
    "mavlink_bridge": frozenset(),
    "service": frozenset({"allocator", "mavlink_bridge"}),
    "simulator": frozenset({"allocator", "mavlink_bridge"}),
    "demo": frozenset({"allocator", "mavlink_bridge", "service", "simulator"}),
}
# The imports against that table today: the command line, inside service, reaches up to the
# simulator and the demo (`rovalloc sim`, `rovalloc demo` registered by module name, and
# `rovalloc check-config` reading simulation files). May only shrink.
UPWARD_IMPORTS: frozenset[tuple[str, str]] = frozenset({
    ("service.cli.check", "simulator.config"),
    ("service.cli.check", "simulator.base.errors"),
    ("service.cli.main", "demo.run"),
    ("service.cli.main", "simulator.cli"),
})


def _modules() -> dict[str, Path]:
    found: dict[str, Path] = {}
    for package in PACKAGES:
        for path in sorted((REPO / package).rglob("*.py")):
            parts = list(path.relative_to(REPO).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join(parts)] = path
    return found


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _imported(tree: ast.AST, module: str, is_package: bool, modules: Iterable[str]
              ) -> set[str]:
    """The project modules a module imports when it runs (relative imports resolved)."""
    known = set(modules)
    found: set[str] = set()
    by_name = any(isinstance(n, ast.Attribute | ast.Name) and
                  getattr(n, "attr", getattr(n, "id", "")) == "import_module"
                  for n in ast.walk(tree))
    stack: list[ast.AST] = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            stack.extend(node.orelse)
            continue
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names if alias.name in known)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = module.split(".")
                anchor = parts[: len(parts) - node.level + (1 if is_package else 0)]
                base = ".".join([*anchor, base] if base else anchor)
            for alias in node.names:
                # `from a.b import c`: the module a.b.c when there is one, else a.b
                target = f"{base}.{alias.name}"
                found.add(target if target in known else base)
        elif (isinstance(node, ast.Constant) and isinstance(node.value, str)
              and "." in node.value and by_name):
            found.add(node.value)  # a module imported by its name (importlib.import_module)
        stack.extend(ast.iter_child_nodes(node))
    return {m for m in found if m in known and m != module}


@functools.cache
def import_graph() -> dict[str, frozenset[str]]:
    """Module → the project modules it imports (read once per run)."""
    modules = _modules()
    return {name: frozenset(_imported(ast.parse(path.read_text(encoding="utf-8")), name,
                                      path.name == "__init__.py", modules))
            for name, path in modules.items()}


def cycles(graph: Mapping[str, Iterable[str]]) -> list[frozenset[str]]:
    """The strongly connected components with more than one node (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    found: list[frozenset[str]] = []
    counter = 0
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph.get(root, ()))))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            advanced = False
            for child in children:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph.get(child, ())))))
                    advanced = True
                    break
                if child in on_stack:
                    low[node] = min(low[node], index[child])
            if advanced:
                continue
            work.pop()
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[node])
            if low[node] == index[node]:
                component = set()
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.add(member)
                    if member == node:
                        break
                if len(component) > 1:
                    found.append(frozenset(component))
    return sorted(found, key=sorted)


def subpackage_of(module: str) -> str:
    """The folder a module lives in, one level below the top: `service.daemon.control` →
    `service.daemon`, `service.errors` → `service`, `allocator.sequence` → `allocator`."""
    parts = module.split(".")
    if len(parts) >= 2 and (REPO / parts[0] / parts[1]).is_dir():
        return ".".join(parts[:2])
    return parts[0]


def _grown(found: list[frozenset[str]], allowed: tuple[frozenset[str], ...]) -> list[list[str]]:
    return [sorted(c) for c in found if not any(c <= a for a in allowed)]


def test_the_graph_sees_the_imports() -> None:
    graph = import_graph()
    assert "service.params.registry" in graph["service.params.table"]  # absolute, from-import
    assert "service.assist" in graph["service.params.assist_params"]  # a package's __init__
    assert not any(t.startswith(("service", "simulator")) for m, targets in graph.items()
                   if m.startswith("allocator") for t in targets)  # the allocator stands alone
    # relative, lazy, by name, and not under TYPE_CHECKING, on a planted module
    planted = ast.parse("from typing import TYPE_CHECKING\nfrom . import b\nif TYPE_CHECKING:\n"
                        "    import p.c\ndef f():\n    from p.d import x\n"
                        "    importlib.import_module('p.e')\n")
    assert _imported(planted, "p.a", False, ["p", "p.a", "p.b", "p.c", "p.d", "p.e"]) == {
        "p.b", "p.d", "p.e"}
    # the detector finds a planted cycle and nothing in a chain
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [frozenset("abc")]
    assert cycles({"a": {"b"}, "b": {"c"}, "c": set()}) == []


def test_no_new_cycle_between_modules() -> None:
    grown = _grown(cycles(import_graph()), MODULE_CYCLES)
    assert not grown, f"import cycles between modules beyond the allowance: {grown}"


def test_no_new_cycle_between_subpackages() -> None:
    graph: dict[str, set[str]] = {}
    for module, targets in import_graph().items():
        graph.setdefault(subpackage_of(module), set()).update(
            subpackage_of(t) for t in targets if subpackage_of(t) != subpackage_of(module))
    grown = _grown(cycles(graph), SUBPACKAGE_CYCLES)
    assert not grown, f"import cycles between subpackages beyond the allowance: {grown}"


def test_packages_import_only_what_the_architecture_allows() -> None:
    upward = {(module, target) for module, targets in import_graph().items() for target in targets
              if target.split(".")[0] != module.split(".")[0]
              and target.split(".")[0] not in MAY_IMPORT[module.split(".")[0]]}
    assert upward <= UPWARD_IMPORTS, f"against the layering: {sorted(upward - UPWARD_IMPORTS)}"
