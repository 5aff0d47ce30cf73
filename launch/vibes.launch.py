"""Launch the vibes_ros node graph on a robot: ``ros2 launch vibes_ros vibes.launch.py``.

Arguments: ``config:=FILE`` (ROS parameter file, default the package's config/vibes.yaml),
``player:=true`` to also start the bag player, ``local_transport:=false`` to keep the
environment's Fast DDS settings instead of config/fastdds_local.xml (shared memory for data,
UDP on 127.0.0.1, synchronous publishing, malloc reusing message buffers, one OpenBLAS
thread). Without ros2 launch, ``vibes launch`` starts the same nodes with the same file.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, SetEnvironmentVariable
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from vibes_ros.nodes.graph import DEFAULT_NODES, NODE_ENVIRONMENT, NODES


def generate_launch_description():
    """Declare the arguments and one Node action per graph node."""
    share = get_package_share_directory('vibes_ros')
    default_config = os.path.join(share, 'config', 'vibes.yaml')
    config = LaunchConfiguration('config')
    local = IfCondition(LaunchConfiguration('local_transport'))
    actions = [
        DeclareLaunchArgument('config', default_value=default_config,
                              description='ROS parameter file for every node'),
        DeclareLaunchArgument('player', default_value='false',
                              description='also start vibes_player (bag replay)'),
        DeclareLaunchArgument('local_transport', default_value='true',
                              description='use config/fastdds_local.xml (shared memory)'),
        SetEnvironmentVariable('FASTRTPS_DEFAULT_PROFILES_FILE',
                               os.path.join(share, 'config', 'fastdds_local.xml'),
                               condition=local),
        SetEnvironmentVariable('RMW_FASTRTPS_PUBLICATION_MODE', 'SYNCHRONOUS', condition=local),
    ]
    actions += [SetEnvironmentVariable(name, value, condition=local)
                for name, value in NODE_ENVIRONMENT.items()]
    for node in NODES:
        condition = None if node.name in DEFAULT_NODES else IfCondition(
            LaunchConfiguration('player'))
        actions.append(Node(
            package='vibes_ros', executable=node.executable, name=node.name,
            parameters=[config], output='screen', emulate_tty=True, condition=condition))
    return LaunchDescription(actions)
