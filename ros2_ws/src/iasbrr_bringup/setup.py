# Copyright 2026 IASBRR developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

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
    description=('One run of the IASBRR formation system: scenario loader, in-process '
                 'reference run, metrics, launcher and node parameters, DDS environment, '
                 'shipped scenarios and the Fast DDS profile.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'container = iasbrr_bringup.container:main',
        ],
    },
)
