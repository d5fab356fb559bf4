from glob import glob

from setuptools import find_packages, setup

package_name = 'eha_controller'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='EHA FTC maintainers',
    maintainer_email='eha-ftc@example.com',
    description=('Position loop (NTSMC, eq. 11/15, Remark 3), actor-critic force loop (eq. 31-34) '
                 'and the DBC/BSMCDO baselines, as a numpy core and rclpy nodes.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'position_loop_node = eha_controller.position_loop_node:main',
            'force_loop_node = eha_controller.force_loop_node:main',
        ],
    },
)
