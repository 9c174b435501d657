from setuptools import find_packages, setup

package_name = 'pr_robot_planner'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools', 'numpy', 'scipy', 'numba', 'pr_robot_model', 'pr_robot_runtime'],
    extras_require={'test': ['pytest']},
    zip_safe=True,
    maintainer='pr_robot developers',
    maintainer_email='pr-robot@example.invalid',
    license='Apache-2.0',
    description='Sech trajectory (eq. 4-7), cost k (eq. 8), differential-evolution, re-planning and direct planners, and the planner node pr_planner.',
    entry_points={'console_scripts': ['pr_planner = pr_robot_planner.planner_node:main']},
)
