"""Build script of l2f_deconflict (ament_python)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "l2f_deconflict"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={PACKAGE: ["models/*.pt", "models/*.json", "models/*.md"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="L2F maintainers",
    maintainer_email="maintainers@l2f-project.org",
    description="L2F deconfliction: CA-MPC, MILP, Algorithm 1, conflict-resolution policies.",
    license="BSD-3-Clause",
    entry_points={
        "console_scripts": [
            "conflict_resolution_server = l2f_deconflict.nodes.conflict_resolution_server:main",
            "trajectory_broadcast_node = l2f_deconflict.nodes.trajectory_broadcast_node:main",
            "ca_mpc_node = l2f_deconflict.nodes.ca_mpc_node:main",
        ],
    },
)
