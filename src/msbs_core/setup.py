"""msbs_core: the ROS-free physics and control core. Installs with colcon (ament_python) or pip -e."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'msbs_core'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/config', glob('../../config/*.yaml')),
    ],
    python_requires='>=3.11',
    install_requires=[
        'numpy==2.4.6',
        'scipy==1.17.1',
        'PyYAML==6.0.4',
        'matplotlib==3.11.2',
        'dask[distributed]==2026.8.0',
        'numba==0.68.1',  # the compiled closed loop (msbs_core.kernel); without it the Python reference runs
        'llvmlite==0.50.0',  # msbs design sweep --scheduler (a Dask cluster)
    ],
    zip_safe=True,
    maintainer='MSBS simulator developers',
    maintainer_email='msbs-sim@example.org',
    description='Physics and control core of the MSBS simulator (no ROS).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'msbs_model = msbs_core.cli.main:model_main',
        ],
        # control-law plugins factory(cfg, spec) (msbs_core.control.registry): the controller node loads one by name
        'msbs.controllers': [
            'pd = msbs_core.sim.builders:build_controller',
            'lqr = msbs_core.sim.builders:build_lqr_controller',
        ],
    },
)
