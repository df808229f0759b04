from glob import glob

from setuptools import find_packages, setup

PACKAGE = "ebrake_estimator"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/config", sorted(glob("config/*"))),
        ("share/" + PACKAGE + "/models", sorted(glob("models/*"))),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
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
