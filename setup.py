# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""ament_python set-up of primary_controller (executables go to lib/primary_controller)."""
from glob import glob

from setuptools import find_packages, setup

package_name = 'primary_controller'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml', 'README.md']),
        ('share/' + package_name + '/config', sorted(glob('config/*'))),
        ('share/' + package_name + '/launch', sorted(glob('launch/*.launch.py'))),
        ('share/' + package_name + '/docs', ['docs/foxglove_layout.json']),
    ],
    install_requires=['setuptools', 'numpy'],
    zip_safe=True,
    maintainer='primary_controller maintainers',
    maintainer_email='primary-controller@users.noreply.github.com',
    description='Primary-controller torques of serial robot arms (Badoiu), streamed over ROS 2.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'controller_node = primary_controller.ros.entry_points:controller_node',
            'plan_trajectory = primary_controller.ros.entry_points:plan_trajectory',
            'recorder_node = primary_controller.ros.entry_points:recorder_node',
            'plant_node = primary_controller.ros.entry_points:plant_node',
            'recover = primary_controller.recording.recover:main',
            'compare_run = primary_controller.review.compare_run:main',
            'paper_demo = primary_controller.review.paper_demo:main',
            'size_motors = primary_controller.review.size_motors:main',
        ],
    },
)
