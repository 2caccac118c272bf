"""The Dockerfile lints clean and installs exactly the pip recipe ./l2f uses."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
DOCKERFILE = ROOT / "docker" / "Dockerfile"


def test_dockerfile_passes_hadolint():
    out = subprocess.run(
        [str(Path(sys.executable).parent / "hadolint"), str(DOCKERFILE)],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stdout + out.stderr


def test_dockerfile_uses_the_official_jazzy_image_and_the_pinned_recipe():
    text = DOCKERFILE.read_text()
    assert re.search(r"^FROM ros:jazzy", text, re.M)
    # Same requirement files and the same constraints as ./l2f (which adds the ROS wheels
    # only where no native ROS 2 exists).
    assert "-r requirements/python.txt -c requirements/constraints.txt" in text
    l2f = (ROOT / "l2f").read_text()
    assert '"$REQ/python.txt"' in l2f and '"$REQ/constraints.txt"' in l2f


def test_constraints_pin_every_requirement_exactly():
    pins = {}
    for line in (ROOT / "requirements" / "constraints.txt").read_text().splitlines():
        line = line.split("#")[0].strip()
        if line:
            name, _, version = line.partition("==")
            assert version, f"constraints.txt line {line!r} is not an exact pin"
            pins[name.lower().replace("_", "-")] = version
    for req in ("python.txt", "dev.txt", "ros-jazzy-pypi.txt"):
        for line in (ROOT / "requirements" / req).read_text().splitlines():
            name = re.split(r"[\[=<>; ]", line.split("#")[0].strip())[0]
            if name:
                assert name.lower().replace("_", "-") in pins, f"{req}: {name} is not pinned"
    assert pins["torch"] == "2.13.0"


def test_compose_runs_one_container_per_uas_and_the_service():
    compose = yaml.safe_load((ROOT / "docker" / "compose.yaml").read_text())
    services = compose["services"]
    assert "conflict-resolution" in services
    assert sum(name.startswith("uas-") for name in services) >= 2
    for name, svc in services.items():
        assert "ros2 run" in svc["command"], name
