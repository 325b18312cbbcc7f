"""ament_python build of softarm_control (works with colcon and with pip)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'softarm_control'

# Node executables land in lib/softarm_control so that `ros2 run softarm_control <name>` works.
NODES = {
    'softarm_sim': 'softarm_control.nodes.sim:main',
    'servo_bridge': 'softarm_control.nodes.servo_bridge:main',
    'camera': 'softarm_control.nodes.camera:main',
    'target_detector': 'softarm_control.nodes.target_detector:main',
    'sofm_controller': 'softarm_control.nodes.sofm_controller:main',
    'cerebellar_corrector': 'softarm_control.nodes.cerebellar_corrector:main',
    'experiment': 'softarm_control.nodes.experiment:main',
    'bag_record': 'softarm_control.nodes.bag_record:main',
    'bag_replay': 'softarm_control.nodes.bag_replay:main',
    'viewer': 'softarm_control.nodes.viewer:main',
    # Offline work: one command with subcommands.
    'softarm': 'softarm_control.cli.main:main',
}

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    package_data={'softarm_sim': ['models/*.xml']},
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/config', sorted(glob('config/*.yaml') + glob('config/*.xml'))),
        # `ros2 launch softarm_control sim.launch.py` (hardware, demo): the shell scripts' twins
        (f'share/{PACKAGE}/launch', sorted(glob('launch/*.launch.py'))),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='softarm_control developers',
    maintainer_email='softarm@example.org',
    description='Visuo-motor control of pneumatic muscle arms with self-organizing maps.',
    license='Apache-2.0',
    entry_points={'console_scripts': [f'{name} = {target}' for name, target in NODES.items()]},
)
