"""ament_python packaging of fourbar_rig.

The node executables are shipped through ``data_files`` into ``lib/fourbar_rig`` (where
``ros2 run`` looks) and the ``fourbar-rig`` CLI into ``bin``, rather than as console_scripts:
colcon honours setup.cfg's ``install_scripts`` but a pip wheel build does not, so console
scripts would land in ``bin/`` under pip and ``ros2 run`` would find nothing.  data_files
give the same layout under both ``colcon build`` and ``pip install .``.

data_files are copied verbatim, and ``#!/usr/bin/env python3`` runs whichever python3 is
first on PATH (pyenv's, conda's, the system's: "No module named 'fourbar_rig'"). So
``install_data`` below rewrites the first line of each executable it installs to name the
interpreter running the installation, as setuptools' build_scripts does for scripts:
``pip install .`` runs setup.py with the target environment's python (build isolation changes
sys.path, not the interpreter), and colcon runs ``<its python> setup.py install`` (or
``develop ... install_data`` with --symlink-install, where the installed link is replaced by
a rewritten copy, never written through into the source).  A path with blanks or longer than
the kernel's shebang limit gets pip's /bin/sh trampoline instead.

Three C extensions, ``fourbar_rig.comparison.dtw_kernel`` (the ISO/TS 18571 banded DTW
recursion, see ``fourbar_rig/comparison/dtw.py`` for why it is compiled),
``fourbar_rig.physics.band_kernel`` (the steady state's band matrix product, see
``fourbar_rig/physics/band_rows.py``) and ``fourbar_rig.realtime.step_kernel`` (the real-time
rig's step recursion, see ``fourbar_rig/realtime/crank_angle_integrator.py``): built by ``pip install .`` and by colcon like any
setuptools extension (gcc and the Python headers, no NumPy headers: they read buffers),
without floating-point contraction so that their sums are the IEEE operations they name on
every CPU.  ``make install`` also builds them in place, for the tests and benchmarks that run
the source tree.
"""
import os
import sys
from glob import glob

from setuptools import Extension, find_packages, setup
try:
    from setuptools.command.install_data import install_data
except ImportError:         # setuptools without its own copy: the distutils it vendors
    from distutils.command.install_data import install_data

PACKAGE = 'fourbar_rig'
NODES = ['sim_node', 'recorder_node', 'compare_node']
EXECUTABLES = ({os.path.join('lib', PACKAGE, n) for n in NODES}
               | {os.path.join('bin', 'fourbar-rig')})


def interpreter_line(executable):
    """The first line(s) that run the rest of a script with ``executable``."""
    if len(executable) <= 120 and not any(c.isspace() for c in executable):
        return '#!' + executable + '\n'
    return '#!/bin/sh\n' + "'''exec' \"" + executable + '" "$0" "$@"\n' + "' '''\n"


class InstallDataWithInterpreter(install_data):
    """install_data, then each installed executable names the installing interpreter."""

    def run(self):
        super().run()
        for path in self.get_outputs():
            if os.path.relpath(path, self.install_dir) not in EXECUTABLES:
                continue
            with open(path, encoding='utf-8') as fh:
                lines = fh.read().splitlines(keepends=True)
            if lines and lines[0].startswith('#!') and 'python' in lines[0]:
                lines[0] = interpreter_line(sys.executable)
            if os.path.islink(path):
                os.unlink(path)
            with open(path, 'w', encoding='utf-8') as fh:
                fh.writelines(lines)
            os.chmod(path, 0o755)



setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(include=['fourbar_rig', 'fourbar_rig.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', sorted(glob('config/*.yaml') + glob('config/*.json')
                                              + glob('config/*.xml'))),
        ('share/' + PACKAGE + '/launch', sorted(glob('launch/*.py'))),
        ('lib/' + PACKAGE, ['scripts/' + n for n in NODES]),
        ('bin', ['scripts/fourbar-rig']),
    ],
    ext_modules=[Extension('fourbar_rig.comparison.dtw_kernel',
                           ['fourbar_rig/comparison/dtw_kernel.c'],
                           extra_compile_args=['-O3', '-ffp-contract=off']),
                 Extension('fourbar_rig.physics.band_kernel',
                           ['fourbar_rig/physics/band_kernel.c'],
                           extra_compile_args=['-O3', '-ffp-contract=off']),
                 Extension('fourbar_rig.realtime.step_kernel',
                           ['fourbar_rig/realtime/step_kernel.c'],
                           extra_compile_args=['-O3', '-ffp-contract=off'])],
    cmdclass={'install_data': InstallDataWithInterpreter},
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='fourbar_rig developers',
    maintainer_email='fourbar-rig@example.com',
    description='Virtual test rig of a flexible four-bar linkage',
    license='Apache-2.0',
    tests_require=['pytest'],
)
