"""The team of team.launch.xml as a Python launch file: ros2 launch aeroswarm team.launch.py"""
from launch import LaunchDescription
from launch_ros.actions import Node


def generate_launch_description():
    return LaunchDescription([
        Node(package="aeroswarm", executable="aeroswarm_node", name="vehicles", namespace="team_a",
             arguments=["ros2", "sim", "--drones", "3"]),
        Node(package="aeroswarm", executable="aeroswarm_node", name="team_control", namespace="team_a",
             arguments=["ros2", "control", "--drones", "3", "--run-for", "120"],
             parameters=[{"rate": 20.0, "use_sim_time": True}],
             remappings=[("formation_command", "cmd")]),
    ])
