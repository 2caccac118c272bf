"""The colcon workspace as ros2 run sees it, and the cores importable without ROS."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SRC = ROOT / "ros2_ws" / "src"
PYTHON_PACKAGES = ("l2f_core", "l2f_planner", "l2f_deconflict", "l2f_sim")


def _console_scripts(package: str) -> list[str]:
    """Executable names declared in a package's setup.py entry_points."""
    tree = ast.parse((SRC / package / "setup.py").read_text())
    names = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and " = " in node.value:
            names.append(node.value.split(" = ")[0].strip())
    return names


@pytest.mark.parametrize("package", PYTHON_PACKAGES)
def test_executables_resolve_through_the_ament_index(package):
    """ros2 run PKG EXE looks in <ament prefix of PKG>/lib/PKG/EXE: every entry point is there."""
    from ament_index_python.packages import get_package_prefix, get_package_share_directory

    prefix = Path(get_package_prefix(package))
    assert (Path(get_package_share_directory(package)) / "package.xml").is_file()
    for exe in _console_scripts(package):
        path = prefix / "lib" / package / exe
        assert path.is_file() and os.access(path, os.X_OK), f"{package} {exe}: {path}"
        assert path.read_text().startswith("#!"), f"{path} has no interpreter line"


def test_every_package_declares_its_nodes():
    expected = {
        "l2f_planner": {"planner_node"},
        "l2f_deconflict": {"conflict_resolution_server", "trajectory_broadcast_node"},
    }
    for package, exes in expected.items():
        assert exes <= set(_console_scripts(package))


def test_interfaces_are_generated():
    from l2f_interfaces.msg import Event, LookAhead, SeparationFace
    from l2f_interfaces.srv import ResolveConflict

    from l2f_core.geometry import Face

    msg = LookAhead(uas_id=7, rho=0.05)
    assert (msg.uas_id, msg.rho) == (7, 0.05)
    # The message constants and the core enum must agree face by face.
    for face in Face:
        assert getattr(SeparationFace, face.name) == int(face)
    assert Event.LEVEL_ERROR > Event.LEVEL_WARN > Event.LEVEL_INFO
    assert hasattr(ResolveConflict.Response(), "decisions")


def _core_modules(package: str) -> list[str]:
    pkg_dir = SRC / package / package
    mods = []
    for path in sorted(pkg_dir.rglob("*.py")):
        rel = path.relative_to(pkg_dir.parent).with_suffix("")
        parts = rel.parts
        private = path.name.startswith("_") and path.name != "__init__.py"
        if "nodes" in parts or "ros" in parts or private:
            continue
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if package == "l2f_sim" and parts[-1] == "launcher":
            continue  # uses ament_index_python to resolve executables, not rclpy
        mods.append(".".join(parts))
    return mods


@pytest.mark.parametrize("package", PYTHON_PACKAGES)
def test_core_modules_import_without_rclpy(package):
    """Every core module imports in a fresh interpreter in which rclpy cannot be imported."""
    modules = _core_modules(package)
    assert len(modules) >= 2, f"{package} has no core modules besides __init__"
    code = (
        "import sys\n"
        "class Block:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.split('.')[0] in ('rclpy', 'rosidl_runtime_py', 'l2f_interfaces'):\n"
        "            raise ImportError('blocked: ' + name)\n"
        "sys.meta_path.insert(0, Block())\n"
        f"for m in {modules!r}:\n"
        "    __import__(m)\n"
        "assert 'rclpy' not in sys.modules\n"
        "print(len(sys.modules))\n"
    )
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        [str(SRC / p) for p in PYTHON_PACKAGES] + [env.get("PYTHONPATH", "")]
    )
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
