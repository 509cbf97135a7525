"""Machine provenance: the processor and torch's CPU kernel set are recorded (CPU float results differ
between processors, so a record without them cannot say where it should retrain bit for bit)."""

from __future__ import annotations

import datetime as dt
import platform
from pathlib import Path

import pytest
import torch

from slap_bench import machine
from slap_bench.harness.results import provenance
from slap_bench.leaderboard.schema import Hardware


def test_processor_name_falls_back_to_cpuinfo(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    cpuinfo = tmp_path / "cpuinfo"
    cpuinfo.write_text("processor\t: 0\nvendor_id\t: AuthenticAMD\nmodel name\t: AMD EPYC 7B13\n\n"
                       "processor\t: 1\nmodel name\t: AMD EPYC 7B13\n")
    monkeypatch.setattr(platform, "processor", lambda: "")  # what Linux returns
    assert machine.processor_name(cpuinfo) == "AMD EPYC 7B13"
    assert machine.processor_name(tmp_path / "missing") is None
    monkeypatch.setattr(platform, "processor", lambda: "arm")
    assert machine.processor_name(cpuinfo) == "arm"


def test_provenance_records_processor_and_cpu_capability() -> None:
    record = provenance(["python", "-m", "slap_bench.run"], dt.datetime.now(dt.timezone.utc), 1.0, ("abc", False))
    hardware = Hardware(**record["hardware"])  # the schema accepts it
    assert hardware.cpu_capability == torch.backends.cpu.get_cpu_capability()
    assert hardware.processor == machine.processor_name() and hardware.cpu_cores >= 1
    assert Hardware(machine="x86_64").cpu_capability is None  # older records, without it, stay valid


def test_package_versions_name_missing_packages() -> None:
    versions = machine.package_versions(("torch", "no-such-distribution-xyz"))
    assert torch.__version__.startswith(versions["torch"]) and versions["no-such-distribution-xyz"] is None


def test_cuda_missing_names_a_cpu_only_build(monkeypatch: pytest.MonkeyPatch) -> None:
    from slap_bench.baselines.vec_env import backend_unavailable

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    monkeypatch.setattr(torch.version, "cuda", None)
    assert "is a CPU-only build" in machine.cuda_missing()
    assert "CPU-only build" in backend_unavailable("physx_cuda") and backend_unavailable("physx_cpu") is None
    monkeypatch.setattr(torch.version, "cuda", "12.8")
    assert machine.cuda_missing().endswith("(CUDA 12.8) sees no CUDA device")
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    assert machine.cuda_missing() is None and backend_unavailable("physx_cuda") is None
