from glob import glob

from setuptools import find_packages, setup

package_name = 'iasbrr_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'tests', 'tests.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        # Shipped scenarios and the Fast DDS profile (see iasbrr_bringup/dds.py).
        ('share/' + package_name + '/config', sorted(glob('config/*.xml'))),
        ('share/' + package_name + '/config/scenarios', sorted(glob('config/scenarios/*.yaml'))),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='IASBRR developers',
    maintainer_email='dev@iasbrr.invalid',
    description='One run of the IASBRR formation system: scenario loader, in-process reference run, metrics, launcher and node parameters, DDS environment, shipped scenarios and the Fast DDS profile.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
        ],
    },
)
