"""Shared machinery of the wt_drivetrain nodes (no physics here).

* start-up: ``rclpy.init`` with our own SIGINT/SIGTERM handlers, a node that declares every
  parameter of ``--params-file`` (dotted names ``drivetrain.inertia_hub``), validation through
  :func:`wt_drivetrain.params.config_from_ros_parameters` with the CLI's messages (exit code 2);
* :class:`FastLoop`: one rcl wait set over the node's subscriptions, taking *every* queued message
  after each wake-up (no executor, no per-spin wait-set rebuild in Python);
* diagnostics on ``/diagnostics`` (``diagnostic_msgs/DiagnosticArray``), at most once per wall second
  plus on every state change;
* lockstep helpers: step index <-> stamp, QoS profiles, the run-mode parameters.

Lockstep protocol (see docs/ros.md): the drivetrain publishes its state stamped ``t_k``; aero and
generator answer with torques stamped ``t_k`` (matched by stamp); the drivetrain advances when both
are in.  Every publisher of a per-step topic waits, before its first message, until its writer has
matched all the readers the run requires (so nothing is published into the void).  With the
recorder in the loop, it acknowledges the last complete step on ``recorder/ack`` every ``ack_every``
steps and the drivetrain never runs more than ``window`` steps ahead of that acknowledgement.
"""
from __future__ import annotations

import contextlib
import math
import os
import signal
import sys
import threading
import time
from typing import Any, Callable, Sequence

from ..params import Config, ConfigError, config_from_ros_parameters
from .. import schema

# Topic names (incl. the coupling-internal ``speeds`` and ``recorder_ack``) and QoS depths: :mod:`..schema`.

EXIT_OK, EXIT_ERROR, EXIT_CONFIG = 0, 1, 2

#: our nodes' names (their discovered readers must be matched before a per-step topic starts)
WT_NODE_NAMES = frozenset(("aero_node", "generator_node", "drivetrain_node", "clock_node", "recorder_node",
                           "player_node", "controller_node"))


def step_qos():
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=schema.STEP_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


def latest_qos():
    """Real-time mode: only the newest sample matters."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=schema.LATEST_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


def qos_yaml_of(profile) -> str:
    """rosbag2 ``offered_qos_profiles`` text of an rclpy QoSProfile."""
    from .. import bags
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy

    return bags.qos_yaml(
        reliability="reliable" if profile.reliability == ReliabilityPolicy.RELIABLE else "best_effort",
        durability="transient_local" if profile.durability == DurabilityPolicy.TRANSIENT_LOCAL else "volatile",
        depth=int(profile.depth),
        history="keep_all" if profile.history == HistoryPolicy.KEEP_ALL else "keep_last")


def message_class(type_name: str):
    """rclpy message class of 'pkg/msg/Type'."""
    import importlib

    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def stamp_ns_of_cdr(data: bytes) -> int | None:
    """Sim time of a raw CDR message whose first field is a builtin_interfaces/Time or a Header
    (every message of ours): bytes 4..12 after the encapsulation header; None if not little-endian."""
    if len(data) < 12 or data[1] != 1:
        return None
    sec = int.from_bytes(data[4:8], "little", signed=True)
    nsec = int.from_bytes(data[8:12], "little")
    return sec * 1_000_000_000 + nsec


class Stop(Exception):
    """End the node's main loop: ``code`` is the process exit status."""

    def __init__(self, code: int, reason: str):
        super().__init__(reason)
        self.code = code
        self.reason = reason


class FastLoop:
    """Wait on a fixed set of subscriptions and dispatch every queued message to its handler."""

    def __init__(self, node) -> None:
        self.node = node
        self._entries: list[tuple[Any, Any, Callable, bool]] = []
        self._ws = None
        self._stack = contextlib.ExitStack()

    def add(self, topic: str, msg_type, handler: Callable[[Any], None], qos, raw: bool = False):
        sub = self.node.create_subscription(msg_type, topic, lambda m: None, qos, raw=raw)
        self._entries.append((sub, sub.handle, handler, raw))
        self._ws = None
        return sub

    def _build(self) -> None:
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

        self._stack.close()
        self._stack = contextlib.ExitStack()
        for _sub, handle, _h, _r in self._entries:
            self._stack.enter_context(handle)
        ctx = self.node.context
        self._stack.enter_context(ctx.handle)
        self._ws = _rclpy.WaitSet(len(self._entries), 0, 0, 0, 0, 0, ctx.handle)

    def spin_once(self, timeout_s: float) -> int:
        """Wait up to ``timeout_s`` for messages; handle all queued ones; return how many."""
        if self._ws is None:
            self._build()
        ws = self._ws
        ws.clear_entities()
        for _sub, handle, _h, _r in self._entries:
            ws.add_subscription(handle)
        ws.wait(max(0, int(timeout_s * 1e9)))
        ready = ws.get_ready_entities("subscription")
        n = 0
        if ready:
            for sub, handle, handler, raw in self._entries:
                if handle.pointer in ready:
                    while True:
                        info = handle.take_message(sub.msg_type, raw)
                        if info is None:
                            break
                        handler(info[0])
                        n += 1
        return n

    def poll(self) -> int:
        """Handle whatever is queued without blocking."""
        return self.spin_once(0.0)

    def close(self) -> None:
        self._stack.close()
        self._ws = None


class WtNode:
    """Base of every node: parameters, config, signals, diagnostics, fast loop."""

    #: node name (also the process name in the launcher's messages)
    NAME = "wt_node"
    #: whether the physics config is needed (False for player)
    NEEDS_CONFIG = True

    def __init__(self, argv: list[str] | None = None) -> None:
        import rclpy
        from rclpy.node import Node
        from rclpy.signals import SignalHandlerOptions

        argv = list(sys.argv if argv is None else argv)
        self.stop_signal: str | None = None
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._on_signal)
        self.node = Node(self.NAME, allow_undeclared_parameters=True,
                         automatically_declare_parameters_from_overrides=True)
        self.log = self.node.get_logger()
        self.namespace = str(self.param("namespace", schema.DEFAULT_NAMESPACE))
        self.mode = str(self.param("mode", "lockstep"))
        if self.mode not in ("lockstep", "realtime"):
            raise ConfigError(f"mode = {self.mode!r}: must be one of 'lockstep', 'realtime'")
        self.timeout = float(self.param("timeout", 10.0))
        if not self.timeout > 0:
            raise ConfigError(f"timeout = {self.timeout!r} s: out of range, allowed > 0 [s]")
        self.record = bool(self.param("record", False))
        if not self.node.has_parameter("use_sim_time"):
            self.node.declare_parameter("use_sim_time", True)
        self.config: Config | None = None
        if self.NEEDS_CONFIG:
            flat = {k: p.value for k, p in self.node.get_parameters_by_prefix("").items()}
            self.config = config_from_ros_parameters(flat)
            self.dt = self.config.simulation.step
            self.dt_ns = int(round(self.dt * 1e9))
            if abs(self.dt_ns - self.dt * 1e9) > 1e-3:
                raise ConfigError(f"simulation.step = {self.dt!r} s: must be a whole number of nanoseconds")
            self.n_steps = int(round(self.config.simulation.duration / self.dt))
            if self.n_steps < 1:
                raise ConfigError(f"simulation.duration = {self.config.simulation.duration!r} s: "
                                  f"shorter than one step ({self.dt} s)")
        self.loop = FastLoop(self.node)
        from diagnostic_msgs.msg import DiagnosticArray

        self._diag_pub = self.node.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._diag_last = 0.0
        self._diag_level_last = -1
        self.stats: dict[str, Any] = {}
        self.sim_ns = 0
        self.t_start = time.monotonic()

    # -------------------------------------------------------------------------------------------
    def param(self, name: str, default: Any) -> Any:
        """A node setting (not part of the physics config), declared with ``default`` if not given."""
        node = self.node
        if node.has_parameter(name):
            value = node.get_parameter(name).value
            if value is None:
                return default
            if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
                return float(value)
            return value
        node.declare_parameter(name, default)
        return default

    def topic(self, key: str) -> str:
        """Absolute name of topic ``key`` of :data:`..schema.TOPICS` under this node's namespace."""
        return schema.topic_name(key, self.namespace)

    def _on_signal(self, signum, _frame) -> None:
        self.stop_signal = signal.Signals(signum).name

    def check_signal(self) -> None:
        if self.stop_signal is not None:
            raise Stop(EXIT_OK, f"stopped by {self.stop_signal}")

    # -------------------------------------------------------------------------------------------
    def k_of(self, t_ns: int) -> int:
        """Step index of a stamp (exact multiple of the step in lockstep)."""
        return (t_ns + self.dt_ns // 2) // self.dt_ns

    def t_of(self, k: int) -> float:
        """Sim time [s] handed to the components' ``step`` (the in-process solver's ``k * dt``)."""
        return k * self.dt

    @staticmethod
    def set_stamp(header_or_time, t_ns: int) -> None:
        s = header_or_time.stamp if hasattr(header_or_time, "stamp") else header_or_time
        s.sec, s.nanosec = divmod(t_ns, 1_000_000_000)

    def wait_for_readers(self, pubs: list[tuple[Any, int, str]]) -> None:
        """Block (logging what is missing) until each publisher has matched ``n`` readers and the
        nodes named in ``who`` (comma-separated) are among them."""
        last_log = -1e9

        def short(p, n, who) -> bool:
            count = p.get_subscription_count()
            if count < n:
                return True
            # the count alone is not enough when another reader (e.g. the recorder, or the drivetrain
            # on /clock) matched first: the named nodes must be in the graph, and every reader of our
            # nodes already discovered must be matched by the writer too
            names = [i.node_name for i in self.node.get_subscriptions_info_by_topic(p.topic_name)]
            if any(w.strip() not in names for w in who.split(",") if w.strip()):
                return True
            return count < sum(1 for nm in names if nm in WT_NODE_NAMES)

        while True:
            missing = [(p, n, who) for p, n, who in pubs if short(p, n, who)]
            if not missing:
                return
            self.check_signal()
            now = time.monotonic()
            if now - last_log > 2.0:
                text = "; ".join(f"{p.topic_name} has {p.get_subscription_count()}/{n} readers (waiting for {who})"
                                 for p, n, who in missing)
                self.log.info(f"waiting: {text}")
                self.diagnostics(1, f"waiting for {', '.join(who for _p, _n, who in missing)}", force=True)
                last_log = now
            self.loop.spin_once(0.02)

    # -------------------------------------------------------------------------------------------
    def diagnostics(self, level: int, message: str, values: dict | None = None, force: bool = False) -> None:
        """Publish this node's status (level 0 OK, 1 WARN, 2 ERROR) at most 1/s unless forced/changed."""
        now = time.monotonic()
        if not force and level == self._diag_level_last and now - self._diag_last < 1.0:
            return
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        arr = DiagnosticArray()
        self.set_stamp(arr.header, self.sim_ns)
        st = DiagnosticStatus()
        st.level = bytes([level])
        st.name = f"wt_drivetrain/{self.NAME}"
        st.message = message
        st.hardware_id = self.namespace
        kv = {"mode": self.mode, "sim_time": f"{self.sim_ns / 1e9:.6f}",
              "wall_time": f"{now - self.t_start:.3f}"}
        kv.update(self.stats)
        if values:
            kv.update(values)
        st.values = [KeyValue(key=str(k), value=str(v)) for k, v in kv.items()]
        arr.status = [st]
        self._diag_pub.publish(arr)
        self._diag_last = now
        self._diag_level_last = level

    def reject(self, what: str, detail: str) -> None:
        """Count and report an invalid input message (never forwarded)."""
        self.stats["rejected"] = self.stats.get("rejected", 0) + 1
        self.stats["last_rejected"] = f"{what}: {detail}"
        self.log.warning(f"rejected {what}: {detail}")
        self.diagnostics(1, f"rejected invalid input {what}: {detail}", force=True)

    # -------------------------------------------------------------------------------------------
    def published(self) -> dict[str, int]:
        """Messages published so far per per-step topic (logged as ``PUBLISHED`` at exit)."""
        return {}

    def run(self) -> int:  # pragma: no cover - overridden
        raise NotImplementedError

    def linger(self, pubs, timeout_s: float = 2.0) -> None:
        """Before exiting: let reliable readers acknowledge what was published."""
        from rclpy.duration import Duration

        deadline = time.monotonic() + timeout_s
        for p in pubs:
            left = max(0.0, deadline - time.monotonic())
            try:
                p.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
            except Exception:  # noqa: BLE001 - best effort at shutdown
                pass

    def release(self, code: int = 0) -> None:
        """Finish everything the node owes before the process may end (no ROS teardown): every
        publisher's samples are acknowledged by its reliable readers (bounded wait), whichever way the
        run ended (completion, SIGINT, error).  Subclasses extend it (the recorder finalises its bag)."""
        with contextlib.suppress(Exception):
            self.linger(list(self.node.publishers), RELEASE_LINGER_S)

    def close(self, code: int = 0) -> None:
        """Release ROS resources.  Everything this node owes (published data, a finalised bag) is done
        by now, so a DDS teardown that hangs (seen rarely under load: the process logged its final
        counts and never exited) must not keep the process alive: a watchdog ends it with ``code``
        after ``SHUTDOWN_GRACE_S``, covering ``destroy_node``, ``rclpy.shutdown`` and interpreter exit."""
        import rclpy

        watchdog = threading.Timer(SHUTDOWN_GRACE_S, _force_exit, args=(int(code),))
        watchdog.daemon = True
        watchdog.start()
        self.loop.close()
        try:
            self.node.destroy_node()
        finally:
            if rclpy.ok():
                rclpy.shutdown()


#: seconds a node waits at exit for its readers to acknowledge what it published (:meth:`WtNode.release`)
RELEASE_LINGER_S = 3.0

#: seconds a node may take to tear down ROS after its work is done (see :meth:`WtNode.close`)
SHUTDOWN_GRACE_S = 10.0


def _force_exit(code: int) -> None:
    with contextlib.suppress(Exception):
        sys.stderr.write(f"shutdown did not complete within {SHUTDOWN_GRACE_S:g} s; exiting with {code}\n")
        sys.stdout.flush()
        sys.stderr.flush()
    os._exit(code)


def finite(*values: float) -> bool:
    for v in values:
        if not math.isfinite(v):
            return False
    return True


def main_for(cls: type[WtNode], argv: list[str] | None = None, hard_exit: bool = True) -> int:
    """Process entry point: build, run, report; exit codes 0 ok, 1 run error, 2 bad config.

    With ``hard_exit`` (the node executables) the process ends with ``os._exit(code)`` once the node has
    finished everything it owes (:meth:`WtNode.release`: e.g. the recorder finalises its bag) and its
    output is flushed, without the rclpy/DDS teardown: that teardown was seen to hang under load after
    all work was done, holding the GIL, so no in-process watchdog could end it.  The OS releases sockets
    and shared memory; peers notice the participant leave.  In-process callers (``wt-drivetrain play``)
    pass ``hard_exit=False`` and get the normal :meth:`WtNode.close`.
    """
    name = cls.NAME
    node = None
    code = EXIT_ERROR
    try:
        try:
            node = cls(argv)
        except (ConfigError, ValueError) as exc:
            print(f"{name}: error: {exc}", file=sys.stderr, flush=True)
            code = EXIT_CONFIG
        else:
            code = _run(node, name)
    except BaseException:  # noqa: BLE001 - a crash is reported before the process ends
        import traceback

        traceback.print_exc()
        code = EXIT_ERROR
    if node is not None:
        try:
            node.release(code)
            if not hard_exit:
                node.close(code)
        except Exception as exc:  # noqa: BLE001 - report, never hide (a bag may be unfinished)
            print(f"{name}: error during shutdown: {type(exc).__name__}: {exc}", file=sys.stderr, flush=True)
            code = code or EXIT_ERROR
    if hard_exit:
        with contextlib.suppress(Exception):
            sys.stdout.flush()
            sys.stderr.flush()
        os._exit(int(code))
    with contextlib.suppress(Exception):
        import rclpy

        if rclpy.ok():
            rclpy.shutdown()
    return int(code)


def _run(node: "WtNode", name: str) -> int:
    """Run a built node; log its final counts (read by the launcher's summary)."""
    try:
        code = node.run()
    except Stop as stop:
        code = stop.code
        if code == EXIT_OK:
            node.log.info(stop.reason)
        else:
            node.log.error(stop.reason)
            print(f"{name}: error: {stop.reason}", file=sys.stderr, flush=True)
            with contextlib.suppress(Exception):
                node.diagnostics(2, stop.reason, force=True)
                node.linger([node._diag_pub], 0.3)
    except KeyboardInterrupt:
        code = EXIT_OK
    with contextlib.suppress(Exception):
        counts = node.published()
        if counts:
            node.log.info("PUBLISHED " + " ".join(f"{t}={c}" for t, c in sorted(counts.items())))
        numbers = {k: v for k, v in node.stats.items() if isinstance(v, (int, float)) and not isinstance(v, bool)}
        if numbers:
            node.log.info("STATS " + " ".join(f"{k}={v}" for k, v in numbers.items()))
    return int(code)


def env_summary() -> str:
    return (f"ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '')} "
            f"ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE', '')}")


def parse_wrench_torque_x(data: bytes) -> tuple[int, float] | None:
    """(stamp ns, torque.x) of a raw geometry_msgs/WrenchStamped (XCDR1 little endian), else None."""
    import struct

    if len(data) < 16 or data[1] != 1:
        return None
    sec, nsec, slen = struct.unpack_from("<iII", data, 4)
    off = 12 + slen                         # body offset after frame_id (incl. NUL)
    off = (off + 7) & ~7                    # doubles align to 8 within the body
    end = 4 + off + 48
    if end > len(data):
        return None
    (tx,) = struct.unpack_from("<d", data, 4 + off + 24)
    return sec * 1_000_000_000 + nsec, tx


def parse_joint_state_pv(data: bytes):
    """(stamp ns, position, velocity) of a raw sensor_msgs/JointState (XCDR1 little endian), else None.

    position / velocity are tuples of floats; effort is not read."""
    import struct

    try:
        if data[1] != 1:
            return None
        sec, nsec, slen = struct.unpack_from("<iII", data, 4)
        o = 12 + slen                               # body offsets (after the 4-byte encapsulation)
        o = (o + 3) & ~3
        (nn,) = struct.unpack_from("<I", data, 4 + o)
        o += 4
        for _ in range(nn):
            (ln,) = struct.unpack_from("<I", data, 4 + o)
            o = (o + 4 + ln + 3) & ~3
        out = []
        for _ in range(2):
            o = (o + 3) & ~3
            (n,) = struct.unpack_from("<I", data, 4 + o)
            o += 4
            if n:
                o = (o + 7) & ~7
            out.append(struct.unpack_from(f"<{n}d", data, 4 + o))
            o += 8 * n
        return sec * 1_000_000_000 + nsec, out[0], out[1]
    except (struct.error, IndexError):
        return None
