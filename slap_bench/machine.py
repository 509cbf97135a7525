"""What a record says about the machine and the software it ran on (results provenance and certificates).

Training on the CPU is deterministic given its seeds on one machine, but float results can differ between
processors (torch and MKL pick their kernels by the CPU's instruction set), so a record names the processor
and torch's CPU kernel set, not only the architecture.
"""

from __future__ import annotations

import os
import platform
from importlib import metadata
from pathlib import Path
from typing import Any


def package_versions(names: tuple[str, ...]) -> dict[str, str | None]:
    """Installed version of each distribution in ``names`` (None where it is not installed)."""
    versions: dict[str, str | None] = {}
    for name in names:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return versions


def processor_name(cpuinfo: Path = Path("/proc/cpuinfo")) -> str | None:
    """The CPU's model name: ``platform.processor()``, else the first ``model name`` of ``cpuinfo`` (Linux,
    where ``platform.processor()`` is empty), else None."""
    name = platform.processor().strip()
    if name:
        return name
    try:
        for line in cpuinfo.read_text(errors="replace").splitlines():
            key, _, value = line.partition(":")
            if key.strip() == "model name" and value.strip():
                return value.strip()
    except OSError:
        pass
    return None


def cpu_cores() -> int | None:
    """Cores this process may run on (its affinity), else the machine's count."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count()


def hardware() -> dict[str, Any]:
    """The ``Hardware`` record (:class:`slap_bench.leaderboard.schema.Hardware`) of this machine: architecture,
    processor, cores, OS, torch's CPU kernel set (``DEFAULT``, ``AVX2``, ``AVX512``, ...) and the GPU torch
    sees (None on a CPU-only install)."""
    import torch

    gpu = torch.cuda.get_device_name(0) if torch.cuda.is_available() else None
    return {
        "machine": platform.machine() or None, "processor": processor_name(), "cpu_cores": cpu_cores(),
        "system": platform.system() or None, "gpu": gpu, "cpu_capability": torch.backends.cpu.get_cpu_capability(),
    }


def cuda_missing() -> str | None:
    """Why torch cannot use a CUDA GPU here (None if it can): a CPU-only torch build (what
    ``scripts/setup.sh`` installs where the package index serves the CPU wheel), or no device it can see."""
    import torch

    if torch.cuda.is_available():
        return None
    if torch.version.cuda is None:
        return (f"torch {torch.__version__} is a CPU-only build; on a machine with an NVIDIA GPU install a CUDA "
                "build of the same version (e.g. from https://download.pytorch.org/whl/)")
    return f"torch {torch.__version__} (CUDA {torch.version.cuda}) sees no CUDA device"
