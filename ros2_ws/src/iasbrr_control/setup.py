from setuptools import find_packages, setup

package_name = 'iasbrr_control'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'tests', 'tests.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='IASBRR developers',
    maintainer_email='dev@iasbrr.invalid',
    description='ORFBLs learning system and IHSMC formation controller.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'controller_node = iasbrr_control.controller_node:main',
        ],
    },
)
