"""ament_python package ins_daq_driver."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "ins_daq_driver"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={PACKAGE: ["py.typed"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/config", glob("config/*.yaml")),
        ("share/" + PACKAGE + "/launch", glob("launch/*.launch.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="INS maintainers",
    maintainer_email="ins-maintainers@example.org",
    description="DAQ driver of the INS sensor board",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "daq_node = ins_common.ros.entry:daq_node"
        ],
    },
)
