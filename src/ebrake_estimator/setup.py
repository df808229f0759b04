import os
from glob import glob

from setuptools import Extension, find_packages, setup
from setuptools.command.build_ext import build_ext

PACKAGE = "ebrake_estimator"
NATIVE_ENV = "EBRAKE_KERNEL_NATIVE"
"""Set to 1 at build time to compile the kernels for this machine's CPU (-march=native): not portable."""

# -O3 vectorizes the passes with the target's baseline SIMD (no -march by default: the library runs on any
# CPU of the architecture). -ffp-contract=off keeps every a * b + c two roundings: compilers fuse it into an
# FMA wherever the target has one (aarch64, -march=native here), which would make an estimate's bits depend
# on the CPU and on the opt-in below, and part them from the numpy path's (mc_kernel.NumpyKernel).
KERNEL_FLAGS = ["-O3", "-std=gnu11", "-ffp-contract=off", "-Wall", "-Wextra"]
if os.environ.get(NATIVE_ENV) == "1":
    KERNEL_FLAGS.append("-march=native")


class BuildKernel(build_ext):
    """build_ext that always recompiles: the flags follow the environment, which its timestamp check ignores."""

    def finalize_options(self) -> None:
        super().finalize_options()
        self.force = True


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    # The MC-dropout and out-of-distribution kernels: a plain C library that ctypes loads (mc_kernel.py), built
    # by setuptools as an Extension so that it lands in the package, in place for develop. Optional: without a
    # C compiler the package still builds and the estimator runs its numpy path.
    ext_modules=[
        Extension(
            PACKAGE + "._mc_kernel",
            sources=[PACKAGE + "/mc_kernel.c", PACKAGE + "/ood_kernel.c"],
            libraries=["m"],
            extra_compile_args=KERNEL_FLAGS,
            optional=True,
        )
    ],
    cmdclass={"build_ext": BuildKernel},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/config", sorted(glob("config/*"))),
        ("share/" + PACKAGE + "/models", sorted(glob("models/*"))),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="ebrake developers",
    maintainer_email="ebrake@example.org",
    description="Online optimal-slip estimator: (slip, friction) reconstruction, MC-dropout MLP, baseline.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "estimator_node = ebrake_estimator.estimator_node:main",
        ],
    },
)
