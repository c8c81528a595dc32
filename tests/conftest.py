"""Shared fixtures: a graph of node processes in its own ROS domain, stopped in teardown."""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest
from tiers import in_integration_tier

from planar_quad_eval.graph.launcher import Graph, domain_lease

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"  # also for anything started in-process
# rcl's log files of the test process and of the nodes it starts outside a Graph (whose own go
# beside their logs) stay in the workspace, not in ~/.ros/log (900 files after one suite)
os.environ.setdefault(
    "ROS_LOG_DIR", str(__import__("pathlib").Path(__file__).resolve().parents[1] / "ros2_ws" / "log" / "rcl")
)


def _children(pid: int | str = "self") -> list[int]:
    """PIDs of a process's live children (zombies left out); in the controller of a ``-n``
    session: its workers (and the load, if any: the controller runs no test)."""
    from pathlib import Path

    pids: list[int] = []
    try:
        for task in Path(f"/proc/{pid}/task").iterdir():
            pids += [int(p) for p in (task / "children").read_text().split()]
    except (FileNotFoundError, ProcessLookupError):
        return []
    return [p for p in pids if not exited(p)]


def exited(pid: int) -> bool:
    """True once ``pid`` has exited (a zombie, or reaped), without reaping it."""
    from pathlib import Path

    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] == "Z"
    except (FileNotFoundError, ProcessLookupError):
        return True


def rss_kib(pid: int) -> int:
    """A process's resident set (VmRSS) in KiB, for the memory-bound tests."""
    from pathlib import Path

    status = Path(f"/proc/{pid}/status").read_text()
    for line in status.splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise AssertionError(f"no VmRSS for pid {pid}: {status[:300]}")


def quiet(box: list, seconds: float):
    """A predicate for ``Probe.spin_until``: true once ``box`` got no new message for ``seconds``
    (a quiet window that follows the messages actually seen, not a guessed sleep)."""
    import time

    seen = {"n": len(box), "t": time.monotonic()}

    def check() -> bool:
        if len(box) != seen["n"]:
            seen["n"], seen["t"] = len(box), time.monotonic()
        return time.monotonic() - seen["t"] >= seconds

    return check


def export_three(out, seed: int = 3) -> dict:
    """One network in the three policy formats (policy_training.train.three_formats)."""
    from policy_training.train import three_formats

    return three_formats(out, seed)


def pids_naming(marker: str) -> list[int]:
    """PIDs of the processes whose command line holds ``marker`` (a folder a test made: the
    processes it started, and theirs)."""
    from pathlib import Path

    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if marker in (d / "cmdline").read_bytes().decode(errors="replace"):
                    out.append(int(d.name))
            except OSError:
                continue
    return out


def session_process(cmd: list[str], env: dict, stdin: bool = False):
    """A process in its own session with text pipes, ended with its group in the caller's
    ``finally`` by :func:`end_session` (also when the test failed first)."""
    import subprocess

    return subprocess.Popen(
        cmd,
        stdin=subprocess.PIPE if stdin else None,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        start_new_session=True,
    )


def end_session(proc, sig: int | None = None, grace: float = 30.0) -> None:
    """``sig`` (default SIGINT) to a still-running :func:`session_process`'s group (or any
    process started with ``start_new_session``), SIGKILL if it outlives ``grace`` s."""
    import signal
    import subprocess

    if proc.poll() is not None:
        return
    os.killpg(proc.pid, signal.SIGINT if sig is None else sig)
    try:
        proc.wait(timeout=grace)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark the integration tier before ``-m`` selects (this hook runs first)."""
    for item in items:
        if in_integration_tier(item.nodeid):
            item.add_marker(pytest.mark.integration)


WORKER_TEARDOWN_SECONDS = 60.0  # a worker's teardowns stop a graph or two: SIGINT, then SIGKILL after 5 s


def pytest_configure(config: pytest.Config) -> None:
    """SIGTERM (a CI timeout, a killed shell) ends the session as Ctrl-C does: the fixtures'
    teardowns still stop every node and the load they started (the default ended pytest at
    once and left them running). In the controller of a ``-n`` session, SIGTERM or Ctrl-C first
    hands SIGTERM to the workers and waits until they have no process left (xdist itself would
    end them 15 s later, their nodes still running). One signal is enough: a second one while the
    teardowns run is ignored (they are bounded)."""
    import signal
    import time

    controller = not hasattr(config, "workerinput")
    interrupted: list[int] = []

    def interrupt(signum: int, frame: object) -> None:
        if interrupted:
            return
        interrupted.append(signum)
        workers = []
        if controller and config.pluginmanager.hasplugin("dsession"):
            hog = config.stash.get(_LOAD, None)
            workers = [pid for pid in _children() if hog is None or pid != hog.pid]
        for pid in workers:
            try:
                os.kill(pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
        # A worker whose teardowns are done has no process left (its nodes, a Ray cluster are
        # its children); it then waits for the controller to end it. Twice in a row, 0.3 s apart:
        # a worker that was starting a process when the signal came.
        deadline, clear = time.monotonic() + WORKER_TEARDOWN_SECONDS, 0
        while workers and clear < 2 and time.monotonic() < deadline:
            time.sleep(0.3)
            clear = clear + 1 if not any(_children(pid) for pid in workers) else 0
        raise KeyboardInterrupt(f"signal {signum}")

    signal.signal(signal.SIGTERM, interrupt)
    signal.signal(signal.SIGINT, interrupt)
    if controller:
        _start_load(config)


_LOAD = pytest.StashKey["object"]()


def _start_load(config: pytest.Config) -> None:
    """``PLANAR_QUAD_LOAD=N``: the whole session runs beside N busy processes at normal priority
    (bench/cpu_hog.py; 2 loads both cores of these machines), started once by the session's
    controller (not per worker) and stopped at its end; they also end by themselves after
    ``PLANAR_QUAD_LOAD_SECONDS`` (default 3600)."""
    n = int(os.environ.get("PLANAR_QUAD_LOAD", "0") or 0)
    if n <= 0:
        return
    import subprocess
    import sys
    from pathlib import Path

    hog = Path(__file__).resolve().parents[1] / "bench" / "cpu_hog.py"
    seconds = os.environ.get("PLANAR_QUAD_LOAD_SECONDS", "3600")
    config.stash[_LOAD] = subprocess.Popen(
        [sys.executable, str(hog), "--procs", str(n), "--seconds", seconds], start_new_session=True
    )


def pytest_unconfigure(config: pytest.Config) -> None:
    """Stop the load :func:`_start_load` started (also after Ctrl-C or SIGTERM)."""
    import signal

    proc = config.stash.get(_LOAD, None)
    if proc is not None:
        end_session(proc, signal.SIGTERM, grace=10.0)


@pytest.fixture
def graph(tmp_path) -> Iterator[Graph]:
    """A :class:`Graph` with a leased ROS_DOMAIN_ID; every process it started is stopped after the test."""
    with domain_lease() as domain, Graph(domain, tmp_path / "logs") as g:
        yield g


class Probe:
    """An in-process rclpy node in the graph's domain: publish, collect, set parameters."""

    def __init__(self, domain: int) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        from planar_quad_common.dds_profile import use_graph_profile

        use_graph_profile()  # the probe's writers heartbeat like the graph's
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node("test_probe", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.received: dict[str, list] = {}
        self._subs: dict[int, object] = {}
        self._seen: dict[int, int] = {}  # messages each list's subscription got, kept or not
        self._skip: dict[int, object] = {}  # a list's filter of messages it does not keep

    def publisher(self, msg_type, topic: str, qos=None):
        from planar_quad_common.qos import STREAM_QOS

        return self.node.create_publisher(msg_type, topic, qos or STREAM_QOS)

    def collect(self, msg_type, topic: str, qos=None) -> list:
        """Every message on ``topic`` (reliable, deep queue: the probe must not drop bursts)."""
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        box = self.received.setdefault(topic, [])
        deep = QoSProfile(depth=100_000, reliability=ReliabilityPolicy.RELIABLE)
        self._seen[id(box)] = 0

        def on_msg(m, box=box) -> None:
            self._seen[id(box)] += 1
            skip = self._skip.get(id(box))
            if skip is None or not skip(m):
                box.append(m)

        self._subs[id(box)] = self.node.create_subscription(msg_type, topic, on_msg, qos or deep)
        return box

    def prime_handshake(self, pub, make, outputs: tuple, timeout: float = 30.0) -> bool:
        """For counted commands: send the start-up probe ``make()`` (episode HANDSHAKE_EPISODE,
        whose repeats a suppressor answers afresh, as the simulator relies on) every 0.1 s until
        every list in ``outputs`` saw an answer. The probe sees only its own side of a match, and
        an answer sent before the remote writer matched its reader is lost; the handshake answers
        stay out of the lists."""
        from planar_quad_common.protocol import HANDSHAKE_EPISODE

        skip = lambda m: getattr(m, "episode", None) == HANDSHAKE_EPISODE  # noqa: E731
        return self.prime_marked(pub, make, {id(box): skip for box in outputs}, outputs, timeout)

    def prime_marked(self, pub, make, skips: dict, outputs: tuple, timeout: float = 30.0) -> bool:
        """Publish ``make()`` every 0.1 s until every list in ``outputs`` saw an answer; the
        answers the ``skips`` (list id -> predicate) mark stay out of the lists, late ones too.
        For a message whose answer is recognisable (the handshake's counters, a marker value)."""
        import time

        for box in outputs:
            self._skip[id(box)] = skips[id(box)]
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            pub.publish(make())
            if self.spin_until(lambda: all(self._seen[id(b)] > 0 for b in outputs), 0.1):
                return True
        return False

    def wait_matched(self, *pubs, outputs: tuple = (), timeout: float = 30.0) -> bool:
        """Until each of the probe's publishers ``pubs`` has a reader and each collecting list in
        ``outputs`` (from :meth:`collect`) a writer: discovery runs both ways, and an answer
        published before its reader matched is lost (volatile), which a loaded machine shows."""
        subs = [self._subs[id(box)] for box in outputs]
        return self.spin_until(
            lambda: (
                all(p.get_subscription_count() >= 1 for p in pubs)
                and all(s.get_publisher_count() >= 1 for s in subs)
            ),
            timeout,
        )

    def prime(self, pub, msg, out: list, timeout: float = 30.0, period: float = 0.1) -> bool:
        """Publish ``msg`` every ``period`` s until ``out`` holds an answer. The probe sees only
        its own side of a match: the remote writer may not know the probe's reader yet, and its
        first answers then go nowhere. Only for a message whose repetition changes nothing
        (a smoother's first input, held)."""
        import time

        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            pub.publish(msg)
            if self.spin_until(lambda: len(out) > 0, period):
                return True
        return False

    def spin_until(self, predicate, timeout: float = 10.0) -> bool:
        import time

        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.01)
        return predicate()

    def spin_for(self, seconds: float) -> None:
        self.spin_until(lambda: False, seconds)

    def set_params(self, node_name: str, values: dict) -> list:
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        client = self.node.create_client(SetParameters, f"/{node_name}/set_parameters")
        assert client.wait_for_service(timeout_sec=20), f"no parameter service for {node_name}"
        req = SetParameters.Request(
            parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
        )
        # A request sent before the server's response writer has matched this client's reader
        # gets an answer that never arrives (wait_for_service sees only the request topic; seen
        # once in a CI run): setting parameters is idempotent, so ask again, three times at most.
        for _attempt in range(3):
            fut = client.call_async(req)
            self.executor.spin_until_future_complete(fut, timeout_sec=10)
            if fut.done() and fut.result() is not None:
                return fut.result().results
            client.remove_pending_request(fut)
        raise AssertionError(f"{node_name}/set_parameters did not answer three requests of 10 s each")

    def close(self) -> None:
        import rclpy

        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


@pytest.fixture
def probe(graph) -> Iterator[Probe]:
    """A :class:`Probe` in the ``graph`` fixture's domain."""
    p = Probe(graph.domain)
    try:
        yield p
    finally:
        p.close()


def run_refused(graph, package: str, executable: str, *ros_args: str):
    """Start a node with bad ``--ros-args`` and return the finished process (it must refuse)."""
    import subprocess

    from planar_quad_eval.graph.launcher import ros2_executable

    return subprocess.run(
        [ros2_executable(), "run", package, executable, "--ros-args", *ros_args],
        env=graph.env(),
        capture_output=True,
        text=True,
        timeout=60,
    )
