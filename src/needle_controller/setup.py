from setuptools import find_packages, setup

package_name = 'needle_controller'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='needle-steering maintainers',
    maintainer_email='maintainers@needle-steering.invalid',
    description=(
        'Switchable needle-steering control laws: Fallahi four-mode '
        'PWM sliding mode, Rucker sliding mode, baselines.'
    ),
    license='Apache-2.0',
    python_requires='>=3.11',
    entry_points={
        'console_scripts': [
            'controller_node = needle_controller.controller_node:main',
        ],
    },
)
