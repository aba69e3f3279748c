"""powersys's layers: components (parameters, plant, controllers) never import the analysis and
design above them, and no two modules import each other, even through function-level imports."""

import ast
import pathlib

import pytest
from _import_graph import find_cycle

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "powersys"
#: what the controllers may not import: the layers that analyse or design with them
ABOVE_CONTROLLERS = {"linear", "modal", "objectives", "design", "costs", "tuning", "training",
                     "tracking", "stability", "kundur"}


def _imports(path: pathlib.Path) -> set[str]:
    """The powersys modules ``path`` imports anywhere (top level or inside functions)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.ImportFrom):
            if node.level == 1:
                found |= ({node.module.split(".")[0]} if node.module
                          else {alias.name for alias in node.names})
            elif node.level == 0 and node.module and node.module.split(".")[0] == "powersys":
                parts = node.module.split(".")
                found |= ({parts[1]} if len(parts) > 1 else {a.name for a in node.names})
        elif isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == "powersys" and len(parts) > 1:
                    found.add(parts[1])
    return found


def _graph() -> dict[str, set[str]]:
    modules = {p.stem: p for p in PACKAGE.glob("*.py") if p.stem != "__init__"}
    return {name: _imports(path) & set(modules) for name, path in modules.items()}


def test_the_scan_sees_local_imports(tmp_path):
    """The scanner itself: a function-level relative import counts (else the tests below
    could not fail on the circle they guard against)."""
    src = tmp_path / "mod.py"
    src.write_text("def f():\n    from .linear import close_loop\n    from powersys import modal\n")
    assert _imports(src) == {"linear", "modal"}


def test_controllers_import_nothing_above_them():
    assert _graph()["controllers"] & ABOVE_CONTROLLERS == set()


def test_plant_and_parameters_import_no_controller_or_analysis():
    graph = _graph()
    assert graph["params"] == set()
    assert graph["plant"] & (ABOVE_CONTROLLERS | {"controllers"}) == set()


@pytest.mark.parametrize("graph, expected", [
    ({"a": {"b"}, "b": {"c"}, "c": {"a"}}, ["a", "b", "c", "a"]),
    ({"a": {"b"}, "b": set()}, None),
])
def test_cycle_finder(graph, expected):
    assert find_cycle(graph) == expected


def test_no_import_cycle_in_powersys():
    assert find_cycle(_graph()) is None


#: the layers of docs/index.md ("Architecture"): a module imports only its own and earlier ones
LAYERS = (
    {"params", "network", "wind", "scig", "operating", "plant", "controllers", "equilibrium",
     "simulate", "metrics", "system", "ybus", "loadflow", "devices", "machines", "governors",
     "facts", "farms", "signals", "grid", "transient", "cases", "turbulence"},
    {"linear", "modal", "modeshapes", "tracking", "stability", "objectives", "costs", "kundur"},
    {"design", "ga", "tuning", "training"},
)


def test_every_module_is_in_a_layer_and_imports_no_later_one():
    graph = _graph()
    assert set(graph) == set().union(*LAYERS)
    allowed: set[str] = set()
    for layer in LAYERS:
        allowed |= layer
        for module in sorted(layer):
            assert graph[module] <= allowed, (module, sorted(graph[module] - allowed))
