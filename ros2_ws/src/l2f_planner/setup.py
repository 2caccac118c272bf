"""Build script of l2f_planner (ament_python)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "l2f_planner"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/missions", glob("missions/*.yaml") + glob("missions/*.md")),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="L2F maintainers",
    maintainer_email="maintainers@l2f-project.org",
    description="STL mission planning (Fly-by-logic) for L2F.",
    license="BSD-3-Clause",
    entry_points={
        "console_scripts": [
            "planner_node = l2f_planner.nodes.planner_node:main",
        ],
    },
)
