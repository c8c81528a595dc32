from setuptools import find_packages, setup

package_name = "quad_sim"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="planar_quad developers",
    maintainer_email="dev@planar-quad.invalid",
    description="Planar-quadrotor simulator node and cores",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "sim = quad_sim.sim_node:main",
            "reference = quad_sim.reference:main",
            "scenarios = quad_sim.scenarios:main",
        ],
    },
)
