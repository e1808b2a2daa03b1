"""A scenario run under `ros2 launch`: the simulator and the scenario driver, as `railgrip run` starts them.

    ros2 launch railgrip sim_drive.launch.py record_path:=/tmp/run.mcap
    ros2 launch railgrip sim_drive.launch.py scenario:=/path/to/my.yaml params_file:=/path/to/extra.yaml

The sim gets the scenario's own parameters, rates, initial state and duration (the same settings
`railgrip run` writes: railgrip_ros.run.params_document) and runs in lock-step at real time: it holds sim
time 0 until the driver's first command, takes the k-th command for the k-th publish period and stops at the
scenario's end, finishing the bag.  `params_file` (optional) is applied on top, later values winning.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

SHARE = get_package_share_directory("railgrip")
LOOKAHEAD = 20  # publish periods of commands the driver keeps ahead of /clock (as `railgrip run`)


def nodes(context):
    from railgrip_core.model.params import NODE_NAME
    from railgrip_core.runs.scenario import load_scenario
    from railgrip_ros.run import params_document

    scenario_file = os.path.abspath(LaunchConfiguration("scenario").perform(context))
    record_path = LaunchConfiguration("record_path").perform(context)
    params_file = LaunchConfiguration("params_file").perform(context)
    settings = params_document(load_scenario(scenario_file), os.path.abspath(record_path) if record_path else "",
                               fast=False, scenario_file=scenario_file)[NODE_NAME]["ros__parameters"]
    # strings stay strings (launch would read "" or a path like "1.0" as YAML)
    settings = {k: ParameterValue(v, value_type=str) if isinstance(v, str) else v for k, v in settings.items()}
    sim = Node(package="railgrip", executable="sim", name=NODE_NAME, output="screen",
               parameters=[settings, *([params_file] if params_file else [])])
    driver = Node(package="railgrip", executable="drive", name="railgrip_drive", output="screen",
                  arguments=[scenario_file, "--use-sim-time", "--lookahead", str(LOOKAHEAD)])
    # ---- ANTI-SLIP NODE (issue 8) ----------------------------------------------------------------------------
    # When the controller lands: the driver publishes the demand on `traction_demand`, the anti-slip node turns
    # it into `torque_cmd`.  Start it here and add it to the list below, e.g.
    #   antislip = Node(package="railgrip", executable="antislip", name="railgrip_antislip", output="screen",
    #                   parameters=[os.path.join(SHARE, "config", "antislip.yaml")])
    # and add "antislip" to ROS_EXECUTABLES in setup.py.  tests/test_launch.py then checks that both exist.
    # ------------------------------------------------------------------------------------------------------------
    return [sim, driver]


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("scenario", default_value=os.path.join(SHARE, "config", "scenarios", "paper_emu.yaml"),
                              description="scenario YAML: model parameters, duration, rates, torque table"),
        DeclareLaunchArgument("record_path", default_value="",
                              description="bag (.mcap) the sim records itself to; empty = no bag"),
        DeclareLaunchArgument("params_file", default_value="",
                              description="ROS 2 parameter file for railgrip_sim applied on top; empty = none"),
        OpaqueFunction(function=nodes),
    ])
