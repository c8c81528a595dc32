"""Any robot's bag: written here with mcap-ros2-support (not our recorder's library) from a known
linear plant driven through geometry_msgs/Twist, read back through the bag's own schemas, with
and without metadata.yaml of every rosbag2 version; A recovered, metrics recomputed here."""

import json
import shutil

import numpy as np
import pytest
import yaml

from analyzer_node.bag.errors import BagError
from analyzer_node.foreign.analysis import GenericSpec, analyze_bag
from analyzer_node.foreign.read import TopicSpec
from analyzer_node.loop.structure import peak_gain

SEP = "=" * 80
VECTOR3 = "float64 x\nfloat64 y\nfloat64 z\n"
TWIST = (
    "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n"
    f"{SEP}\nMSG: geometry_msgs/Vector3\n{VECTOR3}"
)
JOINT_STATE = (
    "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n"
    f"{SEP}\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
    f"{SEP}\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
)
A = np.array([[0.92, 0.6], [0.0, 0.85]])  # stable, non-normal
B = np.array([[0.0, 0.05], [0.1, 0.0]])
K = np.array([[0.0, -0.3], [-0.2, 0.0]])  # a small stabilising feedback, excitation on top
DT_NS, EPISODES, STEPS = 20_000_000, 24, 60


def plant(seed: int = 0):
    """Episodes of states (T+1, 2) and commands (T, 2)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(EPISODES):
        x = rng.uniform(-1, 1, size=2)
        xs, us = [x], []
        for _ in range(STEPS):
            u = K @ x + 0.3 * rng.standard_normal(2)
            x = A @ x + B @ u + 0.01 * rng.standard_normal(2)
            xs.append(x)
            us.append(u)
        out.append((np.array(xs), np.array(us)))
    return out


def write_mcap(
    path, episodes, nan_at=None, reset_after=None, t0=1_000_000_000, cmd_type="twist", chunk_size=1024 * 1024
) -> tuple[int, int]:
    """An MCAP of /joint_states (position = x) and /cmd_vel (Twist); the message count and the
    span. A fault on request (tests/analyzer_node/test_any_bag_reliability.py): a NaN state at
    (episode, step), the clock set back to ``t0`` after an episode, or JointStates on /cmd_vel."""
    from mcap_ros2.writer import Writer

    n = 0
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=chunk_size)
        s_cmd = w.register_msgdef("geometry_msgs/msg/Twist", TWIST)
        s_js = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE)
        t = t0
        for e, (xs, us) in enumerate(episodes):
            for k, x in enumerate(xs):
                stamp = {"stamp": {"sec": t // 10**9, "nanosec": t % 10**9}, "frame_id": "base"}
                js = {
                    "header": stamp,
                    "name": ["a", "b"],
                    "position": [float("nan"), x[1]] if (e, k) == nan_at else x.tolist(),
                    "velocity": [],
                    "effort": [],
                }
                w.write_message("/joint_states", s_js, js, log_time=t, publish_time=t)
                if k < len(us):
                    cmd = {
                        "linear": {"x": us[k][0], "y": 0.0, "z": 0.0},
                        "angular": {"x": 0.0, "y": 0.0, "z": us[k][1]},
                    }
                    schema = s_cmd if cmd_type == "twist" else s_js
                    w.write_message(
                        "/cmd_vel",
                        schema,
                        cmd if cmd_type == "twist" else js,
                        log_time=t + DT_NS // 2,
                        publish_time=t + DT_NS // 2,
                    )
                    n += 1
                n += 1
                t += DT_NS
            t = t0 if e == reset_after else t + 2_000_000_000  # a 2 s pause between episodes
        w.finish()
    return n, t - t0


def _metadata(version: int, mcap_name: str, n: int, span: int, qos_as_list: bool) -> dict:
    never = {"sec": 2147483647, "nsec": 4294967295}
    qos = [
        {
            "history": 3,
            "depth": 0,
            "reliability": 1,
            "durability": 2,
            "deadline": never,
            "lifespan": never,
            "liveliness": 1,
            "liveliness_lease_duration": never,
            "avoid_ros_namespace_conventions": False,
        }
    ]
    topics = []
    for name, ty in (
        ("/cmd_vel", "geometry_msgs/msg/Twist"),
        ("/joint_states", "sensor_msgs/msg/JointState"),
    ):
        meta = {
            "name": name,
            "type": ty,
            "serialization_format": "cdr",
            "offered_qos_profiles": qos if qos_as_list else yaml.safe_dump(qos),
        }
        if version >= 7:
            meta["type_description_hash"] = ""  # a writer that does not hash types
        topics.append({"topic_metadata": meta, "message_count": n // 2})
    info = {
        "version": version,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": span},
        "starting_time": {"nanoseconds_since_epoch": 10**9},
        "message_count": n,
        "topics_with_message_count": topics,
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [mcap_name],
        "files": [
            {
                "path": mcap_name,
                "starting_time": {"nanoseconds_since_epoch": 10**9},
                "duration": {"nanoseconds": span},
                "message_count": n,
            }
        ],
    }
    if version >= 6:
        info["custom_data"] = {}
    if version >= 8:
        info["ros_distro"] = "kilted"
    return {"rosbag2_bagfile_information": info}


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    root = tmp_path_factory.mktemp("anybag")
    episodes = plant()
    bare = root / "bare.mcap"
    n, span = write_mcap(bare, episodes)
    out = {"bare file": bare}
    folder = root / "folder"
    folder.mkdir()
    shutil.copy(bare, folder / "run_0.mcap")
    out["mcap folder, no metadata.yaml"] = folder
    for version in (5, 6, 7, 8, 9):
        for as_list in (False, True) if version >= 9 else (False,):
            d = root / f"v{version}_{'list' if as_list else 'string'}"
            d.mkdir()
            shutil.copy(bare, d / "run_0.mcap")
            (d / "metadata.yaml").write_text(
                yaml.safe_dump(_metadata(version, "run_0.mcap", n, span, as_list))
            )
            out[f"rosbag2 v{version}, qos as {'list' if as_list else 'string'}"] = d
    return episodes, out


SPEC = GenericSpec(TopicSpec.parse("/joint_states:position"), TopicSpec.parse("/cmd_vel:linear.x,angular.z"))


def test_every_layout_gives_the_same_analysis_and_recovers_a(bags):
    episodes, paths = bags
    reports = {name: analyze_bag(p, SPEC, n_boot=10) for name, p in paths.items()}
    first = next(iter(reports.values()))
    assert first["episodes"] == EPISODES and first["steps"] == EPISODES * STEPS
    assert first["fields"]["state"]["fields"] == ["position[0]", "position[1]"]
    for name, r in reports.items():
        assert r["metrics"] == first["metrics"] and r["amplifier"]["a"] == first["amplifier"]["a"], name
    amp = first["amplifier"]
    a_hat = np.array(amp["a"])
    assert np.max(np.abs(a_hat - A)) < 0.01 and np.max(np.abs(np.array(amp["b"]) - B)) < 0.01
    g_true = peak_gain(A).value
    assert amp["g_peak"] == pytest.approx(g_true, rel=0.02)  # stated tolerance: 2 %
    lo, hi = analyze_bag(paths["bare file"], SPEC, n_boot=60)["amplifier"]["ci95"]["g_peak"]
    assert lo <= g_true <= hi and amp["kappa_v"] > 1 and amp["r2"] > 0.99


def test_the_metrics_equal_a_computation_made_here(bags):
    episodes, paths = bags
    r = analyze_bag(paths["bare file"], SPEC, n_boot=5)
    # commands of step k are u_k (the rule: last command at or before t_{k+1})
    av = np.mean([u.var(axis=0).mean() for _, u in episodes])
    du = np.mean([np.sqrt((np.diff(u, axis=0) ** 2).mean()) for _, u in episodes])
    tr = np.mean([np.sum(((x[1:] - x[1:].mean(axis=0)) ** 2).sum(axis=1)) / STEPS for x, _ in episodes])
    jp = np.mean([np.linalg.norm(x[1:], axis=1).max() for x, _ in episodes])
    assert r["metrics"]["action_var"]["mean"] == pytest.approx(av, rel=1e-12)
    assert r["metrics"]["du_rms"]["mean"] == pytest.approx(du, rel=1e-12)
    assert r["metrics"]["trace_sigma_x"]["mean"] == pytest.approx(tr, rel=1e-12)
    assert r["metrics"]["peak_state_norm"]["mean"] == pytest.approx(jp, rel=1e-12)


def test_windows_and_an_unidentifiable_plant(bags):
    _, paths = bags
    w = analyze_bag(
        paths["bare file"], GenericSpec(SPEC.state, SPEC.command, episodes="window:20"), n_boot=20
    )
    assert w["episodes"] >= EPISODES * 2
    flat = GenericSpec(SPEC.state, TopicSpec.parse("/cmd_vel:linear.y"))  # a command that never varies
    r = analyze_bag(paths["bare file"], flat, n_boot=20)
    assert "no excitation: u[0] never vary" in r["amplifier"]["error"]


def test_a_wrong_topic_or_field_says_what_the_bag_has(bags):
    _, paths = bags
    with pytest.raises(
        BagError, match=r"has no topic '/odom'; it has: /cmd_vel \(geometry_msgs/msg/Twist\), /joint_states"
    ):
        analyze_bag(paths["bare file"], GenericSpec(TopicSpec.parse("/odom"), SPEC.command))
    with pytest.raises(
        BagError, match="no field 'positon' here; this level has: header, name, position, velocity, effort"
    ):
        analyze_bag(
            paths["rosbag2 v9, qos as list"],
            GenericSpec(TopicSpec.parse("/joint_states:positon"), SPEC.command),
        )
    with pytest.raises(BagError, match=r"index 5 outside the 2 values of position"):
        analyze_bag(
            paths["bare file"], GenericSpec(TopicSpec.parse("/joint_states:position[5]"), SPEC.command)
        )
    with pytest.raises(BagError, match="expected gap:SECONDS"):
        GenericSpec(SPEC.state, SPEC.command, episodes="every:3")


def test_the_analyze_command_writes_the_generic_report(bags, tmp_path):
    from analyzer_node.analyze_cli import main

    _, paths = bags
    rc = main(
        [
            str(paths["bare file"]),
            "--out",
            str(tmp_path),
            "--state",
            "/joint_states:position",
            "--command",
            "/cmd_vel:linear.x,angular.z",
            "--bootstrap",
            "50",
        ]
    )
    assert rc == 0
    rep = json.loads((tmp_path / "report.json").read_text())
    assert rep["schema"] == "planar_quad.generic/1" and rep["bags"][0]["episodes"] == EPISODES
    assert "Measured amplifier" in (tmp_path / "report.md").read_text()
    assert (
        main(
            [
                str(paths["bare file"]),
                "--out",
                str(tmp_path / "x"),
                "--state",
                "/joint_states:nope",
                "--command",
                "/cmd_vel",
            ]
        )
        == 1
    )


def test_a_sqlite_rosbag2_with_float64_multi_array_states(tmp_path, bags):
    """rosbag2's SQLite storage (read through rosbags) with std_msgs/Float64MultiArray states."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    episodes, paths = bags
    store = get_typestore(Stores.ROS2_KILTED)
    arr, twist, vec = (
        store.types[n]
        for n in ("std_msgs/msg/Float64MultiArray", "geometry_msgs/msg/Twist", "geometry_msgs/msg/Vector3")
    )
    layout = store.types["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0)
    bag = tmp_path / "db3"
    with Writer(bag, version=8, storage_plugin=StoragePlugin.SQLITE3) as w:
        cs = w.add_connection("/state", "std_msgs/msg/Float64MultiArray", typestore=store)
        cc = w.add_connection("/cmd_vel", "geometry_msgs/msg/Twist", typestore=store)
        t = 10**9
        for xs, us in episodes:
            for k, x in enumerate(xs):
                w.write(
                    cs,
                    t,
                    store.serialize_cdr(
                        arr(layout=layout, data=np.asarray(x)), "std_msgs/msg/Float64MultiArray"
                    ),
                )
                if k < len(us):
                    msg = twist(linear=vec(x=us[k][0], y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=us[k][1]))
                    w.write(cc, t + DT_NS // 2, store.serialize_cdr(msg, "geometry_msgs/msg/Twist"))
                t += DT_NS
            t += 2 * 10**9
    spec = GenericSpec(TopicSpec.parse("/state:data"), SPEC.command)
    r = analyze_bag(bag, spec, n_boot=5)
    ref = analyze_bag(paths["bare file"], SPEC, n_boot=5)
    assert r["fields"]["state"]["fields"] == ["data[0]", "data[1]"]
    assert r["metrics"] == ref["metrics"] and r["amplifier"]["a"] == ref["amplifier"]["a"]
