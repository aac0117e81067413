"""The house rules of the package layout, checked by reading every module's imports.

Every ``import`` and ``from ... import`` counts: module level, inside functions
and under ``if TYPE_CHECKING``. Importing ``mrisim.a.b`` also runs the package
``mrisim.a`` (its ``__init__``), so that counts as importing it too, unless the
importer sits inside that package already (its ``__init__`` has run by then).
"""

from __future__ import annotations

import ast
from functools import cache
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "mrisim"

#: What the estimator package may import of mrisim, besides itself: the plug-in kit's
#: dependencies (issue 20, item 4), and the packages above them (checked import-free below).
ESTIMATOR_ALLOWED = ("mrisim.geometry", "mrisim.tracker.samples", "mrisim.config", "mrisim.errors")


@cache
def modules() -> dict[str, Path]:
    """Dotted module name -> file, for every module of the package."""
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


def _package_of(name: str) -> str:
    path = modules()[name]
    return name if path.name == "__init__.py" else name.rpartition(".")[0]


def _targets(name: str, node: ast.Import | ast.ImportFrom) -> list[str]:
    known = modules()
    if isinstance(node, ast.Import):
        return [a.name for a in node.names if a.name.startswith("mrisim")]
    if node.level:
        base = _package_of(name).split(".")
        base = base[: len(base) - node.level + 1]
        module = ".".join(base + ([node.module] if node.module else []))
    else:
        module = node.module or ""
    if not module.startswith("mrisim"):
        return []
    subs = [f"{module}.{a.name}" for a in node.names if f"{module}.{a.name}" in known]
    if len(subs) == len(node.names):  # ``from package import submodule``: the submodules only
        return subs
    return [module, *subs]


@cache
def imports() -> dict[str, frozenset[str]]:
    """Module -> the mrisim modules it imports (ancestor packages included; see above)."""
    known = modules()
    out = {}
    for name, path in known.items():
        found: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                for target in _targets(name, node):
                    parts = target.split(".")
                    for i in range(2, len(parts) + 1):
                        mod = ".".join(parts[:i])
                        inside = name == mod or name.startswith(mod + ".")
                        if mod in known and (mod == target or not inside):
                            found.add(mod)
        found.discard(name)
        out[name] = frozenset(found)
    return out


def _cycles(graph: dict[str, frozenset[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_the_cycle_finder_finds_a_planted_cycle():
    graph = {"a": frozenset({"b"}), "b": frozenset({"c"}), "c": frozenset({"a"}), "d": frozenset()}
    assert _cycles(graph) == [["a", "b", "c"]]
    assert _cycles({"a": frozenset({"b"}), "b": frozenset()}) == []


def test_the_import_reader_sees_function_level_and_type_checking_imports(tmp_path):
    source = (
        "from typing import TYPE_CHECKING\n"
        "if TYPE_CHECKING:\n    from mrisim.scenario import Scenario\n"
        "def f():\n    import mrisim.run.simulation\n"
    )
    tree = ast.parse(source)
    seen = [
        t
        for n in ast.walk(tree)
        if isinstance(n, (ast.Import, ast.ImportFrom))
        for t in _targets("mrisim.cli", n)
    ]
    assert "mrisim.scenario" in seen and "mrisim.run.simulation" in seen


def test_there_are_no_import_cycles():
    assert _cycles(imports()) == []


def _room(name: str) -> str:
    """A module's room: its subpackage, or the module itself at the package root."""
    parts = name.split(".")
    return ".".join(parts[:2]) if len(parts) > 1 else name


def test_the_rooms_do_not_import_each_other_in_a_circle():
    """Seen from above, a subpackage and a root module are one node each."""
    rooms: dict[str, set[str]] = {}
    for name, targets in imports().items():
        here = _room(name)
        rooms.setdefault(here, set()).update(_room(t) for t in targets if _room(t) != here)
    rooms.pop("mrisim", None)
    for deps in rooms.values():
        deps.discard("mrisim")
    assert _cycles({k: frozenset(v) for k, v in rooms.items()}) == []


def test_the_package_root_holds_at_most_eight_modules():
    root = sorted(p.name for p in PACKAGE.glob("*.py"))
    assert len(root) <= 8, root


def test_every_room_is_a_subpackage_with_a_docstring():
    for path in PACKAGE.rglob("__init__.py"):
        assert ast.get_docstring(ast.parse(path.read_text(encoding="utf-8"))), path


def test_the_estimator_package_imports_only_the_plug_in_kit():
    bad = {}
    for name, targets in imports().items():
        if name == "mrisim.estimators" or name.startswith("mrisim.estimators."):
            outside = sorted(
                t
                for t in targets
                if not t.startswith("mrisim.estimators")
                and not any(t == a or t.startswith(a + ".") for a in ESTIMATOR_ALLOWED)
                and not any(a.startswith(t + ".") for a in ESTIMATOR_ALLOWED)
            )
            if outside:
                bad[name] = outside
    assert bad == {}


@pytest.mark.parametrize("package", ["mrisim.tracker", "mrisim.geometry"])
def test_the_packages_the_kit_imports_run_nothing_heavy(package):
    """Importing ``mrisim.tracker.samples`` runs ``mrisim/tracker/__init__.py``: nothing heavy."""
    assert imports()[package] <= {"mrisim.geometry", *(m for m in modules() if "geometry" in m)}


def _reads_scenarios(name: str) -> bool:
    """The run builder and the experiment specs: the only readers of ``mrisim.scenario``."""
    if name in ("mrisim.scenario", "mrisim.run.builder"):
        return True
    return name.startswith("mrisim.experiments.") and name.rsplit(".", 1)[-1] == "spec"


def test_only_the_run_builder_and_the_experiment_specs_import_the_scenario():
    readers = sorted(n for n, t in imports().items() if "mrisim.scenario" in t)
    assert [n for n in readers if not _reads_scenarios(n)] == []
    assert "mrisim.run.builder" in readers
