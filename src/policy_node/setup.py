from glob import glob

from setuptools import setup

# Metadata and entry points live in setup.cfg; here the ament index marker, package.xml and
# the shipped policies (one folder each, without the training monitor's files): the three PPO
# policies of CI-3 and the head-to-head's <method>_s<seed>, with its training_times.json, and
# the Gymnasium tasks' (field/<env_id>/<method>_s<seed>).
setup(
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/policy_node"]),
        ("share/policy_node", ["package.xml"]),
    ]
    + [
        (f"share/policy_node/{d}", [f for f in sorted(glob(f"{d}/*")) if not f.endswith("monitor")])
        for d in sorted(glob("policies/*_ppo") + glob("policies/*_s[0-9]*"))
    ]
    + [("share/policy_node/policies", sorted(glob("policies/*.json")))]
    # the Gymnasium tasks' policies: policies/field/<env_id>/<method>_s<seed>
    + [
        (f"share/policy_node/{d}", [f for f in sorted(glob(f"{d}/*")) if not f.endswith("monitor")])
        for d in sorted(glob("policies/field/*/*_s[0-9]*"))
    ]
)
