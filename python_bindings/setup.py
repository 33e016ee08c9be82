"""Builds the _pcl_fuser extension with the project's CMake (the whole C++ library is needed).

    pip install --no-build-isolation ./python_bindings     # offline: uses the installed setuptools

Environment:
  PCL_FUSER_CMAKE_BUILD_DIR  reuse an existing CMake build directory (skips a fresh build of the
                             library when it is up to date)
  PCL_FUSER_CMAKE_ARGS       extra arguments for the CMake configure step
  CMAKE_BUILD_PARALLEL_LEVEL jobs (default: all cores)
"""
import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

HERE = Path(__file__).resolve().parent
SOURCE = HERE.parent  # the repository root holds the top-level CMakeLists.txt


class CMakeExtension(Extension):
    def __init__(self, name):
        super().__init__(name, sources=[])


class CMakeBuild(build_ext):
    def build_extension(self, ext):
        if not (SOURCE / "CMakeLists.txt").exists():
            raise RuntimeError(f"{SOURCE}/CMakeLists.txt not found: build from a pcl_fuser checkout")
        build_dir = Path(os.environ.get("PCL_FUSER_CMAKE_BUILD_DIR") or Path(self.build_temp) / "cmake")
        build_dir.mkdir(parents=True, exist_ok=True)
        configure = [
            "cmake", "-S", str(SOURCE), "-B", str(build_dir),
            "-DCMAKE_BUILD_TYPE=Release",
            f"-DPython3_EXECUTABLE={sys.executable}",
            "-DPCL_FUSER_BUILD_PYTHON=ON",
        ]
        if not os.environ.get("PCL_FUSER_CMAKE_BUILD_DIR"):
            configure += ["-DPCL_FUSER_BUILD_TESTS=OFF", "-DPCL_FUSER_BUILD_EXAMPLES=OFF",
                          "-DPCL_FUSER_BUILD_BENCH=OFF"]
        configure += shlex.split(os.environ.get("PCL_FUSER_CMAKE_ARGS", ""))
        subprocess.check_call(configure)
        jobs = os.environ.get("CMAKE_BUILD_PARALLEL_LEVEL", str(os.cpu_count() or 1))
        subprocess.check_call(["cmake", "--build", str(build_dir), "--target", "_pcl_fuser",
                               "-j", jobs])
        built = sorted((build_dir / "python" / "pcl_fuser").glob("_pcl_fuser*.so"))
        if not built:
            raise RuntimeError(f"CMake built no _pcl_fuser*.so under {build_dir}/python/pcl_fuser")
        target = Path(self.get_ext_fullpath(ext.name))
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(built[-1], target)


setup(ext_modules=[CMakeExtension("pcl_fuser._pcl_fuser")], cmdclass={"build_ext": CMakeBuild})
