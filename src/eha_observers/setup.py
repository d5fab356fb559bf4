from glob import glob

from setuptools import find_packages, setup

package_name = 'eha_observers'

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
    description=('Nonlinear disturbance observers of Phan and Ahn 2022: mismatched (eq. 13) and '
                 'matched (eq. 20), as a numpy core and rclpy nodes.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'mismatched_observer_node = eha_observers.mismatched_observer_node:main',
            'matched_observer_node = eha_observers.matched_observer_node:main',
            'fault_monitor_node = eha_observers.fault_monitor_node:main',
        ],
    },
)
