"""Build script of l2f_sim (ament_python)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "l2f_sim"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={PACKAGE: ["urdf/*.urdf", "models/*.urdf"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/urdf", glob("urdf/*.urdf")),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py")),
        (f"share/{PACKAGE}/scenarios", glob("scenarios/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="L2F maintainers",
    maintainer_email="maintainers@l2f-project.org",
    description="PyBullet Crazyflie simulator, fleet launch and bag recording for L2F.",
    license="BSD-3-Clause",
    entry_points={
        "console_scripts": [
            "simulator_node = l2f_sim.nodes.simulator_node:main",
            "plan_follower_node = l2f_sim.nodes.plan_follower_node:main",
            "bag_recorder = l2f_sim.nodes.bag_recorder:main",
            "viz_node = l2f_sim.nodes.viz_node:main",
            "uas_host = l2f_sim.nodes.uas_host:main",
        ]
    },
)
