"""Every piece of state has one owner: nobody writes, or reads, another object's `_private` field.

Read from the source (`ast`) of every module of the product's packages. A violation is

* a write (assignment, augmented assignment, annotated assignment, deletion, a loop or ``with``
  target) to ``X._name`` where ``X`` is not the object's own code: ``self``, ``cls``, or a name
  the same function bound to ``cls(...)`` (a factory classmethod finishing what it built);
* a read of ``X._name`` where ``X`` is none of those, nor ``super()``, nor a class defined in
  the same module (a dispatch table of its own methods);
* ``getattr``/``setattr``/``delattr``/``hasattr`` of a literal private name on anything else.

Dunder names (``__x__``) are not private. Third-party privates that cannot be avoided are listed
in `ALLOWED` as (file, attribute) with the reason; the list may only shrink: an entry no longer
used fails the test too.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
PACKAGES = ("allocator", "mavlink_bridge", "service", "simulator", "demo")

#: (file relative to the repository, attribute): why it cannot be otherwise. May only shrink.
ALLOWED: dict[tuple[str, str], str] = {
    ("allocator/sequence.py", "_replace"):
        "NamedTuple._replace: the public API of typing.NamedTuple, underscored to avoid fields",
    ("mavlink_bridge/fast_codec.py", "_signed"):
        "pymavlink's MAVLink_message keeps its decode state in private fields; the fast decoder "
        "fills them as pymavlink's own decode does",
    ("mavlink_bridge/fast_codec.py", "_msgbuf"): "pymavlink message state (see _signed)",
    ("mavlink_bridge/fast_codec.py", "_payload"): "pymavlink message state (see _signed)",
    ("mavlink_bridge/fast_codec.py", "_crc"): "pymavlink message state (see _signed)",
    ("mavlink_bridge/fast_codec.py", "_header"): "pymavlink message state (see _signed)",
    ("mavlink_bridge/endpoint.py", "_signed"):
        "pymavlink's MAVLink_message.get_signed() reads _signed; a verified signed frame sets it",
    ("mavlink_bridge/endpoint.py", "_link_id"):
        "pymavlink message state: the signature's link id, as pymavlink's decode sets it",
    ("service/mqtt/client.py", "_client"):
        "aiomqtt.Client's paho client: aiomqtt takes no DISCONNECT reason code (will message)",
    ("service/cli/tools.py", "_SubParsersAction"):
        "argparse's add_subparsers() returns it, and argparse has no public name for its type",
    ("simulator/cli.py", "_SubParsersAction"): "argparse's subparsers type (see service/cli)",
}

_PRIVATE_CALLS = frozenset({"getattr", "setattr", "delattr", "hasattr"})


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _is_owner(node: ast.expr, owners: frozenset[str]) -> bool:
    """``self``, ``cls``, an instance ``cls(...)`` built here, or ``super()``: own code."""
    if isinstance(node, ast.Name):
        return node.id in owners
    return (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
            and node.func.id == "super")


def _built_by_cls(function: ast.FunctionDef | ast.AsyncFunctionDef) -> set[str]:
    """The names ``function`` binds to ``cls(...)``."""
    return {target.id for node in ast.walk(function) if isinstance(node, ast.Assign)
            and isinstance(node.value, ast.Call) and isinstance(node.value.func, ast.Name)
            and node.value.func.id == "cls"
            for target in node.targets if isinstance(target, ast.Name)}


def _with_owners(node: ast.AST, owners: frozenset[str]) -> Iterator[tuple[ast.AST, frozenset[str]]]:
    """Every node under ``node``, with the names that are the object's own code there."""
    for child in ast.iter_child_nodes(node):
        inner = owners
        if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
            inner = owners | _built_by_cls(child)
        yield child, inner
        yield from _with_owners(child, inner)


def violations(source: str, filename: str) -> Iterator[tuple[int, str, str]]:
    """(line, attribute, what) for each access to another object's private field."""
    tree = ast.parse(source, filename)
    own_classes = {n.name for n in ast.walk(tree) if isinstance(n, ast.ClassDef)}
    for node, owners in _with_owners(tree, frozenset({"self", "cls"})):
        if (isinstance(node, ast.Attribute) and _private(node.attr)
                and not _is_owner(node.value, owners)):
            if isinstance(node.ctx, ast.Store | ast.Del):
                yield node.lineno, node.attr, f"writes {ast.unparse(node)}"
            elif not (isinstance(node.value, ast.Name) and node.value.id in own_classes):
                yield node.lineno, node.attr, f"reads {ast.unparse(node)}"
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
              and node.func.id in _PRIVATE_CALLS and len(node.args) >= 2
              and isinstance(node.args[1], ast.Constant) and isinstance(node.args[1].value, str)
              and _private(node.args[1].value) and not _is_owner(node.args[0], owners)):
            name = node.args[1].value
            yield node.lineno, name, f"{node.func.id}() of {name!r}"


def _sources() -> Iterator[tuple[str, str]]:
    for package in PACKAGES:
        for path in sorted((REPO / package).rglob("*.py")):
            yield path.relative_to(REPO).as_posix(), path.read_text(encoding="utf-8")


def test_no_access_to_another_objects_private_fields() -> None:
    found: list[str] = []
    used: set[tuple[str, str]] = set()
    for rel, source in _sources():
        for line, attr, what in sorted(violations(source, rel)):
            if (rel, attr) in ALLOWED:
                used.add((rel, attr))
            else:
                found.append(f"{rel}:{line}: {what}")
    stale = sorted(f"{rel}: {attr}" for rel, attr in ALLOWED.keys() - used)
    assert not found, "another object's private field touched (offer a public method):\n" + \
        "\n".join(found)
    assert not stale, "allowed private accesses no longer made (remove them):\n" + "\n".join(stale)


def test_the_check_finds_what_it_should() -> None:
    snippet = (
        "import os\n"
        "class Own:\n"
        "    _table = {}\n"
        "    def m(self, other):\n"
        "        self._x = 1\n"
        "        other._y = 2\n"                      # 6: write
        "        other.inner._z += 1\n"               # 7: augmented write
        "        del other._w\n"                      # 8: deletion
        "        print(other._v, self._x, Own._table, super()._m(), self.__dict__)\n"  # 9: read
        "        setattr(other, '_u', 3)\n"           # 10: setattr
        "        return os._exit\n"                   # 11: a module's private
        "    @classmethod\n"
        "    def build(cls, other):\n"
        "        own = cls()\n"
        "        own._x = other\n"                    # its own factory: not counted
        "        other._x = own._m\n"                 # 16: but another object still is
    )
    found = [(line, attr) for line, attr, _ in violations(snippet, "<snippet>")]
    assert sorted(found) == [(6, "_y"), (7, "_z"), (8, "_w"), (9, "_v"), (10, "_u"),
                             (11, "_exit"), (16, "_x")]
