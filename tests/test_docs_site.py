"""The documentation site: the generated reference pages name every public module of both
packages, the API guides render every signature from the docstrings (no hand-written signature
listing that could drift from the code), and ``mkdocs build --strict`` passes (run where the
``docs`` extra is installed: ``bash scripts/setup.sh docs``; skipped otherwise)."""

import ast
import dataclasses
import html
import importlib
import importlib.util
import inspect
import os
import pkgutil
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("package", ["torchanfis", "powersys"])
def test_reference_page_covers_every_public_module(package):
    page = (ROOT / "docs" / "reference" / f"{package}.md").read_text()
    listed = set(re.findall(rf"^::: {package}\.(\w+)$", page, flags=re.MULTILINE))
    modules = {m.name for m in pkgutil.iter_modules(importlib.import_module(package).__path__)
               if not m.name.startswith("_")}
    assert listed == modules


def test_reference_pages_are_in_the_navigation():
    nav = (ROOT / "mkdocs.yml").read_text()
    assert "reference/torchanfis.md" in nav and "reference/powersys.md" in nav


# --- API guides: every signature rendered from the docstrings ------------------------------------

API_PAGES = ("api_powersys.md", "api_torchanfis.md")

_FENCE = re.compile(r"^```([\w+-]*)[^\n]*\n(.*?)^```[ \t]*$", re.MULTILINE | re.DOTALL)
# A call-shaped ``name(...)`` (one level of nested parentheses), optionally ``def``/``class``.
_CALL = re.compile(r"(?<![\w.])(?P<kw>(?:def|class)\s+)?[A-Za-z_][\w.]*"
                   r"\((?P<args>(?:[^()]|\([^()]*\))*)\)(?P<ret>\s*->)?")
_TABLE_HEAD = re.compile(r"^\|\s*(?:names?|fields?|parameters?|arguments?|attributes?|methods?"
                         r"|signatures?|functions?|class(?:es)?|options?)\s*\|",
                         re.MULTILINE | re.IGNORECASE)
_IDENT = re.compile(r"\s*[A-Za-z_]\w*\s*")


def _signature_like(text: str) -> list[str]:
    """The call-shaped pieces of ``text`` that list parameters: ``def``/``class`` headers, a
    return arrow, defaults (``name=value``), ``*``/``**`` markers or three or more bare names."""
    found = []
    for m in _CALL.finditer(text):
        args = m.group("args")
        names = args.split(",")
        if (m.group("kw") or m.group("ret") or re.search(r"(?<![=!<>])=(?!=)", args)
                or "*" in args or (len(names) >= 3 and all(_IDENT.fullmatch(a) for a in names))):
            found.append(" ".join(m.group(0).split()))
    return found


def _python_stubs(code: str) -> list[str]:
    """``def``/``class`` statements of a Python block whose body is only a docstring, ``...``,
    ``pass`` or (classes) field annotations: a signature listing, not a program."""
    try:
        tree = ast.parse(code)
    except SyntaxError as err:
        return [f"not Python ({err.msg}, line {err.lineno}): a listing belongs in the docstrings"]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            stub = all(isinstance(b, ast.Pass)
                       or (isinstance(b, ast.Expr) and isinstance(b.value, ast.Constant))
                       or (isinstance(node, ast.ClassDef) and isinstance(b, ast.AnnAssign))
                       for b in node.body)
            if stub:
                kind = "class" if isinstance(node, ast.ClassDef) else "def"
                found.append(f"{kind} {node.name}(...) with an empty body (line {node.lineno})")
    return found


def hand_written_signatures(page: str) -> list[str]:
    """What on an API page is written by hand but belongs to the docstrings: signature lines in
    code blocks, stub ``def``/``class`` statements, markdown tables of fields, parameters or
    methods, and inline code listing a signature (``simulate(loop, t_end=10.0)``,
    ``f(x) -> y``, ``Generator(Xd, Xq, H)``). A name alone (``simulate``) or a plain call
    (``model(x)``) is prose; examples go in ``python`` blocks, which the docs tests run."""
    found = []
    for lang, body in _FENCE.findall(page):
        if lang.lower() in ("python", "py"):
            found += [f"python block: {f}" for f in _python_stubs(body)]
        else:
            found += [f"{lang or 'plain'} block: {f}" for f in _signature_like(body)]
    prose = _FENCE.sub("", page)
    found += [f"table headed {m.group(0)!r}" for m in _TABLE_HEAD.finditer(prose)]
    for span in re.findall(r"`([^`\n]+)`", prose):
        found += [f"inline code: {f}" for f in _signature_like(span)]
    return found


@pytest.mark.parametrize("page", API_PAGES)
def test_api_page_has_no_hand_written_signatures(page):
    found = hand_written_signatures((ROOT / "docs" / page).read_text())
    assert not found, (f"docs/{page} lists signatures by hand (render them with a mkdocstrings "
                       "'::: module.object' directive instead):\n  " + "\n  ".join(found))


@pytest.mark.parametrize("snippet", [
    # from the hand-written pages these guides replaced
    "| `Network(XT, XL, Vb, B_shunt, X_fault)` | transformer, line, infinite bus |",
    "* `closed_form(delta, Eq_p, X_tcsc, *, Xq, Xd_p, XT, XL, Vb) -> NetworkSolution`",
    "`operating_point(case=None, P=0.9, Vt=1.0, wind_speed=None, *, Q=None) -> OperatingPoint`",
    "### `rule_strings(model, input_names=None, output_names=None, precision=3)`",
    "```text\nANFIS(n_inputs, n_mfs, order=1, n_outputs=1, mf=\"gaussian\",\n"
    "      rules=\"grid\")\n```",
    "| method | returns |\n|---|---|\n| `forward(x)` | `(..., O)` |",
    "| field | what |\n|---|---|\n| `V_low` | low-voltage switch |",
    "```\ndef simulate(loop, disturbance=None):\n```",
    "```python\ndef simulate(loop, disturbance=None, t_end=10.0):\n    ...\n```",
    "```python\nclass Network:\n    XT: float = 0.15\n    V_low: float = 0.7\n```",
])
def test_hand_written_signature_detector_flags(snippet):
    assert hand_written_signatures(snippet)


@pytest.mark.parametrize("snippet", [
    "`simulate` integrates a `ClosedLoop`; `result[\"delta\"]`, `model(x)`, `ctrl.prepare()`.",
    "`torch.jit.script(model)` compiles `forward`; `Signals(domega, domega_dot)`.",
    "| topic | page |\n|---|---|\n| networks | network.md |",
    "```python\ndef fun(x):\n    return (x ** 2).sum(-1)\n\nprint(fun(2.0))\n```",
])
def test_hand_written_signature_detector_passes_prose(snippet):
    assert not hand_written_signatures(snippet)


def _directives(page: str) -> list[tuple[str, str]]:
    """``(identifier, options block)`` of every ``::: identifier`` directive of a page."""
    return re.findall(r"^::: ([\w.]+)[ \t]*\n((?:[ \t]+.*\n?)*)", page, flags=re.MULTILINE)


def _resolve(identifier: str):
    parts = identifier.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for name in parts[i:]:
            obj = getattr(obj, name)
        return obj
    raise ImportError(identifier)


@pytest.mark.parametrize("page", API_PAGES)
def test_api_page_renders_objects_from_their_docstrings(page):
    """Every topic (``##`` section) of an API guide renders objects with mkdocstrings. It renders
    single objects, never a whole module (the reference pages render the modules and hold the
    link targets: ``skip_local_inventory`` keeps the guide's second rendering out of the
    cross-reference inventory, so links and anchors stay unique)."""
    text = (ROOT / "docs" / page).read_text()
    sections = re.split(r"^## ", _FENCE.sub("", text), flags=re.MULTILINE)[1:]
    assert sections, f"docs/{page} has no topics"
    for section in sections:
        assert _directives(section), f"docs/{page}: '## {section.splitlines()[0]}' renders nothing"
    seen = set()
    for identifier, options in _directives(text):
        assert identifier not in seen, f"docs/{page} renders {identifier} twice"
        seen.add(identifier)
        obj = _resolve(identifier)
        assert not inspect.ismodule(obj), (f"docs/{page} renders the whole module {identifier} "
                                           "(its reference page does): render its members")
        for option in ("show_root_heading: true", "skip_local_inventory: true"):
            assert option in options, f"docs/{page}: '::: {identifier}' lacks '{option}'"


# --- the built site ---------------------------------------------------------------------------

@pytest.fixture(scope="module")
def built_site(tmp_path_factory):
    if (importlib.util.find_spec("mkdocs") is None
            or importlib.util.find_spec("mkdocstrings_handlers") is None):
        pytest.skip("the docs extra (mkdocs, mkdocstrings) is not installed")
    site = tmp_path_factory.mktemp("docs") / "site"
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")
    run = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(site)],
                         cwd=ROOT, capture_output=True, text=True, timeout=600, env=env)
    return run, site


def test_mkdocs_build_is_strict_clean(built_site):
    run, site = built_site
    assert run.returncode == 0, run.stdout[-4000:] + run.stderr[-4000:]
    assert (site / "reference" / "powersys" / "index.html").exists()


@pytest.mark.parametrize("page", API_PAGES)
def test_api_page_shows_every_dataclass_field(built_site, page):
    """The rendered signature of every dataclass on an API guide names each of its fields (the
    hand-written listing had lost ``Network.V_low``)."""
    run, site = built_site
    assert run.returncode == 0, run.stdout[-4000:] + run.stderr[-4000:]
    built = (site / page.removesuffix(".md") / "index.html").read_text()
    checked = 0
    for identifier, _ in _directives((ROOT / "docs" / page).read_text()):
        obj = _resolve(identifier)
        if not (inspect.isclass(obj) and dataclasses.is_dataclass(obj)):
            continue
        heading = re.search(rf'<h3 id="{re.escape(identifier)}"[^>]*>(.*?)</h3>', built, re.DOTALL)
        assert heading, f"{page}: no heading for {identifier}"
        signature = html.unescape(re.sub(r"<[^>]+>", "", heading.group(1)))
        missing = [f.name for f in dataclasses.fields(obj) if f.init
                   and not re.search(rf"(?<![\w.]){re.escape(f.name)}\s*[=,)]", signature)]
        assert not missing, f"{page}: the signature of {identifier} lacks {missing}: {signature}"
        checked += 1
    assert checked, f"{page} renders no dataclass: the check above checked nothing"
