"""The generic ANFIS library must never depend on the power-system toolkit."""

import ast
import pathlib
import subprocess
import sys

from _import_graph import find_cycle

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_torchanfis_sources_never_import_powersys():
    offenders = []
    for path in (ROOT / "torchanfis").rglob("*.py"):
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            offenders += [f"{path.name}: {n}" for n in names if n.split(".")[0] == "powersys"]
    assert offenders == []


def test_importing_torchanfis_does_not_load_powersys():
    code = "import sys, torchanfis; assert 'powersys' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


def _torchanfis_import_graph() -> dict[str, set[str]]:
    """Module -> the torchanfis modules it imports, from a static scan of every import statement
    (module level or inside a function: a lazy import still closes a cycle). ``from . import x``
    names the submodule ``x`` where there is one, else the package (``torchanfis/__init__``)."""
    pkg = ROOT / "torchanfis"
    modules = {
        "torchanfis" if p.stem == "__init__" else f"torchanfis.{p.stem}": p
        for p in pkg.glob("*.py")
    }
    graph = {}
    for name, path in modules.items():
        package = name if path.stem == "__init__" else name.rpartition(".")[0]
        targets = set()
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.Import):
                bases = [alias.name for alias in node.names]
                froms = []
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    parts = package.split(".")
                    base = ".".join(parts[: len(parts) - node.level + 1])
                    base = f"{base}.{node.module}" if node.module else base
                else:
                    base = node.module or ""
                bases = [base]
                froms = [f"{base}.{alias.name}" for alias in node.names]
            else:
                continue
            for target in bases + froms:
                while target and target not in modules:  # torchanfis.model.X -> torchanfis.model
                    target = target.rpartition(".")[0]
                if target and (target != bases[0] or not any(f in modules for f in froms)):
                    targets.add(target)
        graph[name] = targets - {name}
    return graph


def test_torchanfis_modules_form_no_import_cycle():
    graph = _torchanfis_import_graph()
    # the scan sees the imports it must see (so that an empty graph cannot pass)
    assert "torchanfis.model" in graph["torchanfis.io"]
    assert "torchanfis._checks" in graph["torchanfis.rules"]  # `from . import _checks`
    assert "torchanfis" not in graph["torchanfis.rules"]
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle(graph) is None, " -> ".join(find_cycle(graph))
