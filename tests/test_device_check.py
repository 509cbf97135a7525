"""The prepared device check (``scripts/check_gpu.py``): its CPU fallback passes on every ManiSkill task, and
bad arguments fail clearly. On a machine with CUDA the GPU path is checked too."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "check_gpu.py"


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True, timeout=600)


def test_cpu_fallback_checks_every_task() -> None:
    out = _run("--cpu", "--steps", "10")
    assert out.returncode == 0, out.stdout + out.stderr
    rows = [json.loads(line) for line in out.stdout.splitlines()]
    checked = {(r["task"], r["check"]) for r in rows if "task" in r}
    for task in ("obstacle_tower", "cluttered_drawer", "cleanup_table"):
        for check in ("build_reset", "seeded_tasks", "initial_atoms", "throughput", "batched_skill",
                      "partial_reset", "batched_vec_env", "batched_ppo", "restore_repeatability"):
            assert (task, check) in checked
    assert all(r["steps_per_s"] > 0 for r in rows if r["check"] == "throughput")
    assert rows[-1] == {"check": "done", "ok": True, "failures": []}


def test_bad_env_names_the_choices() -> None:
    out = _run("--cpu", "--env", "obstacle_towr")
    assert out.returncode == 2
    assert "obstacle_towr" in out.stderr and "cluttered_drawer" in out.stderr


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA GPU (physx_cuda)")
def test_gpu_path() -> None:
    out = _run("--num-envs", "16", "--steps", "10")
    assert out.returncode == 0, out.stdout + out.stderr
