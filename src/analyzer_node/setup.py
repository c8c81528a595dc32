from setuptools import find_packages, setup

package_name = "analyzer_node"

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
    description="Recorder and offline analysis for the planar-quadrotor graph",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "recorder = analyzer_node.recorder_node:main",
            "run_suite = analyzer_node.suite:main",
            "structure = analyzer_node.structure_cli:main",
            "analyze = analyzer_node.report:main",
            "recover = analyzer_node.recover_cli:main",
            "replay = analyzer_node.replay:main",
            "synthetic = analyzer_node.synthetic_cli:main",
        ],
    },
)
