"""ament_python package ins_calib."""

from setuptools import find_packages, setup

PACKAGE = "ins_calib"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={PACKAGE: ["py.typed"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="INS maintainers",
    maintainer_email="ins-maintainers@example.org",
    description="Calibration and sensor characterisation from recorded bags",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [],
    },
)
