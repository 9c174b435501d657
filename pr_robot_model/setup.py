from setuptools import find_packages, setup

package_name = 'pr_robot_model'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        # config/ is the repository's top-level config/ (a symlink here): the one params file
        # and the cases, found by pr_robot_model.params.config_dir() in a colcon install.
        ('share/' + package_name + '/config', ['config/pr_robot.yaml', 'config/cases.yaml']),
    ],
    install_requires=['setuptools', 'numpy', 'pyyaml'],
    extras_require={'test': ['pytest']},
    zip_safe=True,
    maintainer='pr_robot developers',
    maintainer_email='pr-robot@example.invalid',
    license='Apache-2.0',
    description='The PR robot plant (eq. 1-3, 9-10, the one rk4_step) and the parameter schema of the one params file; installs config/ (pr_robot.yaml, cases.yaml). No ROS import.',
    entry_points={'console_scripts': []},
)
