#!/usr/bin/env bash
# Set up, lint, and run the test suite (what CI runs).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/scripts/setup.sh"
cd "$root"
.venv/bin/ruff check .
# One pytest worker per core (8 at most). loadscope keeps each test file on one worker, so a module fixture
# (a smoke training shared by several tests) is built once; files go out in name order, because xdist's
# default (most tests first) leaves the few-test, slow training files for last (644 s against 565 s here).
# Extra arguments go to pytest: -n 0 runs serially.
exec .venv/bin/python -m pytest -q -n auto --maxprocesses 8 --dist loadscope --no-loadscope-reorder "$@"
