from setuptools import setup

# Metadata lives in setup.cfg; only the ament index marker and package.xml here.
setup(
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/planar_quad_common"]),
        (
            "share/planar_quad_common",
            ["package.xml", "config/fastdds_profile.xml", "config/fastrtps_profile.xml"],
        ),
    ]
)
