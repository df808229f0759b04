from glob import glob

from setuptools import find_packages, setup

PACKAGE = "ebrake_bringup"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={PACKAGE: ["fastdds_profile.xml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/launch", sorted(glob("launch/*.launch.py"))),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="ebrake developers",
    maintainer_email="ebrake@example.org",
    description="Running the ebrake graph: launch, orchestration, in-process loop, recording, reports, campaigns.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "run_landing = ebrake_bringup.commands.run_landing:main",
            "record = ebrake_bringup.commands.record:main",
            "echo = ebrake_bringup.commands.echo:main",
        ],
    },
)
