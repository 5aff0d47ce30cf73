"""Launch the vibes_ros node graph on a robot: ``ros2 launch vibes_ros vibes.launch.py``.

Arguments: ``config:=FILE`` (ROS parameter file, default the package's config/vibes.yaml),
``player:=true`` to also start the bag player, ``transport:=`` the Fast DDS profile:
``robot`` (default, config/fastdds_robot.xml: shared memory on this host, UDP to other hosts,
discovery as ROS_AUTOMATIC_DISCOVERY_RANGE and ROS_STATIC_PEERS say), ``local``
(config/fastdds_local.xml: nothing beyond loopback, for tests and benchmarks) or ``environment``
(the environment's Fast DDS settings as they are). With ``robot`` and ``local`` the nodes also
publish synchronously, keep message-sized malloc buffers and run one OpenBLAS thread. Without
ros2 launch, ``vibes launch`` starts the same nodes with the same file and the same choices.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, SetEnvironmentVariable
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, NotEqualsSubstitution
from launch_ros.actions import Node

from vibes_ros.nodes.graph import (
    DEFAULT_NODES, DEFAULT_TRANSPORT, NODE_ENVIRONMENT, NODES, TRANSPORTS)


def generate_launch_description():
    """Declare the arguments and one Node action per graph node."""
    share = get_package_share_directory('vibes_ros')
    default_config = os.path.join(share, 'config', 'vibes.yaml')
    config = LaunchConfiguration('config')
    transport = LaunchConfiguration('transport')
    profile = IfCondition(NotEqualsSubstitution(transport, 'environment'))
    actions = [
        DeclareLaunchArgument('config', default_value=default_config,
                              description='ROS parameter file for every node'),
        DeclareLaunchArgument('player', default_value='false',
                              description='also start vibes_player (bag replay)'),
        DeclareLaunchArgument('transport', default_value=DEFAULT_TRANSPORT, choices=TRANSPORTS,
                              description='Fast DDS profile: robot (shared memory and UDP to '
                              'other hosts), local (loopback only) or environment'),
        SetEnvironmentVariable('FASTRTPS_DEFAULT_PROFILES_FILE',
                               [os.path.join(share, 'config', 'fastdds_'), transport, '.xml'],
                               condition=profile),
    ]
    actions += [SetEnvironmentVariable(name, value, condition=profile)
                for name, value in NODE_ENVIRONMENT.items()]
    for node in NODES:
        condition = None if node.name in DEFAULT_NODES else IfCondition(
            LaunchConfiguration('player'))
        actions.append(Node(
            package='vibes_ros', executable=node.executable, name=node.name,
            parameters=[config], output='screen', emulate_tty=True, condition=condition))
    return LaunchDescription(actions)
