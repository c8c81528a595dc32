from setuptools import find_packages, setup

package_name = "suppressor_node"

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
    description="Input-side variance suppressor node",
    license="Apache-2.0",
    entry_points={"console_scripts": ["suppressor = suppressor_node.node:main", "relay = suppressor_node.relay_node:main"]},
)
