"""Each package's package.xml declares what its modules import, and nothing it does not.

A native install resolves a package's dependencies from package.xml (rosdep); the
Python-only ones come from requirements/python.txt. An import that neither covers works
here (the venv has everything) and fails on a native install.
"""

import ast
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "ros2_ws" / "src"
PACKAGES = ("l2f_core", "l2f_planner", "l2f_deconflict", "l2f_sim")

ROSDEP_KEYS = {
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "yaml": "python3-yaml",
    "matplotlib": "python3-matplotlib",
    "mpl_toolkits": "python3-matplotlib",
    "tqdm": "python3-tqdm",
    "cryptography": "python3-cryptography",
}
"""Third-party modules with a rosdep key: package.xml declares the key."""
PIP_ONLY = {
    "casadi": "casadi",
    "torch": "torch",
    "osqp": "osqp",
    "highspy": "highspy",
    "pybullet": "pybullet",
    "rosbags": "rosbags",
    "rvo23d": "jt-pyrvo23d",
}
"""Third-party modules without a rosdep key: requirements/python.txt lists the wheel."""
ROS_PACKAGES = re.compile(
    r"^(rclpy|ament_index_python|builtin_interfaces|\w+_msgs|\w+_interfaces|l2f_\w+)$"
)
"""Modules that are ROS packages: package.xml declares them by name."""


def _imports(package: str) -> set[str]:
    """Top-level modules imported by the package's modules (not its tests)."""
    found = set()
    for path in (SRC / package / package).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                found |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                found.add(node.module.split(".")[0])
    return {m for m in found if m not in sys.stdlib_module_names and m != package}


def _declared(package: str, tags=("depend", "exec_depend")) -> set[str]:
    root = ET.parse(SRC / package / "package.xml").getroot()
    return {e.text.strip() for tag in tags for e in root.iter(tag)}


def _requirements() -> set[str]:
    lines = (ROOT / "requirements" / "python.txt").read_text().splitlines()
    return {x.split("#")[0].strip().lower() for x in lines if x.split("#")[0].strip()}


@pytest.mark.parametrize("package", PACKAGES)
def test_every_import_is_declared_in_package_xml_or_requirements(package):
    declared, wheels = _declared(package), _requirements()
    missing = []
    for module in sorted(_imports(package)):
        if module in ROSDEP_KEYS:
            ok = ROSDEP_KEYS[module] in declared
            want = f"<exec_depend>{ROSDEP_KEYS[module]}</exec_depend>"
        elif module in PIP_ONLY:
            ok = PIP_ONLY[module] in wheels
            want = f"{PIP_ONLY[module]} in requirements/python.txt"
        elif ROS_PACKAGES.match(module):
            ok = module in declared
            want = f"<exec_depend>{module}</exec_depend>"
        else:
            ok, want = False, "an entry in ROSDEP_KEYS or PIP_ONLY of this test"
        if not ok:
            missing.append(f"{module}: {want}")
    assert not missing, f"{package} imports what it does not declare:\n" + "\n".join(missing)


@pytest.mark.parametrize("package", PACKAGES)
def test_package_xml_declares_no_python_or_l2f_dependency_it_does_not_import(package):
    imported = _imports(package)
    keys = {ROSDEP_KEYS[m] for m in imported if m in ROSDEP_KEYS}
    unused = sorted(
        d
        for d in _declared(package)
        if (d.startswith("python3-") and d not in keys)
        or (d.startswith("l2f_") and d != "l2f_interfaces" and d not in imported)
    )
    assert not unused, f"{package}/package.xml declares what it never imports: {unused}"
