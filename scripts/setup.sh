#!/usr/bin/env bash
# Install both libraries of this repository, editable, into the current Python, keeping an
# existing torch:
#   torchanfis-hybrid (import torchanfis; pyproject.toml)  +  the extras asked for
#   torch-powersys    (import powersys;   packaging/powersys/pyproject.toml)
# Usage: bash scripts/setup.sh [extra,...]   e.g. `bash scripts/setup.sh test`
# An unpinned `pip install torch` pulls a multi-GB CUDA build, so when no torch is importable we
# install the CPU build torch==2.13.0 first; the projects' `torch>=2.1` then installs nothing more.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if ! "$PY" -c "import torch" >/dev/null 2>&1; then
    echo "setup: no torch found, installing torch==2.13.0 (CPU build)"
    "$PY" -m pip install -q "torch==2.13.0"
fi
# Leftovers of earlier names of this repository's distributions, installed editable from a
# checkout of it: before the split into two distributions it installed as one distribution named
# `torchanfis` (project at the repository root), and the powersys distribution was named
# `powersys-smib` (project in packaging/powersys) before it became `torch-powersys`. Remove such a
# leftover so that only the two current ones own the packages. A distribution of either name that
# is not an editable install of a checkout of this repository (`torchanfis` is also an unrelated
# PyPI project) is left alone, and so is one outside this environment (pip can't remove it).
leftover() {  # leftover NAME PROJECT: is NAME an editable install of <a checkout>/PROJECT?
    "$PY" - "$1" "$2" <<'EOF'
import json, sys
from importlib import metadata
from pathlib import Path
from urllib.parse import unquote, urlparse
name, project = sys.argv[1], sys.argv[2]
try:
    dist = metadata.distribution(name)
    info = json.loads(dist.read_text("direct_url.json") or "{}")
except metadata.PackageNotFoundError:
    sys.exit(1)
here = Path(str(dist.locate_file(""))).resolve()  # outside this environment: pip can't remove it
if not here.is_relative_to(Path(sys.prefix).resolve()):
    sys.exit(1)
url = urlparse(info.get("url", ""))
editable = info.get("dir_info", {}).get("editable", False)
if url.scheme != "file" or not editable:
    sys.exit(1)
root = Path(unquote(url.path)).resolve()  # the installed project's folder, <checkout>/PROJECT
parts = Path(project).parts
checkout = Path(*root.parts[:len(root.parts) - len(parts)])
ours = root.parts[len(root.parts) - len(parts):] == parts and all(
    (checkout / p).is_dir() for p in ("torchanfis", "powersys"))
sys.exit(0 if ours else 1)
EOF
}
if leftover torchanfis .; then
    echo "setup: removing the old single 'torchanfis' distribution of this project"
    "$PY" -m pip uninstall -q -y torchanfis
fi
if leftover powersys-smib packaging/powersys; then
    echo "setup: removing 'powersys-smib', this project's powersys distribution's old name"
    "$PY" -m pip uninstall -q -y powersys-smib
fi
extras=${1:-}
anfis="."
[ -n "$extras" ] && anfis=".[$extras]"
"$PY" -m pip install -q -e "$anfis" -e packaging/powersys
"$PY" -c "import torch, torchanfis, powersys; print('setup: torch', torch.__version__, '- torchanfis and powersys', powersys.__version__, 'importable')"
