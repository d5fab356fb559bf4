from setuptools import find_packages, setup

package_name = 'eha_analysis'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='EHA FTC maintainers',
    maintainer_email='eha-ftc@example.com',
    description=('Offline analysis of recorded EHA runs: bag I/O, scoring, figures and '
                 'reports; imports no ROS Python package.'),
    license='Apache-2.0',
)
