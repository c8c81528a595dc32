from glob import glob

from setuptools import find_packages, setup

package_name = "policy_node"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/policies/nominal_hover_ppo",
         [f for f in glob("policies/nominal_hover_ppo/*") if not f.endswith("monitor")]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="planar_quad developers",
    maintainer_email="dev@planar-quad.invalid",
    description="Policy node for the planar-quadrotor graph",
    license="Apache-2.0",
    entry_points={"console_scripts": [
        "policy = policy_node.node:main",
        "train = policy_node.train:main",
        "evaluate = policy_node.evaluate:main",
    ]},
)
