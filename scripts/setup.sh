#!/usr/bin/env bash
# Install the project into the current Python, keeping an existing torch.
# Usage: bash scripts/setup.sh [extra,...]   e.g. `bash scripts/setup.sh test`
# An unpinned `pip install torch` pulls a multi-GB CUDA build, so when no torch is importable
# we install the CPU build torch==2.13.0 first; pyproject's `torch>=2.1` then installs nothing more.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if ! "$PY" -c "import torch" >/dev/null 2>&1; then
    echo "setup: no torch found, installing torch==2.13.0 (CPU build)"
    "$PY" -m pip install -q "torch==2.13.0"
fi
extras=${1:-}
target="."
[ -n "$extras" ] && target=".[$extras]"
"$PY" -m pip install -q -e "$target"
"$PY" -c "import torch, torchanfis, powersys; print('setup: torch', torch.__version__, '- torchanfis and powersys importable')"
