"""Install vibes_ros: an ament_python package that also installs with pip."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'vibes_ros'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(include=['vibes_ros', 'vibes_ros.*', 'msg_adapters', 'msg_adapters.*']),
    package_data={'msg_adapters': ['msg/*.msg'],
                  'vibes_ros': ['core/metrics/data/*']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml') + glob('config/*.xml')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='vibes_ros maintainers',
    maintainer_email='maintainers@vibes-ros.org',
    description='Vibration-induced event streams for static scenes (ROS 2 Jazzy).',
    license='Apache-2.0',
    python_requires='>=3.10',
    entry_points={
        'console_scripts': [
            'vibes = vibes_ros.cli.main:main',
            'vibes_motor_driver = vibes_ros.nodes.motor_driver:main',
            'vibes_ingest = vibes_ros.nodes.ingest:main',
            'vibes_tracker = vibes_ros.nodes.tracker:main',
            'vibes_compensator = vibes_ros.nodes.compensator:main',
            'vibes_recorder = vibes_ros.nodes.recorder:main',
            'vibes_player = vibes_ros.nodes.player:main',
        ],
    },
)
