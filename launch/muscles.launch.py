"""ros2 launch muscle_ros muscles.launch.py [params_file:=FILE]

One muscle node per section of the params file (default: the installed
config/arm_muscles.yaml).  The node list comes from muscle_ros.ros.launcher.plan_launch,
the same pure function ``muscle-ros launch`` runs, so the two cannot drift apart.
"""

from __future__ import annotations

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from muscle_ros.ros.launcher import plan_launch


def _nodes(context, *args, **kwargs):
    plan = plan_launch(LaunchConfiguration("params_file").perform(context))
    # the console script of the module `muscle-ros launch` runs (NodeLaunch.executable); launch_ros
    # adds --ros-args -r __node:=<name> -r __ns:=<namespace> --params-file <file>, as NodeLaunch.argv
    return [Node(package="muscle_ros", executable=n.executable, name=n.name, namespace=n.namespace,
                 parameters=[str(n.params_file)],
                 output="screen", emulate_tty=True)
            for n in plan.nodes]


def generate_launch_description() -> LaunchDescription:
    default = os.path.join(get_package_share_directory("muscle_ros"), "config", "arm_muscles.yaml")
    return LaunchDescription([
        DeclareLaunchArgument("params_file", default_value=default,
                              description="ROS 2 params file, one section per muscle"),
        OpaqueFunction(function=_nodes),
    ])
