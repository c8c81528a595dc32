from setuptools import setup

# Metadata and entry points live in setup.cfg; only the ament index marker and package.xml here.
setup(
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/gym_sim"]),
        ("share/gym_sim", ["package.xml"]),
    ]
)
