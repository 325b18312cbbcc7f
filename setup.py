"""ament_python build of softarm_control (works with colcon and with pip)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'softarm_control'

# Node executables land in lib/softarm_control so that `ros2 run softarm_control <name>` works.
NODES = {
    'softarm_sim': 'softarm_sim.sim_node:main',
    'servo_bridge': 'softarm_control.servo_bridge_node:main',
    'camera': 'softarm_control.camera_node:main',
    'target_detector': 'softarm_control.target_detector_node:main',
    'sofm_controller': 'softarm_control.sofm_controller_node:main',
    'cerebellar_corrector': 'softarm_control.cerebellar_corrector_node:main',
    'experiment': 'softarm_control.experiment_node:main',
    'bag_record': 'softarm_control.bag_record_node:main',
    'bag_replay': 'softarm_control.bag_replay_node:main',
    # Offline work: one command with subcommands.
    'softarm': 'softarm_control.cli:main',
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
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='softarm_control developers',
    maintainer_email='softarm@example.org',
    description='Visuo-motor control of pneumatic muscle arms with self-organizing maps.',
    license='Apache-2.0',
    entry_points={'console_scripts': [f'{name} = {target}' for name, target in NODES.items()]},
)
