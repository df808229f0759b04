from glob import glob

from setuptools import setup

PACKAGE = "ebrake_bringup"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=[],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/launch", sorted(glob("launch/*.launch.py"))),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="ebrake developers",
    maintainer_email="ebrake@example.org",
    description="Launch files of the ebrake graph.",
    license="Apache-2.0",
)
