from glob import glob

from setuptools import find_packages, setup

PACKAGE = "ebrake_sim"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/config", sorted(glob("config/*"))),
        ("share/" + PACKAGE + "/scenarios", sorted(glob("scenarios/*"))),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="ebrake developers",
    maintainer_email="ebrake@example.org",
    description="Aircraft landing-roll plant: dynamics, Burckhardt friction, runway surfaces, actuators, sensors.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "sim_node = ebrake_sim.sim_node:main",
        ],
    },
)
