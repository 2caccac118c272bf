"""Location of the vehicle description files shipped with l2f_sim."""

from __future__ import annotations

import sys
from pathlib import Path

CF2X_URDF = "cf2x.urdf"
"""File name of the Crazyflie 2.x (X configuration) URDF."""


def urdf_path(name: str = CF2X_URDF) -> Path:
    """Path of a shipped URDF, in a source checkout or an installed (colcon) workspace.

    Looks in the package's ``urdf/`` folder beside the sources, then in the ament share
    directory (``share/l2f_sim/urdf``) of the install prefix.

    Raises
    ------
    FileNotFoundError
        If the file is in none of those places.
    """
    candidates = [Path(__file__).resolve().parents[1] / "urdf" / name]
    try:  # ament_index_python is plain Python (no rclpy); present on ROS installs only
        from ament_index_python.packages import get_package_share_directory

        candidates.append(Path(get_package_share_directory("l2f_sim")) / "urdf" / name)
    except Exception:  # noqa: BLE001 -- not installed, or package not in the index
        pass
    candidates.append(Path(sys.prefix) / "share" / "l2f_sim" / "urdf" / name)
    for path in candidates:
        if path.is_file():
            return path
    raise FileNotFoundError(f"URDF {name!r} not found; looked in {[str(c) for c in candidates]}")
