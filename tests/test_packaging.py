"""Packaging: the two distributions built from this repository, and what importing them pulls in.

* ``torchanfis-hybrid`` (``pyproject.toml``): the package ``torchanfis`` only, requiring torch and
  numpy (matplotlib under the ``plot`` extra);
* ``torch-powersys`` (``packaging/powersys``): the package ``powersys`` only, requiring
  ``torchanfis-hybrid`` at its own version plus torch, numpy, scipy and matplotlib.

Neither ships ``experiments/``, ``tests/``, ``results/`` nor a console script. The wheels are built
offline with the installed hatchling (``pip wheel --no-build-isolation``); without hatchling those
tests are skipped. The import tests run in fresh interpreters.
"""

from __future__ import annotations

import email.parser
import importlib.metadata
import re
import subprocess
import sys
import tarfile
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ANFIS_DIST, ANFIS_PKG = "torchanfis-hybrid", "torchanfis"
POWERSYS_DIST, POWERSYS_PKG, POWERSYS_PROJECT = "torch-powersys", "powersys", "packaging/powersys"
OLD_POWERSYS_DIST = "powersys-smib"  # its name up to 0.1.0
# Never in a wheel, at any depth.
FORBIDDEN = {"experiments", "tests", "results", "docs", "benchmarks", "scripts", "packaging",
             "__pycache__"}
ALLOWED_DIST_INFO = {"METADATA", "WHEEL", "RECORD"}


def _version() -> str:
    text = (ROOT / ANFIS_PKG / "__init__.py").read_text(encoding="utf-8")
    match = re.search(r'^__version__ = "([^"]+)"$', text, re.MULTILINE)
    assert match, "torchanfis/__init__.py has no `__version__ = \"...\"` line"
    return match.group(1)


def _source_files(package: str) -> set[str]:
    """The ``.py`` files of a package of the checkout, as wheel paths."""
    base = ROOT / package
    return {f"{package}/{p.relative_to(base).as_posix()}" for p in base.rglob("*.py")
            if "__pycache__" not in p.parts}


def _normalize(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _requirements(metadata) -> list:
    from packaging.requirements import Requirement  # hatchling's own dependency

    return [Requirement(r) for r in metadata.get_all("Requires-Dist") or []]


def _base(requirements) -> dict:
    """{normalized name: requirement} of the requirements that are no extra's."""
    return {_normalize(r.name): r for r in requirements
            if r.marker is None or "extra" not in str(r.marker)}


def _build(args: list[str], cwd: Path) -> None:
    done = subprocess.run([sys.executable, *args], cwd=cwd, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, f"{' '.join(args)} failed:\n{done.stdout}\n{done.stderr}"


@pytest.fixture(scope="module")
def wheels(tmp_path_factory) -> dict[str, Path]:
    """{distribution name: wheel} for both distributions, built from the checkout."""
    pytest.importorskip("hatchling", reason="hatchling is not installed (the `test` extra has it)")
    out = tmp_path_factory.mktemp("wheels")
    _build(["-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation", "--no-index",
            "-w", str(out), str(ROOT), str(ROOT / POWERSYS_PROJECT)], cwd=out)
    built = {}
    for wheel in out.glob("*.whl"):
        name, version = wheel.name.split("-")[:2]
        built[_normalize(name)] = wheel
        assert version == _version(), wheel.name
    assert set(built) == {ANFIS_DIST, POWERSYS_DIST}, sorted(p.name for p in out.iterdir())
    return built


def _contents(wheel: Path) -> tuple[set[str], object]:
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
        meta_name = next(n for n in names if n.endswith(".dist-info/METADATA"))
        metadata = email.parser.Parser().parsestr(z.read(meta_name).decode("utf-8"))
    return names, metadata


@pytest.mark.parametrize("dist, package", [(ANFIS_DIST, ANFIS_PKG), (POWERSYS_DIST, POWERSYS_PKG)])
def test_wheel_holds_its_package_and_nothing_else(wheels, dist, package):
    names, metadata = _contents(wheels[dist])
    version = _version()
    dist_info = f"{dist.replace('-', '_')}-{version}.dist-info"
    assert metadata["Name"] == dist and metadata["Version"] == version
    assert {n.split("/")[0] for n in names} == {package, dist_info}
    for n in names:
        assert not FORBIDDEN & set(n.split("/")[:-1]), n
    # the package's .py files, all of them and only them (no stray or compiled file)
    assert {n for n in names if n.startswith(f"{package}/")} == _source_files(package)
    # dist-info: metadata only (no entry_points.txt, so no console script)
    extra = {n[len(dist_info) + 1:] for n in names if n.startswith(f"{dist_info}/")}
    assert {e for e in extra if not e.startswith("licenses/")} == ALLOWED_DIST_INFO, extra
    assert "powersys-reproduce" not in str(metadata)


def test_anfis_requirements(wheels):
    _, metadata = _contents(wheels[ANFIS_DIST])
    requirements = _requirements(metadata)
    assert set(_base(requirements)) == {"torch", "numpy"}
    assert not any(_normalize(r.name) in {"scipy", POWERSYS_DIST} for r in requirements)
    plot = [r for r in requirements if r.marker is not None and r.marker.evaluate({"extra": "plot"})
            and not r.marker.evaluate({"extra": ""})]
    assert [_normalize(r.name) for r in plot] == ["matplotlib"]
    assert "test" in (metadata.get_all("Provides-Extra") or [])


def test_powersys_requirements_pin_the_anfis_distribution(wheels):
    _, metadata = _contents(wheels[POWERSYS_DIST])
    requirements = _requirements(metadata)
    base = _base(requirements)
    assert set(base) == {ANFIS_DIST, "torch", "numpy", "scipy", "matplotlib"}
    assert len(base) == len(requirements), f"{POWERSYS_DIST} has no extras"
    assert str(base[ANFIS_DIST].specifier) == f"=={_version()}"


def test_powersys_sdist_is_self_contained(wheels, tmp_path):
    """The sdist carries the package, and a wheel built from it equals the one from the checkout."""
    project = ROOT / POWERSYS_PROJECT
    _build(["-c", f"from hatchling.build import build_sdist; build_sdist({str(tmp_path)!r})"],
           cwd=project)
    (sdist,) = tmp_path.glob("*.tar.gz")
    top = f"{POWERSYS_DIST.replace('-', '_')}-{_version()}"
    with tarfile.open(sdist) as tar:
        members = {m.name for m in tar.getmembers() if m.isfile()}
        safe = {"filter": "data"} if hasattr(tarfile, "data_filter") else {}  # 3.10.12+, 3.11.4+
        tar.extractall(tmp_path / "unpacked", **safe)
    assert {m for m in members if m.startswith(f"{top}/{POWERSYS_PKG}/")} == {
        f"{top}/{f}" for f in _source_files(POWERSYS_PKG)}
    assert not any(FORBIDDEN & set(m.split("/")[1:-1]) for m in members), sorted(members)
    out = tmp_path / "from_sdist"
    _build(["-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation", "--no-index",
            "-w", str(out), str(tmp_path / "unpacked" / top)], cwd=tmp_path)
    (rebuilt,) = out.glob("*.whl")
    names, metadata = _contents(rebuilt)
    assert names == _contents(wheels[POWERSYS_DIST])[0]
    assert str(_base(_requirements(metadata))[ANFIS_DIST].specifier) == f"=={_version()}"


@pytest.fixture(scope="module")
def fresh_imports() -> tuple[set[str], set[str], list[str]]:
    """One fresh interpreter at the root: the top-level modules loaded after ``import torchanfis``,
    then after ``import powersys`` (and ``powersys.kundur``), then both ``__version__``."""
    code = ("import sys\n"
            "def loaded():\n"
            "    print(' '.join({m.split('.')[0] for m in sys.modules}))\n"
            "import torchanfis\nloaded()\n"
            "import powersys\npowersys.kundur\nloaded()\n"
            "print(torchanfis.__version__, powersys.__version__)\n")
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    after_anfis, after_powersys, versions = done.stdout.splitlines()
    return set(after_anfis.split()), set(after_powersys.split()), versions.split()


def test_import_torchanfis_pulls_neither_scipy_matplotlib_nor_powersys(fresh_imports):
    loaded = fresh_imports[0]
    assert ANFIS_PKG in loaded
    assert not {"scipy", "matplotlib", POWERSYS_PKG, "experiments"} & loaded


def test_import_powersys_does_not_import_scipy(fresh_imports):
    loaded = fresh_imports[1]
    assert POWERSYS_PKG in loaded
    assert not {"scipy", "matplotlib", "experiments"} & loaded


def test_one_version(fresh_imports):
    assert fresh_imports[2] == [_version(), _version()]


def test_installed_distributions_agree_with_the_checkout():
    """Where scripts/setup.sh installed them, both distributions carry the checkout's version."""
    try:
        versions = {d: importlib.metadata.version(d) for d in (ANFIS_DIST, POWERSYS_DIST)}
    except importlib.metadata.PackageNotFoundError as missing:
        pytest.skip(f"not installed ({missing}): run `bash scripts/setup.sh test`")
    assert versions == {ANFIS_DIST: _version(), POWERSYS_DIST: _version()}, (
        "the installed metadata is stale: re-run `bash scripts/setup.sh test`")
    pinned = [r for r in importlib.metadata.requires(POWERSYS_DIST) or [] if "==" in r]
    assert [_normalize(r.split("==")[0]) for r in pinned] == [ANFIS_DIST], pinned
    # the powersys distribution's name before torch-powersys: scripts/setup.sh removes it
    with pytest.raises(importlib.metadata.PackageNotFoundError):
        importlib.metadata.distribution(OLD_POWERSYS_DIST)
