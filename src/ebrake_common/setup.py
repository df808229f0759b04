from glob import glob

from setuptools import find_packages, setup

PACKAGE = "ebrake_common"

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
    description="Shared by the ebrake nodes: vehicle parameters, road friction, measurements, checks, ROS helpers.",
    license="Apache-2.0",
)
