"""config/foxglove/railgrip.json names only topics and fields the node publishes, and its panels are laid out.

The single-axle names come from railgrip_core.bagio.topics.  The vehicle-layout names (issue 7, the BRIEF's shared
contract) are not in topics.py yet, so they are written down here as that contract: for N = 1 the per-axle
prefix is empty, so `adhesion_force` (T0 under the axle [N]) is a top-level Float64 topic beside today's.
"""

from __future__ import annotations

import json

from conftest import REPO
from railgrip_core.bagio.msgdefs import parse_definition
from railgrip_core.bagio.topics import ALL_TOPICS

LAYOUT = REPO / "config" / "foxglove" / "railgrip.json"

# The vehicle layout for N = 1 (contract of issue 7): topic -> type.  Replace by railgrip_core.bagio.topics once
# the layout's names live there.
VEHICLE_LAYOUT_N1 = {
    "adhesion_force": "std_msgs/msg/Float64",
    "vehicle_position": "std_msgs/msg/Float64",
    "joint_states": "sensor_msgs/msg/JointState",
    "traction_demand": "std_msgs/msg/Float64",
    "sensors/vehicle_speed": "std_msgs/msg/Float64",
    "sensors/wheel_speed": "std_msgs/msg/Float64",
}


def published() -> dict[str, str]:
    """Every topic of a single-axle railgrip bag, fully qualified at the root namespace, with its type."""
    return {("/" + name).replace("//", "/"): msgtype for name, msgtype in {**ALL_TOPICS, **VEHICLE_LAYOUT_N1}.items()}


def fields(msgtype: str) -> set[str]:
    """Top-level field names of a message type, from the definitions railgrip writes into its bags."""
    return {field.name for field in parse_definition(msgtype)}


def mosaic_leaves(node) -> list[str]:
    if isinstance(node, str):
        return [node]
    assert set(node) <= {"first", "second", "direction", "splitPercentage"}, node
    return mosaic_leaves(node["first"]) + mosaic_leaves(node["second"])


def test_every_path_is_a_published_topic_and_field():
    layout = json.loads(LAYOUT.read_text())
    topics = published()
    paths = [p["value"] for panel in layout["configById"].values() for p in panel.get("paths", [])]
    assert paths
    for path in paths:
        topic, _, field = path.partition(".")
        assert topic in topics, f"{path}: {topic} is not published ({sorted(topics)})"
        assert field.split(".")[0] in fields(topics[topic]), f"{path}: {topics[topic]} has no field {field!r}"


def test_the_plots_the_readme_promises():
    layout = json.loads(LAYOUT.read_text())
    plotted = {p["value"].partition(".")[0] for panel in layout["configById"].values() for p in panel["paths"]}
    assert {"/wheel_speed", "/vehicle_speed", "/tangential_force", "/adhesion_force", "/slip_velocity",
            "/applied_torque"} <= plotted
    together = [{p["value"] for p in panel["paths"]} for panel in layout["configById"].values()]
    assert {"/tangential_force.data", "/adhesion_force.data"} in together  # T against T0, on one plot


def test_every_panel_is_laid_out_once():
    layout = json.loads(LAYOUT.read_text())
    leaves = mosaic_leaves(layout["layout"])
    assert sorted(leaves) == sorted(layout["configById"]) and len(set(leaves)) == len(leaves)
    assert all(panel_id.startswith("Plot!") for panel_id in leaves)
