from setuptools import find_packages, setup

package_name = 'pr_robot_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    package_data={package_name: ['fastdds_announce.xml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools', 'numpy', 'matplotlib', 'mcap', 'mcap-ros2-support', 'pr_robot_model', 'pr_robot_runtime', 'pr_robot_sim', 'pr_robot_planner', 'pr_robot_control', 'pr_robot_bag'],
    extras_require={'test': ['pytest']},
    zip_safe=True,
    maintainer='pr_robot developers',
    maintainer_email='pr-robot@example.invalid',
    license='Apache-2.0',
    description='The pr-robot command: simulate, sweep, plan, run, launch (the process graph and its per-run parameter files) and the bag verbs, with the run plots.',
    entry_points={'console_scripts': ['pr-robot = pr_robot_bringup.cli:main',
                                     'pr_container = pr_robot_bringup.container:main']},
)
