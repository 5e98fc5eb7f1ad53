"""Rewrite the build machine's include paths in the ROS wheels' exported CMake files.

The ros-jazzy-* wheels were built under /opt/python/cpXY-cpXY; their exported
``*.cmake`` files name that interpreter's include folder and numpy's include
folder. colcon builds of interface packages fail until those two paths point at
this interpreter's (see shared notes, ros2-from-pip.md). Idempotent.
"""
import pathlib
import re
import sys
import sysconfig

import numpy

PY_INCLUDE = re.compile(r"/opt/python/cp3\d+-cp3\d+/include/python3\.\d+")
NP_INCLUDE = re.compile(r"/opt/python/cp3\d+-cp3\d+/lib/python3\.\d+/site-packages/numpy/_core/include")


def main(prefix: str) -> int:
    py_inc = sysconfig.get_paths()["include"]
    np_inc = numpy.get_include()
    changed = 0
    for path in pathlib.Path(prefix, "share").rglob("*.cmake"):
        text = path.read_text()
        new = NP_INCLUDE.sub(np_inc, PY_INCLUDE.sub(py_inc, text))
        if new != text:
            path.write_text(new)
            changed += 1
    print(f"fix_wheel_cmake: rewrote {changed} CMake files under {prefix}/share")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
