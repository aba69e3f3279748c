"""Hatchling hooks of the torch-powersys distribution (see pyproject.toml beside this file).

* :class:`PinANFISDistribution` (metadata hook): the dependencies are the ones listed under
  ``[tool.hatch.metadata.hooks.custom]`` plus ``torchanfis-hybrid==<this version>``, the version
  being read from ``torchanfis/__init__.py`` (``[tool.hatch.version]``), so both distributions
  always carry, and require, one version.
* :class:`IncludePowersysPackage` (build hook): the package lives at the repository root,
  ``../../powersys`` from here; the wheel and the sdist get its ``.py`` files as ``powersys/``
  (only ``.py`` files: a stray scratch file or cache in the folder never ships). An sdist holds the
  package itself, so a wheel built from an unpacked sdist takes it from there. Editable installs
  get nothing copied: ``dev-mode-dirs`` puts the repository root on ``sys.path``.
"""

from __future__ import annotations

import os
from typing import Any

from hatchling.builders.hooks.plugin.interface import BuildHookInterface
from hatchling.metadata.plugin.interface import MetadataHookInterface

ANFIS_DISTRIBUTION = "torchanfis-hybrid"
PACKAGE = "powersys"


class PinANFISDistribution(MetadataHookInterface):
    def update(self, metadata: dict[str, Any]) -> None:
        extra = self.config.get("dependencies", [])
        if not isinstance(extra, list) or not all(isinstance(d, str) for d in extra):
            message = "[tool.hatch.metadata.hooks.custom] dependencies must be a list of strings"
            raise TypeError(message)
        metadata["dependencies"] = [f"{ANFIS_DISTRIBUTION}=={metadata['version']}", *extra]


class IncludePowersysPackage(BuildHookInterface):
    def _package_dir(self) -> str:
        inside = os.path.join(self.root, PACKAGE)  # an unpacked sdist
        if os.path.isfile(os.path.join(inside, "__init__.py")):
            return inside
        checkout = os.path.normpath(os.path.join(self.root, os.pardir, os.pardir, PACKAGE))
        if not os.path.isfile(os.path.join(checkout, "__init__.py")):
            raise FileNotFoundError(f"the {PACKAGE} package was found neither in {inside} nor in "
                                    f"{checkout}")
        return checkout

    def initialize(self, version: str, build_data: dict[str, Any]) -> None:
        if self.target_name == "wheel" and version == "editable":
            return  # dev-mode-dirs: the checkout itself is imported
        source = self._package_dir()
        if self.target_name == "sdist" and source == os.path.join(self.root, PACKAGE):
            return  # an sdist rebuilt from an sdist already selects powersys/ as a project file
        for folder, dirs, files in os.walk(source):
            dirs[:] = sorted(d for d in dirs if d != "__pycache__" and not d.startswith("."))
            for name in sorted(files):
                if name.endswith(".py"):
                    path = os.path.join(folder, name)
                    target = os.path.join(PACKAGE, os.path.relpath(path, source))
                    build_data["force_include"][path] = target.replace(os.sep, "/")
