#!/usr/bin/env bash
# The main job: set up, then SLAP vs Pure Planning on Obstacle 2D with the default preset (one training
# seed, about 3 minutes on 2 CPU cores). Extra arguments go to slap_bench.run (e.g. --seed 0 1 2 3 4).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/scripts/setup.sh"
cd "$root"
exec .venv/bin/python -m slap_bench.run --method slap pure_planning --env obstacle2d --preset default "$@"
