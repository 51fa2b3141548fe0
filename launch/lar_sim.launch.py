"""ros2 launch lar_sim lar_sim.launch.py [scenario:=PATH] [clock:=lockstep] [duration:=120] [out:=run.mcap]

The same processes as `lar-sim bringup`: recorder (if out is set), statics server, one winch
controller per tether (three for the shipped scenarios) and the simulator.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, RegisterEventHandler
from launch.conditions import IfCondition
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node


def generate_launch_description():
    default = os.path.join(get_package_share_directory("lar_sim"), "config", "triple_sphere.yaml")
    scenario = LaunchConfiguration("scenario")
    clock = LaunchConfiguration("clock")
    out = LaunchConfiguration("out")
    mode = PythonExpression(["'reactive' if '", clock, "' == 'lockstep' else 'timer'"])
    sim = Node(package="lar_sim", executable="simulator", name="simulator",
               parameters=[scenario, {"clock": clock,
                                      "stop_time": LaunchConfiguration("duration"),
                                      "wait_for_recorder": PythonExpression(["'", out, "' != ''"])}])
    nodes = [
        DeclareLaunchArgument("scenario", default_value=default),
        DeclareLaunchArgument("clock", default_value="lockstep"),
        DeclareLaunchArgument("duration", default_value="0.0"),
        DeclareLaunchArgument("out", default_value=""),
        Node(package="lar_sim", executable="recorder", name="recorder",
             parameters=[scenario, {"output": out, "time_source": "sim"}],
             condition=IfCondition(PythonExpression(["'", out, "' != ''"]))),
        Node(package="lar_sim", executable="statics_server", name="statics_server",
             parameters=[scenario, {"use_sim_time": True}]),
    ]
    for i in (1, 2, 3):
        nodes.append(Node(package="lar_sim", executable="winch_controller", name=f"winch_controller_{i}",
                          parameters=[scenario, {"tether": i, "mode": mode, "use_sim_time": True}]))
    nodes.append(sim)
    nodes.append(RegisterEventHandler(OnProcessExit(target_action=sim,
                                                    on_exit=[EmitEvent(event=Shutdown())])))
    return LaunchDescription(nodes)
