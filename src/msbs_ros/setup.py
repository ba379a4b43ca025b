"""msbs_ros: nodes, launch scripts, bag tools and the `msbs` command. Installs with colcon or pip -e."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'msbs_ros'

NODES = {
    # executable name: module with main(args=None); prefixed so a pip install does not put a bare `plant` on PATH
    'msbs_plant': 'msbs_ros.nodes.plant',
    'msbs_laser_sensor': 'msbs_ros.nodes.laser_sensor',
    'msbs_controller': 'msbs_ros.nodes.controller',
    'msbs_amplifier': 'msbs_ros.nodes.amplifier',
    'msbs_experiment_driver': 'msbs_ros.nodes.experiment_driver',
    'msbs_scene': 'msbs_ros.nodes.scene',
    'msbs_live_view': 'msbs_ros.nodes.live_view',
}

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        # the shipped ROS parameter files and the Foxglove layout (launch.graph.share_dir finds them)
        (f'share/{PACKAGE}/config/params', glob('../../config/params/*.yaml')),
        (f'share/{PACKAGE}/config/foxglove', glob('../../config/foxglove/*.json')),
        # the graph's Fast DDS profile (msbs_ros.transport finds it)
        (f'share/{PACKAGE}/config/fastdds', glob('../../config/fastdds/*.xml')),
    ],
    python_requires='>=3.11',
    install_requires=[
        'msbs_core',
        'ros-jazzy-rclpy[fastrtps]==7.1.6',
        'ros-jazzy-common-interfaces==5.3.6',
        'rosbags==0.11.9',
        'mcap==1.6.0',  # the MCAP writer and stream reader of the bag tools
        'zstandard==0.26.0',  # zstd chunk compression (mcap's optional dependency, pinned)
        'lz4==4.4.5',  # lz4 chunk compression
        'foxglove-sdk==0.30.3',  # the live view's WebSocket server
    ],
    extras_require={
        'test': [
            'pytest==9.2.0',
            'pytest-timeout==2.4.0',
            'hypothesis==6.155.2',
            'magpylib==6.3.0',
            'control==0.10.2',  # python-control: the PD margins' cross-check (test/core/test_margins_oracle.py)
            'websockets==17.4',
            'mcap-ros2-support==0.6.0',
            'ruff==0.17.7',
            'colcon-core==0.21.3',
            'colcon-ros==0.5.0',
            'colcon-python-setup-py==0.2.9',
        ],
    },
    zip_safe=True,
    maintainer='MSBS simulator developers',
    maintainer_email='msbs-sim@example.org',
    description='ROS 2 node graph, launch scripts and bag tools of the MSBS simulator.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'msbs = msbs_ros.cli:main',
            *(f'{name} = {module}:main' for name, module in NODES.items()),
        ],
    },
)
