"""The BlueOS extension image: its Dockerfile's labels, its seed config, and (with a docker engine)
the image itself."""

from __future__ import annotations

import json
import shlex
import shutil
import subprocess
import uuid
from pathlib import Path

import pytest

import service
from service.config.daemon_config import load_service_config

REPO = Path(__file__).resolve().parents[2]
DOCKERFILE = REPO / "Dockerfile"
CONFIG_DIR = REPO / "config"
BIND = "/usr/blueos/extensions/rov-thrust-allocator:/config:rw"
SEED_FILES = ("bluerov2.yaml", "bluerov2_heavy.yaml", "t200-performance-10-20V.csv")


def dockerfile_instructions(text: str) -> list[tuple[str, str]]:
    """(instruction, arguments) per logical line, continuations joined; heredoc bodies skipped."""
    out: list[tuple[str, str]] = []
    lines = iter(text.replace("\\\n", "").splitlines())
    for line in lines:
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        instruction, _, args = stripped.partition(" ")
        out.append((instruction.upper(), args))
        if "<<'" in args or "<<\"" in args:
            marker = args.split("<<", 1)[1].split()[0].strip("'\"")
            for body in lines:
                if body.strip() == marker:
                    break
    return out


def labels(text: str) -> dict[str, str]:
    found: dict[str, str] = {}
    for instruction, args in dockerfile_instructions(text):
        if instruction == "LABEL":
            for word in shlex.split(args):
                key, _, value = word.partition("=")
                found[key] = value
    return found


def test_labels_carry_what_a_blueos_extension_needs() -> None:
    found = labels(DOCKERFILE.read_text())
    assert found["version"] == service.__version__  # a release bump cannot forget the image
    permissions = json.loads(found["permissions"])
    host = permissions["HostConfig"]
    assert host["NetworkMode"] == "host"  # MAVLink through the host's loopback
    assert BIND in host["Binds"]
    assert found["type"] in ("device-integration", "example", "tool", "other")
    assert found["description"]
    assert json.loads(found["authors"])[0]["name"]
    assert set(json.loads(found["company"])) >= {"name", "about", "email"}
    tags = json.loads(found["tags"])
    assert 0 < len(tags) <= 10 and all(t.replace("-", "").isalnum() and t == t.lower()
                                       for t in tags)


def test_the_daemon_is_the_start_command_with_config_on_the_volume() -> None:
    instructions = dockerfile_instructions(DOCKERFILE.read_text())
    # installed from the runtime lock, then the wheel without resolving again
    runs = [args for kind, args in instructions if kind == "RUN"]
    assert any("-r /tmp/requirements.lock" in r for r in runs)
    assert any("--no-deps /tmp/wheels/" in r for r in runs)
    assert all(args.startswith("python:3.11-slim") for kind, args in instructions if kind == "FROM")
    cmd = json.loads(dict(instructions)["CMD"])
    assert cmd[:4] == ["rovalloc", "run", "--config", "/config/daemon.yaml"]
    assert cmd[cmd.index("--param-file") + 1].startswith("/config/")
    assert json.loads(dict(instructions)["VOLUME"]) == ["/config"]
    # the bind of the permissions label is the volume the command reads
    assert BIND.split(":")[1] == "/config"


def test_seed_config_loads_as_the_image_lays_it_out(tmp_path: Path) -> None:
    for name in SEED_FILES:
        shutil.copy(CONFIG_DIR / name, tmp_path)
    shutil.copy(CONFIG_DIR / "daemon-blueos.yaml", tmp_path / "daemon.yaml")
    config = load_service_config(tmp_path / "daemon.yaml")
    # one socket for both ends, on the loopback that BlueOS's router endpoint sends to
    assert config.links.gcs == config.links.autopilot == "udpin:127.0.0.1:14560"
    text = DOCKERFILE.read_text()
    for name in SEED_FILES:
        assert f"config/{name}" in text
    assert "COPY config/daemon-blueos.yaml /opt/rov-thrust-allocator/config/daemon.yaml" in text


def _docker_engine() -> str | None:
    """Why the image cannot be built here, or None when a docker engine answers."""
    if shutil.which("docker") is None:
        return "no docker client installed"
    probe = subprocess.run(["docker", "info"], capture_output=True, text=True, timeout=30,
                           check=False)
    if probe.returncode != 0:
        reason = (probe.stderr.strip().splitlines() or ["no answer"])[-1]
        return f"no docker engine reachable (docker info: {reason})"
    return None


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_image_builds_and_runs_the_daemon_as_rovalloc(tmp_path: Path) -> None:
    reason = _docker_engine()
    if reason is not None:
        pytest.skip(f"cannot build the BlueOS image: {reason}")
    tag = f"rov-thrust-allocator-test:{uuid.uuid4().hex[:12]}"
    build = subprocess.run(["docker", "build", "-t", tag, str(REPO)], capture_output=True,
                           text=True, timeout=1700, check=False)
    assert build.returncode == 0, build.stderr[-4000:]
    try:
        inspect = subprocess.run(["docker", "image", "inspect", tag], capture_output=True,
                                 text=True, timeout=60, check=True)
        image_labels = json.loads(inspect.stdout)[0]["Config"]["Labels"]
        assert image_labels == {**image_labels, **labels(DOCKERFILE.read_text())}
        assert json.loads(image_labels["permissions"])["HostConfig"]["NetworkMode"] == "host"
        run = subprocess.run(
            ["docker", "run", "--rm", "-v", f"{tmp_path}:/config", tag, "sh", "-c",
             "id -u && rovalloc --version"],
            capture_output=True, text=True, timeout=120, check=False)
        assert run.returncode == 0, run.stderr
        uid, version = run.stdout.split("\n")[:2]
        assert uid == "1000" and version == f"rovalloc {service.__version__}"
        assert (tmp_path / "daemon.yaml").read_text() == \
            (CONFIG_DIR / "daemon-blueos.yaml").read_text()
    finally:
        subprocess.run(["docker", "image", "rm", "-f", tag], capture_output=True, timeout=120,
                       check=False)


def test_the_daemon_gets_cpu_precedence_without_real_time_privileges() -> None:
    host = json.loads(labels(DOCKERFILE.read_text())["permissions"])["HostConfig"]
    assert host["CpuShares"] >= 4 * 1024  # a default container has 1024 (docs/robustness.md)
    # SYS_NICE would also grant real-time scheduling; privileged everything
    assert "CapAdd" not in host and not host.get("Privileged", False)
