"""The graph's Fast DDS profile: installed, valid, loaded unless the user names another."""

import xml.etree.ElementTree as ET

from planar_quad_common.dds_profile import PROFILE_ENV, profile_path, use_graph_profile

NS = {"d": "http://www.eprosima.com"}


def test_the_installed_profile_sets_a_50_ms_heartbeat_for_every_writer():
    path = profile_path()
    assert path.is_file() and "share/planar_quad_common" in str(path), path
    writer = ET.parse(path).getroot().find("d:profiles/d:data_writer", NS)
    assert writer is not None and writer.get("is_default_profile") == "true"
    period = writer.find("d:times/d:heartbeat_period", NS)
    assert (period.findtext("d:sec", namespaces=NS), period.findtext("d:nanosec", namespaces=NS)) == (
        "0",
        "50000000",
    )


def test_the_users_profile_wins_and_ours_is_set_otherwise():
    env = {PROFILE_ENV: "/etc/my_profile.xml"}
    assert use_graph_profile(env) == "/etc/my_profile.xml" and env[PROFILE_ENV] == "/etc/my_profile.xml"
    env = {}
    assert use_graph_profile(env) == str(profile_path()) == env[PROFILE_ENV]
    env = {PROFILE_ENV: ""}  # set but empty: as if unset
    assert use_graph_profile(env) == str(profile_path())
