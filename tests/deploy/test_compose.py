"""docker-compose.yml stays valid: the services exist, have health checks, and workers hold no DB URL."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]


def _compose() -> dict:
    return yaml.safe_load((ROOT / "docker-compose.yml").read_text())


def test_services_health_checks_and_volumes() -> None:
    doc = _compose()
    services = doc["services"]
    assert {"postgres", "redis", "scheduler", "worker", "api"} <= set(services)
    for name, svc in services.items():
        assert "healthcheck" in svc, f"{name} has no health check"
    assert {"pgdata", "redisdata"} <= set(doc["volumes"])
    assert "ports" not in services["worker"]  # scalable: no fixed host port
    worker_env = services["worker"]["environment"]
    assert set(worker_env) == {"HUSHTUNE_BROKER_URL"}, "workers must hold no database credentials"


def test_docker_compose_config_when_available() -> None:
    if shutil.which("docker") is None:
        pytest.skip("no docker client")
    if subprocess.run(["docker", "compose", "version"], capture_output=True).returncode != 0:
        pytest.skip("docker client without the compose plugin")
    out = subprocess.run(["docker", "compose", "config", "--quiet"], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr


def test_the_image_copies_every_package_the_project_installs() -> None:
    # `pip install .` in the image builds from what was copied; a package left out installs nothing
    # and every process of the image fails at its first import of it.
    import tomllib

    include = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]["find"]
    packages = {p.rstrip("*") for p in include["include"]}
    copied = {
        line.split()[1].rstrip("/")
        for line in (ROOT / "Dockerfile").read_text().splitlines()
        if line.startswith("COPY ")
    }
    assert packages <= copied, f"not copied into the image: {sorted(packages - copied)}"
