"""Common loop of the nodes that answer the drivetrain's state (aero, generator).

Lockstep: every state stamped ``t_k`` is answered exactly once, in step order, with outputs stamped
``t_k`` (the values held over ``[t_k, t_k+1]``); a gap in the stamps is an error (cannot happen with
the reliable QoS), a repeated stamp is ignored.  Real-time: only the newest state is answered, skipped
states are counted as staleness.  The node exits 0 after answering the last step of the run.
"""
from __future__ import annotations

import math
import time

from .. import schema
from ._base import EXIT_OK, STALL_MARGIN_S, Stop, WtNode, latest_qos, parse_joint_state_pv, step_qos


class ResponderNode(WtNode):
    #: (topic key, message class name, readers needed besides the recorder)
    OUTPUTS: tuple[tuple[str, str, int], ...] = ()
    #: who reads our main output (for the waiting message)
    CONSUMER = "drivetrain_node"

    def __init__(self, argv=None) -> None:
        super().__init__(argv)
        from sensor_msgs.msg import JointState

        from ._control import CONTROLLER_NODE, controlled

        self.dof_names = ("hub", "generator")
        self.controlled = controlled(self.config)
        self.sim = self.build()
        kind = self.config.controller.kind
        #: the controller node whose readers we wait for ('' = an external one of unknown name)
        self.controller_node = str(self.param("controller_node", CONTROLLER_NODE if kind in ("reference", "rosco")
                                              else ""))
        qos = step_qos() if self.mode == "lockstep" else latest_qos()
        self.pubs = {}
        for key, cls, _n in self.outputs():
            self.pubs[key] = self.publisher(_cls(cls), self.topic(key), qos)
        self.pending: dict[int, object] = {}
        self.next_k = 0
        self.answered = -1
        self.stats.update(steps=0, skipped=0, rejected=0)
        self.loop.add(self.topic("speeds"), JointState, self._on_state, qos, raw=True)
        from .. import bounds

        self.speed_bounds = bounds.speed_bounds(self.config, self.config.simulation.duration)
        self.ack_k = -1
        if self.record and self.mode == "lockstep":       # the recorder's acknowledgements: see _final_delivery
            self._ack_sub = self.follow_recorder_ack()
        self.setup()
        if self.run_id_b:
            self.on_run_id()

    def _final_delivery(self) -> dict:
        """After a completed lockstep run (:attr:`WtNode.delivered`): the drivetrain holds our last output
        once ``/clock`` reached the last state's stamp (the drivetrain publishes that state only after it took
        our output of the last step, and the clock node ticks on it); the recorder holds every output once it
        acknowledged the last step (its acknowledgement counts our topics too).  The clock is waited for at
        most :data:`RELEASE_LINGER_S`; the recorder up to the run's ``timeout``: a loaded recorder may need a
        retransmission of samples it lost, which only this process can send (leaving after 1 s lost the last
        200 steps of a recorded run under load 12, and with them the run: the drivetrain waits for the same
        acknowledgement).  A reader without evidence is left to the DDS acknowledgement."""
        from ._base import RELEASE_LINGER_S

        # the run is over: take no more inputs (a controller's command answering the last state must not be
        # counted), keep only the evidence (the TimeSource's /clock, the recorder's acknowledgements)
        ack_sub = getattr(self, "_ack_sub", None)
        for sub in list(self.node.subscriptions):
            if sub is not ack_sub and sub.topic_name != "/clock":
                self.node.destroy_subscription(sub)
        deadline = time.monotonic() + RELEASE_LINGER_S
        t_end = self.n_steps * self.dt_ns
        consumer = self.wait_sim_time(t_end, RELEASE_LINGER_S)
        recorder = False
        if self.record:
            recorder = self.wait_recorder_ack(self.n_steps, max(deadline - time.monotonic(), self.timeout))
        out = {}
        for key, _c, n in self.outputs():
            who = ({self.CONSUMER} if n and consumer else set()) | ({"recorder_node"} if recorder else set())
            out[self.pubs[key].topic_name] = frozenset(who)
        return out

    def published(self) -> dict[str, int]:
        return {self.topic(key): self.stats["steps"] for key, _c, _n in self.outputs()}

    def outputs(self) -> tuple:
        """(topic key, message class name, readers needed besides the recorder) of this run."""
        return self.OUTPUTS

    # hooks ---------------------------------------------------------------------------------------
    def build(self):
        """The node's ROS-free set-up (:mod:`wt_drivetrain.setup_builder`): the in-process solver's initial
        values, only this node's kernels warmed up; built before the go when the launcher started us gated."""
        raise NotImplementedError

    def setup(self) -> None:
        """Build the component (and the command inputs)."""
        raise NotImplementedError

    def on_run_id(self) -> None:
        """Build the pre-serialised output messages (their header.frame_id is the run id)."""
        raise NotImplementedError

    def answer(self, k: int, t_ns: int, velocity, position) -> None:
        """Step the component for state ``k`` and publish the outputs stamped ``t_ns``."""
        raise NotImplementedError

    # -------------------------------------------------------------------------------------------
    def _on_state(self, data: bytes) -> None:
        if not self.run_id_b:
            self.adopt_run_id(data)
        if not self.own(data, self.topic("speeds")):
            return
        parsed = parse_joint_state_pv(data)
        if parsed is None:              # not XCDR1 little endian: the generic way
            from rclpy.serialization import deserialize_message
            from sensor_msgs.msg import JointState

            m = deserialize_message(data, JointState)
            parsed = (schema.stamp_to_ns(m.header.stamp), tuple(m.position), tuple(m.velocity))
        t_ns, position, velocity = parsed
        k = self.k_of(t_ns)
        if k < self.next_k:
            return                      # duplicate / old: already answered
        if len(velocity) != len(self.dof_names) or len(position) != len(self.dof_names):
            self.reject("drivetrain state", f"t={t_ns / 1e9:.6f} s: {len(velocity)} speeds, "
                        f"{len(position)} angles, expected {len(self.dof_names)}")
            return
        if not all(math.isfinite(v) for v in velocity) or not all(math.isfinite(v) for v in position):
            self.reject("drivetrain state", f"t={t_ns / 1e9:.6f} s: non-finite value")
            return
        for name, v, b in zip(self.dof_names, velocity, self.speed_bounds):
            if not b.contains(v):
                self.reject("drivetrain state", f"t={t_ns / 1e9:.6f} s: {name} speed {v!r} rad/s outside the "
                                                f"plausible {b.text()}")
                return
        msg = (position, velocity)
        if self.mode == "realtime":
            self.pending.clear()
        self.pending[k] = msg

    def _process(self) -> None:
        if self.mode == "realtime":
            if not self.pending:
                return
            k = max(self.pending)
            msg = self.pending.pop(k)
            self.stats["skipped"] += max(0, k - self.next_k)
            self._answer(k, msg)
            return
        while self.next_k in self.pending:
            self._answer(self.next_k, self.pending.pop(self.next_k))
        if self.pending and min(self.pending) > self.next_k:
            gap = min(self.pending)
            raise Stop(1, f"lockstep gap: got the drivetrain state for t={gap * self.dt:.6f} s before "
                          f"t={self.next_k * self.dt:.6f} s (message lost?)")

    def _answer(self, k: int, msg) -> None:
        t_ns = k * self.dt_ns
        self.sim_ns = t_ns
        self.answer(k, t_ns, msg[1], msg[0])
        self.answered = k
        self.next_k = k + 1
        self.stats["steps"] += 1
        self.last_progress = time.monotonic()

    #: outputs a controller reads (docs/control.md contract): one more reader when it is named
    MEASUREMENTS: tuple[str, ...] = ()

    def readers(self) -> list:
        out = []
        for key, _c, n in self.outputs():
            who = [self.CONSUMER] if n else []
            if self.controlled and self.controller_node and key in self.MEASUREMENTS:
                n += 1
                who.append(self.controller_node)
            if self.record:
                n += 1
                who.append("recorder_node")
            if n > 0:
                out.append((self.pubs[key], n, ", ".join(who)))
        return out

    def run(self) -> int:
        # in both modes: the answer to the drivetrain's first state is required (lockstep: every one; real
        # time: the first torques start the run), and a reliable volatile writer sends nothing to a reader
        # it has not matched yet (seen in real time: the generator's first torque lost, the drivetrain waited
        # its timeout); the drivetrain waits for its own readers the same way
        self.wait_for_readers(self.readers())
        if self.mode == "lockstep":
            command = getattr(self, "command", None)
            if command is not None and command.required and getattr(self, "command_sub", None) is not None:
                self.wait_for_writers([(self.command_sub, self.controller_node or "the external controller")])
        self.log.info(f"ready ({self.mode}); waiting for the drivetrain state on {self.topic('speeds')} "
                      f"(drivetrain_node)")
        last_log = time.monotonic()
        self.last_progress = time.monotonic()
        final = self.n_steps - 1
        while True:
            self.check_signal()
            self.loop.spin_once(0.05)
            self._process()
            now = time.monotonic()
            if self.answered >= final:
                self.log.info(f"run complete: answered {self.stats['steps']} steps up to "
                              f"t={self.answered * self.dt:.6f} s")
                self.diagnostics(0, "run complete", force=True)
                if self.mode == "lockstep":
                    self.delivered = self._final_delivery()
                return EXIT_OK
            if self.answered < 0:
                self.check_graph()
                if now - last_log > 5.0:
                    self.log.info(f"waiting for the drivetrain state on {self.topic('speeds')} "
                                  f"(drivetrain_node)")
                    self.diagnostics(1, "waiting for drivetrain_node", force=True)
                    last_log = now
                continue
            if now - self.last_progress > self.timeout + STALL_MARGIN_S:
                # later than the drivetrain's own timeout: the node that knows which input is missing
                # reports first (issue 12 item 5)
                raise Stop(1, f"no drivetrain state for t={self.next_k * self.dt:.6f} s on "
                              f"{self.topic('speeds')} within {self.timeout + STALL_MARGIN_S:g} s "
                              f"(drivetrain_node stalled or died)")
            self.diagnostics(0, "running")


def _cls(name: str):
    from ._base import message_class

    return message_class(name)
