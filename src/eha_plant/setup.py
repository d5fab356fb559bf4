from glob import glob

from setuptools import find_packages, setup

package_name = 'eha_plant'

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
    description=('Simulated electro-hydraulic actuator (Phan and Ahn 2022, eq. 1-7) with lumped '
                 'disturbances and an internal-leakage fault (eq. 5-6), as a numpy core and an '
                 'rclpy node.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'plant_node = eha_plant.plant_node:main',
        ],
    },
)
