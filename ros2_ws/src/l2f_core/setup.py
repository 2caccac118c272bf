"""Build script of l2f_core (ament_python)."""

from setuptools import find_packages, setup

PACKAGE = "l2f_core"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="L2F maintainers",
    maintainer_email="maintainers@l2f-project.org",
    description="L2F foundations: vehicle model, min-jerk, geometry, file I/O, ROS plumbing.",
    license="BSD-3-Clause",
)
