from setuptools import find_packages, setup

package_name = 'pr_robot_control'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools', 'numpy', 'pr_robot_model', 'pr_robot_runtime', 'pr_robot_planner'],
    extras_require={'test': ['pytest']},
    zip_safe=True,
    maintainer='pr_robot developers',
    maintainer_email='pr-robot@example.invalid',
    license='Apache-2.0',
    description='Two-stage controller (eq. 13, 19, 21): laws, stage machine, correction, the offline closed loop and the controller node pr_controller with its MoveTo action.',
    entry_points={'console_scripts': ['pr_controller = pr_robot_control.controller_node:main']},
)
