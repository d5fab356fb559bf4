from glob import glob

from setuptools import find_packages, setup

package_name = 'eha_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml') + glob('config/*.xml')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='EHA FTC maintainers',
    maintainer_email='eha-ftc@example.com',
    description=('Bringup, scenarios, in-process engine, MCAP recording, scoring, figures and '
                 'replay for the EHA fault-tolerant control reference.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'recorder_node = eha_bringup.recorder_node:main',
            'eha = eha_bringup.cli:main',
            'eha_system = eha_bringup.composed:main',
        ],
    },
)
