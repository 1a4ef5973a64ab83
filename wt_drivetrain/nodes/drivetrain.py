"""drivetrain_node: the 8-DOF torsional drive train (a thin wrapper over DrivetrainComponent).

Subscribes ``aero/wrench`` and ``generator/wrench`` (torque.x), publishes ``drivetrain/speeds`` (the
port states aero and generator need, first, on the critical path), then ``drivetrain/joint_states``,
``drivetrain/torsion`` and ``drivetrain/loads`` of the step just completed (off the critical path).

Lockstep (default): step k completes only when both torques stamped ``t_k`` are in (matched by
stamp); with ``record:=true`` it also never runs more than ``window`` steps ahead of the recorder's
acknowledgement.  Real-time (``mode:=realtime``): steps on each ``/clock`` tick with the latest
torques, counting overruns and stale inputs.

    ros2 run wt_drivetrain drivetrain_node --ros-args --params-file config/paper.yaml
"""
from __future__ import annotations

import math
import sys
import time

import numpy as np

from .. import schema
from ..contract import DrivetrainInput
from ..bags import CdrTemplate
from ..drivetrain.outputs import derived_outputs_kernel, kernel_matrices
from ._base import EXIT_OK, RELEASE_LINGER_S, Stop, WtNode, latest_qos, main_for, parse_wrench_torque_x, step_qos


NAME_KIND = "drivetrain"
#: message types the launcher's gate loads before the go (besides launcher.GATE_MESSAGES)
MESSAGES = ("geometry_msgs/msg/WrenchStamped",)


def build(config):
    """The drivetrain node's ROS-free set-up: :func:`wt_drivetrain.setup_builder.drivetrain_setup`, or with a
    controller in the loop the closed loop's (:func:`._control.build_setup`), drive-train kernels only."""
    from ._control import build_setup, controlled

    if controlled(config):
        return build_setup(config, kernels=("drivetrain",))
    from ..setup_builder import drivetrain_setup

    return drivetrain_setup(config)


def prepare(argv) -> bool:
    """Gate hook (``python -m wt_drivetrain.launcher gate``): build the set-up before the go."""
    from ..setup_builder import prepare as _prepare

    return _prepare(NAME_KIND, argv, build)


def _jointstate(names, n: int, fields, frame_id: str = ""):
    z = [0.0] * n
    return schema.joint_state(0, names, *(z if f in fields else () for f in ("position", "velocity", "effort")),
                              frame_id=frame_id)


class DrivetrainNode(WtNode):
    NAME = "drivetrain_node"

    def __init__(self, argv=None) -> None:
        super().__init__(argv)
        from geometry_msgs.msg import WrenchStamped
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState

        if not self.run_id:             # ros2 run: this node names the run; the others adopt it
            import uuid

            self.run_id = uuid.uuid4().hex[:16]
            self.run_id_b = self.run_id.encode()
            self.log.info(f"run_id '' : this run is {self.run_id!r} (the other nodes adopt it)")
            self.set_run_id_parameter()

        from ..drivetrain import DOF_NAMES

        self.window = int(self.param("window", 200))
        self.rtf = float(self.param("real_time_factor", 1.0))
        if not 1 <= self.window < 1900:
            raise ValueError(f"window = {self.window!r} steps: out of range, allowed 1 .. 1899")
        from ._control import CONTROLLER_NODE, controlled

        # the solver's set-up: identical initial state (with a controller: the in-process closed loop's), only
        # the drive-train kernels warmed up; built before the go when the launcher started us gated
        from ..setup_builder import take

        self.controlled = controlled(self.config)
        self.sim = take(NAME_KIND, self.config, build)
        kind = self.config.controller.kind
        self.controller_node = str(self.param("controller_node", CONTROLLER_NODE if kind in ("reference", "rosco")
                                              else ""))
        self.dtc = self.sim.drivetrain
        from .. import bounds

        # plausibility of the inputs (issue 12 item 3): rejected like NaN
        self.bounds = {"aero": bounds.aero_torque_bound(self.config, self.sim.surface,
                                                        self.config.simulation.duration),
                       "generator": bounds.generator_torque_bound(self.config)}
        model = self.sim.model
        self.x = self.dtc.state                     # advanced in place by the component
        self.x_prev = np.empty_like(self.x)
        self.s_hub, self.s_gen = float(self.sim.ratios[0]), float(self.sim.ratios[-1])
        self.ref_speed = float(self.sim.ref_speed)
        # the in-process solver's output kernel and matrices (derived_outputs_series): bitwise the same
        self.kmat = kernel_matrices(model)
        names = tuple(DOF_NAMES)
        el_names = tuple(e.name for e in model.elements)
        qos = step_qos() if self.mode == "lockstep" else latest_qos()
        self.qos = qos
        # pre-serialised messages; numpy views write straight into their CDR buffers (raw publish);
        # header.frame_id = the run id (fixed length, so the templates' offsets stay valid)
        rid = self.run_id
        self.c_speeds = CdrTemplate(schema.JOINT_STATE, _jointstate(("hub", "generator"), 2, ("position", "velocity"), rid))
        self.v_sp_pos, self.v_sp_vel = self.c_speeds.view("position"), self.c_speeds.view("velocity")
        self.c_js = CdrTemplate(schema.JOINT_STATE, _jointstate(names, 8, ("position", "velocity", "effort"), rid))
        self.c_tor = CdrTemplate(schema.JOINT_STATE, _jointstate(names, 8, ("position",), rid))
        ne = len(el_names)
        self.c_loads = CdrTemplate(schema.JOINT_STATE, _jointstate(el_names, ne, ("position", "effort"), rid))
        #: kernel output arguments: angle, speed, net torque, deviation, deflection, load
        self.out_views = (self.c_js.view("position"), self.c_js.view("velocity"), self.c_js.view("effort"),
                          self.c_tor.view("position"), self.c_loads.view("position"), self.c_loads.view("effort"))
        derived_outputs_kernel(self.x, 0.0, 0.0, 0.0, self.ref_speed, *self.kmat, *self.out_views)  # load/compile now
        self.p_speeds = self.publisher(JointState, self.topic("speeds"), qos)
        self.p_js = self.publisher(JointState, self.topic("joint_states"), qos)
        self.p_tor = self.publisher(JointState, self.topic("torsion"), qos)
        self.p_loads = self.publisher(JointState, self.topic("loads"), qos)
        self.torques: dict[str, dict[int, float]] = {"aero": {}, "generator": {}}
        self.latest = {"aero": (-1, math.nan), "generator": (-1, math.nan)}
        self.loop.add(self.topic("aero_wrench"), WrenchStamped, lambda m: self._on_torque("aero", m), qos, raw=True)
        self.loop.add(self.topic("generator_wrench"), WrenchStamped, lambda m: self._on_torque("generator", m), qos,
                      raw=True)
        self.ack_k = 0
        if self.record and self.mode == "lockstep":
            self.follow_recorder_ack()
        self.tick_k = -1
        if self.mode == "realtime":
            self.loop.add("/clock", Clock, self._on_clock, latest_qos())
        self.stats.update(steps=0, rejected=0, overruns=0, stale_inputs=0, window_waits=0)
        self.n_speeds = self.n_state = 0

    def published(self) -> dict[str, int]:
        return {self.topic("speeds"): self.n_speeds, **{self.topic(k): self.n_state
                                                        for k in ("joint_states", "torsion", "loads")}}

    # inputs -------------------------------------------------------------------------------------
    def _on_torque(self, which: str, data: bytes) -> None:
        parsed = parse_wrench_torque_x(data)
        if parsed is None:              # not XCDR1 little endian: the generic way
            from geometry_msgs.msg import WrenchStamped
            from rclpy.serialization import deserialize_message

            msg = deserialize_message(data, WrenchStamped)
            parsed = (schema.stamp_to_ns(msg.header.stamp), msg.wrench.torque.x)
        if not self.own(data, self.topic(which + "_wrench")):
            return
        t_ns, tq = parsed
        k = self.k_of(t_ns)
        if not math.isfinite(tq):
            self.reject(f"{which} torque", f"t={t_ns / 1e9:.6f} s: torque.x = {tq!r} (not finite)")
            return
        b = self.bounds[which]
        if not b.contains(tq):
            self.reject(f"{which} torque", f"t={t_ns / 1e9:.6f} s: torque.x = {tq!r} N*m outside the plausible "
                                           f"{b.text()}")
            return
        if self.mode == "lockstep":
            if k >= self.k:
                self.torques[which][k] = tq
        elif k >= self.latest[which][0]:
            self.latest[which] = (k, tq)

    def _on_clock(self, msg) -> None:
        self.tick_k = max(self.tick_k, self.k_of(schema.stamp_to_ns(msg.clock)))

    # outputs ------------------------------------------------------------------------------------
    def _publish_speeds(self, k: int) -> None:
        x, t = self.x, self.t_of(k)
        ref_speed = self.ref_speed
        # exactly the in-process solver's expressions for the aero / generator inputs
        self.v_sp_pos[0] = x[0] + ref_speed * self.s_hub * t
        self.v_sp_pos[1] = x[7] + ref_speed * self.s_gen * t
        self.v_sp_vel[0] = x[8] + ref_speed * self.s_hub
        self.v_sp_vel[1] = x[15] + ref_speed * self.s_gen
        if not (np.isfinite(self.v_sp_pos).all() and np.isfinite(self.v_sp_vel).all()):
            raise Stop(1, f"non-finite drive-train state at t={t:.6f} s; refusing to publish it")
        self.c_speeds.stamp(k * self.dt_ns)
        self.p_speeds.publish(self.c_speeds.data())
        self.n_speeds += 1

    def _publish_state(self, k: int, x: np.ndarray, ta: float, tg: float) -> None:
        """joint_states / torsion / loads of state ``x`` at t_k with the torques held over step k,
        computed by the solver's :func:`derived_outputs_kernel` straight into the CDR buffers."""
        t = self.t_of(k)
        views = self.out_views
        derived_outputs_kernel(x, t, ta, tg, self.ref_speed, *self.kmat, *views)
        if not math.isfinite(views[0].sum() + views[1].sum() + views[2].sum() + views[3].sum()
                             + views[4].sum() + views[5].sum()):
            raise Stop(1, f"non-finite drive-train output at t={t:.6f} s; refusing to publish it")
        t_ns = k * self.dt_ns
        for c, p in ((self.c_js, self.p_js), (self.c_tor, self.p_tor), (self.c_loads, self.p_loads)):
            c.stamp(t_ns)
            p.publish(c.data())
        self.n_state += 1
        self.sim_ns = t_ns

    # lockstep ------------------------------------------------------------------------------------
    def _wait(self, what, ready, k: int) -> None:
        """Spin until ``ready()``; error after ``timeout`` s naming what is missing."""
        if ready():
            return
        deadline = time.monotonic() + self.timeout
        while not ready():
            self.check_signal()
            self.loop.spin_once(0.05)
            if time.monotonic() > deadline:
                raise Stop(1, f"no {what()} for t={k * self.dt:.6f} s within {self.timeout:g} s "
                              f"(peer stalled or died)")
            self.diagnostics(0, "running")

    def _missing_torques(self) -> str:
        miss = [f"{w} torque ({self.topic(w + '_wrench')}, {w}_node)" for w in ("aero", "generator")
                if self.k not in self.torques[w]]
        return " and ".join(miss) or "torques"

    def run_lockstep(self) -> None:
        n = self.n_steps
        readers = [(self.p_speeds, 2, "aero_node, generator_node")]
        if self.record:
            readers += [(self.p_tor, 1, "recorder_node"), (self.p_loads, 1, "recorder_node")]
        # joint_states: clock (always: it follows this topic, whose volatile QoS gives a late reader nothing of
        # what was published before it matched -- seen once the nodes started faster: the clock missed every
        # state and never finished) (+ recorder) (+ the controller: named, or one more reader if external)
        who = ["clock_node"] + (["recorder_node"] if self.record else [])
        if self.controlled and self.controller_node:
            who.append(self.controller_node)
        readers.append((self.p_js, 1 + int(self.record) + int(self.controlled), ", ".join(who)))
        self.wait_for_readers(readers)
        self.log.info(f"inputs: {self.topic('aero_wrench')} (aero_node), {self.topic('generator_wrench')} "
                      f"(generator_node); lockstep, {n} steps of {self.dt:g} s"
                      + (f", recorder window {self.window}" if self.record else ""))
        tq_a, tq_g = self.torques["aero"], self.torques["generator"]
        self.k = 0
        self._publish_speeds(0)
        t0 = time.monotonic()
        ta = tg = 0.0
        for k in range(n):
            self.k = k
            if k not in tq_a or k not in tq_g:
                self._wait(self._missing_torques, lambda: k in tq_a and k in tq_g, k)
            ta, tg = tq_a.pop(k), tq_g.pop(k)
            self.x_prev[:] = self.x
            self.dtc.step(self.t_of(k), self.dt, DrivetrainInput(ta, tg))
            if k + 1 < n:
                if self.record and k + 1 - self.ack_k > self.window:
                    self.stats["window_waits"] += 1
                    self._wait(lambda: f"recorder acknowledgement on {self.topic('recorder_ack')} (recorder_node)",
                               lambda: k + 1 - self.ack_k <= self.window, k + 1)
                self._publish_speeds(k + 1)
            self._publish_state(k, self.x_prev, ta, tg)
            self.stats["steps"] = k + 1
            self.diagnostics(0, "running")
        self.k = n
        self._publish_state(n, self.x, ta, tg)
        if self.record:
            # the recorder has every message of the run before we may exit: a loaded recorder ran ~50 steps
            # behind when two test suites shared the machine, and the 1 s release linger lost those states
            self._wait(lambda: f"recorder acknowledgement of the last step on {self.topic('recorder_ack')} "
                               f"(recorder_node)", lambda: self.ack_k >= n, n)
        wall = time.monotonic() - t0
        self.log.info(f"RUN-SUMMARY steps={n} wall={wall:.4f} steps_per_s={n / wall:.1f} "
                      f"rejected={self.stats['rejected']} window_waits={self.stats['window_waits']}")

    # real time ----------------------------------------------------------------------------------
    def run_realtime(self) -> None:
        n = self.n_steps
        readers = [(self.p_speeds, 2, "aero_node, generator_node"),
                   (self.p_js, 2 if self.record else 1, "clock_node, recorder_node" if self.record else "clock_node")]
        if self.record:
            readers += [(self.p_tor, 1, "recorder_node"), (self.p_loads, 1, "recorder_node")]
        self.wait_for_readers(readers)      # the clock starts pacing on our first state
        self.k = 0
        self._publish_speeds(0)
        self.log.info("real-time mode: waiting for the first torques, then following /clock (clock_node)")
        self._wait(self._missing_torques_rt, lambda: self.latest["aero"][0] >= 0 and self.latest["generator"][0] >= 0, 0)
        t0 = time.monotonic()
        last_tick_wall = time.monotonic()
        ta = tg = 0.0
        (_ka, ta), (_kg, tg) = self.latest["aero"], self.latest["generator"]
        self._publish_state(0, self.x, ta, tg)     # tells clock_node to start pacing
        self._published0 = True
        while self.k < n:
            self.check_signal()
            self.loop.spin_once(0.05)
            now = time.monotonic()
            if self.tick_k <= self.k:
                if now - last_tick_wall > self.timeout:
                    raise Stop(1, f"no /clock tick after t={self.k * self.dt:.6f} s within {self.timeout:g} s "
                                  "(clock_node stalled or died)")
                self.diagnostics(0, "running")
                continue
            last_tick_wall = now
            target = min(self.tick_k, n)
            if target - self.k > 1:
                self.stats["overruns"] += target - self.k - 1
            while self.k < target:
                k = self.k
                (ka, ta), (kg, tg) = self.latest["aero"], self.latest["generator"]
                if ka < k or kg < k:
                    self.stats["stale_inputs"] += 1
                self.x_prev[:] = self.x
                self.dtc.step(self.t_of(k), self.dt, DrivetrainInput(ta, tg))
                self.k = k + 1
                if self.k < n:
                    self._publish_speeds(self.k)
                if k > 0:
                    self._publish_state(k, self.x_prev, ta, tg)
                self.stats["steps"] = self.k
            level = 1 if self.stats["overruns"] or self.stats["stale_inputs"] else 0
            self.diagnostics(level, "running (real time)")
        self._publish_state(n, self.x, ta, tg)
        wall = time.monotonic() - t0
        self.log.info(f"RUN-SUMMARY steps={n} wall={wall:.4f} steps_per_s={n / wall:.1f} "
                      f"overruns={self.stats['overruns']} stale_inputs={self.stats['stale_inputs']} "
                      f"rejected={self.stats['rejected']}")

    def _missing_torques_rt(self) -> str:
        return " and ".join(f"{w} torque ({w}_node)" for w in ("aero", "generator") if self.latest[w][0] < 0)

    def run(self) -> int:
        self.k = 0
        if self.mode == "lockstep":
            self.run_lockstep()
        else:
            self.run_realtime()
        self.diagnostics(0, "run complete", force=True)
        if self.mode == "lockstep":
            self.delivered = self._final_delivery()
        return EXIT_OK

    # exit ---------------------------------------------------------------------------------------
    def _final_delivery(self) -> dict[str, frozenset[str]]:
        """After a completed lockstep run (:attr:`WtNode.delivered`): aero and generator answered the last
        ``speeds``; the recorder acknowledged the last step (waited for in :meth:`run_lockstep`); the clock node
        holds the last state once ``/clock`` reached its stamp (seen on this node's TimeSource; waited for at
        most :data:`RELEASE_LINGER_S`, else the clock node is left to the DDS acknowledgement)."""
        js = {"recorder_node"} if self.record else set()
        if self.wait_sim_time(self.n_steps * self.dt_ns, RELEASE_LINGER_S):
            js.add("clock_node")
        rec = frozenset(("recorder_node",) if self.record else ())
        return {self.p_speeds.topic_name: frozenset(("aero_node", "generator_node")),
                self.p_js.topic_name: frozenset(js), self.p_tor.topic_name: rec, self.p_loads.topic_name: rec}


def main(argv=None) -> int:
    return main_for(DrivetrainNode, argv)


if __name__ == "__main__":
    sys.exit(main())
