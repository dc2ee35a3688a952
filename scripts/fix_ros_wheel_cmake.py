"""Point the ROS wheels' exported CMake files at this machine's Python.

The ros-jazzy-* wheels were built with the Python at /opt/python/cp311-cp311,
and their exported ``*.cmake`` files still name that interpreter's include
directory and numpy's include directory; CMake's generate step fails on
them when ``bifmorph_msgs`` is built. This rewrites both strings in every
``<prefix>/share/**/*.cmake`` to ``sysconfig.get_paths()['include']`` and
``numpy.get_include()`` (measured recipe: shared/NOTES.md). Idempotent.

Run with the venv's interpreter: ``.venv/bin/python scripts/fix_ros_wheel_cmake.py``.
"""

import pathlib
import sys
import sysconfig

import numpy

WHEEL_PYTHON_INCLUDE = '/opt/python/cp311-cp311/include/python3.11'
WHEEL_NUMPY_INCLUDE = '/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include'


def main() -> int:
    prefix = pathlib.Path(sys.prefix)
    python_include = sysconfig.get_paths()['include']
    numpy_include = numpy.get_include()
    if not pathlib.Path(python_include, 'Python.h').is_file():
        print(f'Python.h not found in {python_include}: install the Python development '
              f'headers (Debian: apt-get install python3.11-dev)', file=sys.stderr)
        return 1
    replacements = ((WHEEL_NUMPY_INCLUDE, numpy_include), (WHEEL_PYTHON_INCLUDE, python_include))
    changed = 0
    for path in sorted(prefix.joinpath('share').rglob('*.cmake')):
        text = path.read_text(encoding='utf-8', errors='surrogateescape')
        new = text
        for old, real in replacements:
            new = new.replace(old, real)
        if new != text:
            path.write_text(new, encoding='utf-8', errors='surrogateescape')
            changed += 1
    print(f'[bootstrap]   rewrote {changed} CMake file(s): python include -> {python_include}, '
          f'numpy include -> {numpy_include}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
