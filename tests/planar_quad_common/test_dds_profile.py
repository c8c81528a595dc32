"""The graph's Fast DDS profile: installed for both Fast DDS generations, valid, loaded by the
generation installed unless the user names another."""

import xml.etree.ElementTree as ET

import pytest

from planar_quad_common.dds_profile import (
    PROFILE_ENVS,
    fastdds_generation,
    profile_path,
    use_graph_profile,
)

NS = {"d": "http://www.eprosima.com"}


@pytest.mark.parametrize(("generation", "tag"), [(3, "heartbeat_period"), (2, "heartbeatPeriod")])
def test_the_installed_profiles_set_a_50_ms_heartbeat_for_every_writer(generation, tag):
    path = profile_path(generation)
    assert path.is_file() and "share/planar_quad_common" in str(path), path
    writer = ET.parse(path).getroot().find("d:profiles/d:data_writer", NS)
    assert writer is not None and writer.get("is_default_profile") == "true"
    period = writer.find(f"d:times/d:{tag}", NS)  # each generation refuses the other's spelling
    assert (period.findtext("d:sec", namespaces=NS), period.findtext("d:nanosec", namespaces=NS)) == (
        "0",
        "50000000",
    )


def test_the_generation_is_the_library_installed(tmp_path):
    """Jazzy's wheels hold libfastrtps.so (Fast DDS 2.14), Kilted's libfastdds.so (3.2)."""
    for name, lib in (("two", "libfastrtps.so"), ("three", "libfastdds.so")):
        (tmp_path / name / "lib").mkdir(parents=True)
        (tmp_path / name / "lib" / lib).touch()
    none = str(tmp_path / "none")
    assert fastdds_generation({}, prefix=str(tmp_path / "two")) == 2
    assert fastdds_generation({}, prefix=str(tmp_path / "three")) == 3
    assert fastdds_generation({"AMENT_PREFIX_PATH": f"{none}:{tmp_path / 'two'}"}, prefix=none) == 2
    assert fastdds_generation({"LD_LIBRARY_PATH": str(tmp_path / "three" / "lib")}, prefix=none) == 3
    assert fastdds_generation({"ROS_DISTRO": "jazzy"}, prefix=none) == 2
    assert (
        fastdds_generation({"ROS_DISTRO": "kilted"}, prefix=none) == fastdds_generation({}, prefix=none) == 3
    )


def test_the_users_profile_wins_and_ours_is_set_otherwise():
    gen = fastdds_generation()
    ours, other = PROFILE_ENVS[gen], PROFILE_ENVS[5 - gen]
    for var in (ours, other):
        env = {var: "/etc/my_profile.xml"}
        assert use_graph_profile(env) == "/etc/my_profile.xml" and env == {var: "/etc/my_profile.xml"}
    env = {}
    assert use_graph_profile(env) == str(profile_path(gen)) == env[ours] and other not in env
    env = {ours: ""}  # set but empty: as if unset
    assert use_graph_profile(env) == str(profile_path(gen))


@pytest.mark.parametrize("generation", [2, 3])
def test_discovery_on_loopback_loads_the_loopback_profile_of_the_generation(generation, monkeypatch):
    """Issue 32 item 17: the transports confined to loopback, the same writer profile."""
    import planar_quad_common.dds_profile as dp

    monkeypatch.setattr(dp, "fastdds_generation", lambda env=None, prefix=None: generation)
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    path = use_graph_profile(env)
    assert path == str(profile_path(generation, loopback=True)) and path.endswith("_loopback.xml")
    root = ET.parse(path).getroot().find("d:profiles", NS)
    rtps = root.find("d:participant/d:rtps", NS)
    assert rtps.findtext("d:useBuiltinTransports", namespaces=NS) == "false"
    udp = [t for t in root.findall("d:transport_descriptors/d:transport_descriptor", NS)
           if t.findtext("d:type", namespaces=NS) == "UDPv4"]  # fmt: skip
    allowed = "d:interfaceWhiteList/d:address" if generation == 2 else "d:interfaces/d:allowlist/d:interface"
    found = udp[0].find(allowed, NS)
    assert (found.text if generation == 2 else found.get("name")) == "127.0.0.1"
    plain = ET.parse(profile_path(generation)).getroot().find("d:profiles/d:data_writer", NS)
    assert ET.tostring(root.find("d:data_writer", NS)) == ET.tostring(plain)
    assert use_graph_profile({}) == str(profile_path(generation))  # other discovery: the plain one
