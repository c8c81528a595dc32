from glob import glob

from setuptools import setup

# Metadata and entry points live in setup.cfg; here the ament index marker, package.xml and
# the shipped policy (its files, without the training monitor's).
setup(
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/policy_node"]),
        ("share/policy_node", ["package.xml"]),
        (
            "share/policy_node/policies/nominal_hover_ppo",
            [f for f in glob("policies/nominal_hover_ppo/*") if not f.endswith("monitor")],
        ),
    ]
)
