"""ament_python package ins_nav_core."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "ins_nav_core"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={PACKAGE: ["py.typed"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/config", glob("config/*.yaml")),
        ("share/" + PACKAGE + "/config/presets", glob("config/presets/*.yaml")),
        ("share/" + PACKAGE + "/launch", glob("launch/*.launch.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="INS maintainers",
    maintainer_email="ins-maintainers@example.org",
    description="Strapdown navigation core and node",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "strapdown_node = ins_common.ros.entry:strapdown_node"
        ],
    },
)
