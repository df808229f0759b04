from glob import glob

from setuptools import find_packages, setup

PACKAGE = "ebrake_controller"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/config", sorted(glob("config/*"))),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="ebrake developers",
    maintainer_email="ebrake@example.org",
    description="Sliding mode wheel-slip controller with selectable set-point policies.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "controller_node = ebrake_controller.controller_node:main",
        ],
    },
)
