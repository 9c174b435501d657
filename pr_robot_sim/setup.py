from setuptools import find_packages, setup

package_name = 'pr_robot_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools', 'numpy', 'pyyaml'],
    extras_require={'test': ['pytest']},
    zip_safe=True,
    maintainer='pr_robot developers',
    maintainer_email='pr-robot@example.invalid',
    license='Apache-2.0',
    description='PR underactuated robot: the model (eq. 1-3, 9-10), its integrator and the simulator node.',
    entry_points={'console_scripts': [
        'pr_sim = pr_robot_sim.sim_node:main',
    ]},
)
