# Shared set-up of the benchmark scripts, sourced right after their `set -euo pipefail`: creates .venv if
# missing (scripts/setup.sh), moves to the repository root and sets `out` (the script's first argument,
# default runs/bench) and `py` (the venv's python).
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/scripts/setup.sh"
cd "$root"
out="${1:-runs/bench}"
py=.venv/bin/python
