#!/usr/bin/env bash
# Creates benchmarks/.pusht-venv with gym-pusht, the comparison simulator for sim_speed.py.
# It is a separate venv because gym-pusht pins pymunk>=6.6,<7 and this project uses pymunk 7.
#   bash benchmarks/setup_pusht_venv.sh            (then: python benchmarks/sim_speed.py)
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
venv="$here/.pusht-venv"
python="${PYTHON:-python3.11}"
"$python" -m venv "$venv"
"$venv/bin/python" -m pip install --quiet gym-pusht
"$venv/bin/python" - <<'PY'
from importlib.metadata import version
print("pusht venv ready:", ", ".join(f"{p} {version(p)}" for p in
      ["gym-pusht", "gymnasium", "pymunk", "pygame", "numpy", "opencv-python"]))
PY
