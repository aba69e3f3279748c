"""The generic ANFIS library must never depend on the power-system toolkit."""

import ast
import pathlib
import subprocess
import sys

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
