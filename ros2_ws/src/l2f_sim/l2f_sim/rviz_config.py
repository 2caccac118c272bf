"""An RViz 2 configuration for a run: every UAS' planned and flown paths, and the markers.

:func:`rviz_config` lists, in the visualisation node's frame (``map``, ENU): the marker
array ``/l2f/markers`` (robustness tubes, mission regions, conflicts) and, for every UAS in
its own colour, ``/uas_<id>/path/planned`` and ``/uas_<id>/path/flown``. Each display
subscribes with a QoS the visualisation node's publisher serves: a reliable subscription
gets nothing from a best-effort publisher, a transient-local one nothing from a volatile
one. ``./l2f sim`` writes it as ``DIR/l2f.rviz``; ``rviz2 -d DIR/l2f.rviz`` shows the run
as it flies, or as ``./l2f bag replay DIR/bag`` plays it back.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import yaml

from l2f_sim.visual import uas_colour

TOPIC_QOS = {
    "planned": ("Reliable", "Transient Local"),  # latched: the plan, sent once
    "flown": ("Best Effort", "Volatile"),
    "markers": ("Reliable", "Volatile"),
}
"""Display kind -> (reliability, durability) of its subscription, as RViz names them."""


def _topic(name: str, kind: str, depth: int = 1) -> dict:
    reliability, durability = TOPIC_QOS[kind]
    return {
        "Depth": depth,
        "Durability Policy": durability,
        "History Policy": "Keep Last",
        "Reliability Policy": reliability,
        "Value": name,
    }


def _rgb(uas_id: int) -> str:
    return "; ".join(str(round(255 * c)) for c in uas_colour(uas_id)[:3])


def _path_display(uas_id: int, kind: str) -> dict:
    planned = kind == "planned"
    return {
        "Alpha": 0.5 if planned else 1.0,
        "Buffer Length": 1,
        "Class": "rviz_default_plugins/Path",
        "Color": _rgb(uas_id),
        "Enabled": True,
        # the plan thin, the flown path a 2 cm ribbon over it
        "Line Style": "Lines" if planned else "Billboards",
        "Line Width": 0.02,
        "Name": f"uas_{uas_id} {kind}",
        "Pose Style": "None",
        "Topic": _topic(f"/uas_{int(uas_id)}/path/{kind}", kind),
        "Value": True,
    }


def rviz_config(uas_ids: Sequence[int], frame_id: str = "map") -> dict:
    """The RViz 2 configuration document of a run flying ``uas_ids``."""
    ids = [int(u) for u in uas_ids]
    if not ids or min(ids) <= 0 or len(set(ids)) != len(ids):
        raise ValueError(f"uas_ids must be distinct positive ids, got {list(uas_ids)}")
    displays = [
        {
            "Class": "rviz_default_plugins/Grid",
            "Enabled": True,
            "Name": "Grid",
            "Cell Size": 0.5,
            "Plane Cell Count": 20,
            "Reference Frame": "<Fixed Frame>",
            "Value": True,
        },
        {
            "Class": "rviz_default_plugins/MarkerArray",
            "Enabled": True,
            "Name": "tubes, regions, conflicts",
            "Namespaces": {},
            "Topic": _topic("/l2f/markers", "markers", depth=5),
            "Value": True,
        },
    ]
    displays += [_path_display(u, kind) for u in ids for kind in ("planned", "flown")]
    return {
        "Panels": [{"Class": "rviz_common/Displays", "Name": "Displays"}],
        "Visualization Manager": {
            "Class": "",
            "Displays": displays,
            "Enabled": True,
            "Global Options": {
                "Background Color": "48; 48; 48",
                "Fixed Frame": frame_id,
                "Frame Rate": 30,
            },
            "Name": "root",
            "Tools": [
                {"Class": "rviz_default_plugins/Interact"},
                {"Class": "rviz_default_plugins/MoveCamera"},
            ],
            "Value": True,
            "Views": {
                "Current": {
                    "Class": "rviz_default_plugins/Orbit",
                    "Distance": 7.0,
                    "Focal Point": {"X": 0.0, "Y": 0.0, "Z": 1.0},
                    "Name": "Current View",
                    "Pitch": 0.7,
                    "Target Frame": "<Fixed Frame>",
                    "Yaw": 0.8,
                },
                "Saved": None,
            },
        },
    }


def write_rviz_config(path: Path, uas_ids: Sequence[int], frame_id: str = "map") -> None:
    """Write :func:`rviz_config` to ``path`` (``.rviz``, YAML)."""
    text = yaml.safe_dump(rviz_config(uas_ids, frame_id), sort_keys=False)
    Path(path).write_text(text)
