from glob import glob

from setuptools import setup

# Metadata lives in setup.cfg; here the ament index marker, package.xml and the DDS profiles.
setup(
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/planar_quad_common"]),
        (
            "share/planar_quad_common",
            ["package.xml", *sorted(glob("config/*.xml"))],
        ),
    ]
)
