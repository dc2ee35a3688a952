"""Build description of the ``bifmorph_nodes`` ament_python package.

``CONSOLE_SCRIPTS`` is the single list of executables; each one is installed
to ``lib/bifmorph_nodes`` (see ``setup.cfg``) so that
``ros2 run bifmorph_nodes <name>`` finds it. ``tests/test_install_layout.py``
reads this list, so add a node here and nowhere else.
"""

from glob import glob

from setuptools import find_packages, setup

PACKAGE_NAME = 'bifmorph_nodes'

CONSOLE_SCRIPTS = [
    'bifmorph = bifmorph_nodes.cli:main',
    'recorder = bifmorph_nodes.nodes.recorder:main',
    'replay = bifmorph_nodes.nodes.replay:main',
    'plant = bifmorph_nodes.nodes.plant:main',
    'controller = bifmorph_nodes.nodes.controller:main',
    'scheduler = bifmorph_nodes.nodes.scheduler:main',
    'detector = bifmorph_nodes.nodes.detector:main',
    'monitor = bifmorph_nodes.nodes.monitor:main',
]

setup(
    name=PACKAGE_NAME,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'tests', 'tests.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE_NAME}']),
        (f'share/{PACKAGE_NAME}', ['package.xml']),
        (f'share/{PACKAGE_NAME}/launch', sorted(glob('launch/*.py'))),
        (f'share/{PACKAGE_NAME}/config', sorted(glob('config/*.yaml') + glob('config/*.xml'))),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='bifmorph developers',
    maintainer_email='bifmorph@example.com',
    description='Nodes of bifmorph: damage detection from a feedback-driven Hopf bifurcation',
    license='Apache-2.0',
    entry_points={
        'console_scripts': CONSOLE_SCRIPTS,
    },
)
