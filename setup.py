"""Builds the Python module's extension with the project's CMake build.

The build folder is SCM_BUILD_DIR (default: build/ beside this file), so
that a tree already built by scripts/setup.sh only links the module.
"""

import os
import pathlib
import shutil
import subprocess
import sys

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

ROOT = pathlib.Path(__file__).resolve().parent


def cached_python(build):
    """The interpreter a configured build folder's module is built for."""
    cache = build / "CMakeCache.txt"
    if not cache.exists():
        return None
    for line in cache.read_text().splitlines():
        if line.startswith("Python_EXECUTABLE:"):
            return line.split("=", 1)[1]
    return None


def same_python_version(executable):
    found = subprocess.run(
        [executable, "-c", "import sys; print(sys.version_info[:2])"],
        capture_output=True, text=True)
    return found.stdout.strip() == str(tuple(sys.version_info[:2]))


class CMakeBuild(build_ext):
    def build_extension(self, ext):
        build = pathlib.Path(os.environ.get("SCM_BUILD_DIR", ROOT / "build"))
        configure = ["cmake", "-S", str(ROOT), "-B", str(build),
                     "-DCMAKE_BUILD_TYPE=Release", "-DSCM_PYTHON=ON"]
        cached = cached_python(build)
        if cached and not same_python_version(cached):
            # Another Python version than the build folder's: a folder of
            # its own (a full build).
            build = build.with_name(f"{build.name}-py{sys.version_info[0]}"
                                    f"{sys.version_info[1]}")
            configure[4] = str(build)
            cached = cached_python(build)
        if not cached:
            configure.append(f"-DPython_EXECUTABLE={sys.executable}")
        subprocess.run(configure, check=True)
        subprocess.run(["cmake", "--build", str(build), "--target",
                        "_siftcloud", "-j", str(os.cpu_count() or 1)],
                       check=True)
        built = sorted((build / "python" / "siftcloud").glob("_siftcloud*.so"))
        if not built:
            sys.exit(f"setup.py: no _siftcloud module in {build}/python")
        target = pathlib.Path(self.get_ext_fullpath(ext.name))
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(built[-1], target)


setup(
    packages=["siftcloud"],
    package_dir={"": "python"},
    package_data={"siftcloud": ["__init__.pyi", "py.typed"]},
    ext_modules=[Extension("siftcloud._siftcloud", sources=[])],
    cmdclass={"build_ext": CMakeBuild},
    # setuptools' own scratch space, apart from the CMake build's files.
    options={"build": {"build_base": "build/setuptools"}},
)
