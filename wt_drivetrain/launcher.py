"""Start the ROS system as one process per node (like ``ros2 launch``), supervise it, end it cleanly.

Used by ``wt-drivetrain launch``.  Every node gets the same ``--params-file`` list (the config files)
plus a few ``-p`` settings (mode, namespace, record, ...).  The run ends

* normally when every node has exited with status 0 (each knows the step count from the config);
* with an error as soon as any node dies with a non-zero status (named, with its exit code), or when a
  node does not finish within ``timeout`` wall seconds after the others;
* on Ctrl-C / SIGTERM of the launcher.

In every case the remaining nodes get SIGINT, then SIGTERM, then SIGKILL after grace periods.
Processes run with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a fresh ``ROS_DOMAIN_ID`` unless
one is set.
"""
from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Sequence

NODES = ("recorder_node", "clock_node", "aero_node", "generator_node", "drivetrain_node")
#: started (before the physics nodes) when the config asks for it: controller.kind reference | rosco
CONTROLLER = "controller_node"
#: name of the supervised process of ``external_controller`` (a user's controller command)
EXTERNAL = "external_controller"


def controller_kind(configs: Sequence[Path], overrides: dict | None = None) -> str:
    """``controller.kind`` of the config files with the dotted-key overrides (ConfigError if invalid)."""
    from .params import load_config

    cfg_over = {k: v for k, v in (overrides or {}).items() if "." in k}
    return load_config([str(c) for c in configs], cfg_over).controller.kind


@dataclass
class NodeProcess:
    name: str
    argv: list[str]
    proc: subprocess.Popen | None = None
    code: int | None = None
    started: float = 0.0
    ended: float = 0.0
    lines: list[str] = field(default_factory=list)


@dataclass
class LaunchResult:
    ok: bool
    message: str
    codes: dict[str, int | None]
    wall_s: float
    run_wall_s: float      # from the drivetrain's first step to its end (see the drivetrain's log)
    domain_id: str
    bag: Path | None = None
    steps: int = 0
    logs: dict[str, list[str]] = field(default_factory=dict)
    #: per node, the numeric counters it logged at exit (``STATS``): steps, overruns, stale_inputs,
    #: skipped, rejected, window_waits, ticks, drops, ...
    stats: dict[str, dict[str, float]] = field(default_factory=dict)
    #: per topic, messages published (the nodes' ``PUBLISHED`` lines) and recorded (``RECORDED``)
    published: dict[str, int] = field(default_factory=dict)
    recorded: dict[str, int] = field(default_factory=dict)
    #: the MCAP file(s) the recorder wrote (its ``BAG-FILES`` line): ``[bag]``, or ``<stem>_0.mcap``,
    #: ``<stem>_1.mcap``, ... with ``split_size`` / ``split_duration``
    bag_files: list[Path] = field(default_factory=list)

    @property
    def lost(self) -> dict[str, int]:
        """Per recorded per-step topic: published - recorded (0 everywhere = nothing lost)."""
        if not self.recorded:
            return {}
        from . import schema

        internal = tuple("/" + t.name for t in schema.TOPICS if t.internal)
        return {t: c - self.recorded.get(t, 0) for t, c in self.published.items() if not t.endswith(internal)}

    @property
    def steps_per_s(self) -> float:
        return self.steps / self.run_wall_s if self.run_wall_s > 0 else 0.0


def ros_environment(env: dict[str, str] | None = None) -> dict[str, str]:
    """Loopback discovery, a domain of its own (unless ROS_DOMAIN_ID is set), unbuffered output."""
    env = dict(os.environ if env is None else env)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    if not env.get("ROS_DOMAIN_ID"):
        env["ROS_DOMAIN_ID"] = str(random.SystemRandom().randrange(10, 100))
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _yaml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def settings_yaml(settings: dict) -> str:
    """A ROS 2 parameter file (``/**: ros__parameters:``) of dotted ``settings`` (nested by the dots)."""
    import yaml

    tree: dict = {}
    for k, v in settings.items():
        d = tree
        *head, last = str(k).split(".")
        for h in head:
            d = d.setdefault(h, {})
        d[last] = v
    return yaml.safe_dump({"/**": {"ros__parameters": tree}}, sort_keys=False)


def node_argv(name: str, configs: Sequence[Path], settings: dict, python: str | None = None,
              settings_file: Path | None = None) -> list[str]:
    """``python -m wt_drivetrain.nodes.<mod> --ros-args --params-file ... [--params-file SETTINGS] -p key:=value``

    rcl lets a later ``--params-file`` override a ``-p`` (measured: with paper.yaml + controlled.yaml,
    ``-p simulation.duration:=3.0`` lost to controlled.yaml's 60 s), so the settings are also written to
    ``settings_file`` (when given), passed after the config files."""
    mod = name[: -len("_node")]
    argv = [python or sys.executable, "-m", f"wt_drivetrain.nodes.{mod}", "--ros-args"]
    for c in configs:
        argv += ["--params-file", str(c)]
    if settings_file is not None:
        Path(settings_file).write_text(settings_yaml(settings))
        argv += ["--params-file", str(settings_file)]
    for k, v in settings.items():
        argv += ["-p", f"{k}:={_yaml_value(v)}"]
    return argv


class Launcher:
    def __init__(self, configs: Sequence[Path], *, duration: float | None = None, realtime: bool = False,
                 real_time_factor: float = 1.0, record: Path | None = None, namespace: str = "/wt",
                 overrides: dict | None = None, timeout: float = 10.0, env: dict[str, str] | None = None,
                 out: IO[str] | None = None, extra: dict[str, dict] | None = None, quiet: bool = False,
                 controller: bool | None = None, external_controller: Sequence[str] | None = None,
                 split_size: float = 0.0, split_duration: float = 0.0):
        """``split_size`` [MiB] / ``split_duration`` [s sim time]: the recorder's split limits (0 = off);
        ``controller``: start our controller_node (None = when ``controller.kind`` is reference/rosco);
        ``external_controller``: a command (argv) started with the same environment and supervised as
        ``external_controller`` (its death before the end fails the run; it gets SIGINT when the run is done)."""
        self.configs = [Path(c).resolve() for c in configs]
        self.env = ros_environment(env)
        self.out = out if out is not None else sys.stderr
        self.quiet = quiet
        self.record = Path(record).resolve() if record else None
        self.timeout = timeout
        common = {"mode": "realtime" if realtime else "lockstep", "namespace": namespace,
                  "record": bool(record), "timeout": float(timeout), "use_sim_time": True}
        if realtime:
            common["real_time_factor"] = float(real_time_factor)
        for k, v in (overrides or {}).items():
            common[k] = v
        if duration is not None:
            common["simulation.duration"] = float(duration)
        names = [n for n in NODES if n != "recorder_node" or record]
        if controller is None:
            cfg_over = dict(overrides or {})
            controller = controller_kind(self.configs, cfg_over) in ("reference", "rosco")
        if controller:
            names.insert(names.index("aero_node"), CONTROLLER)
        self.nodes: list[NodeProcess] = []
        import tempfile

        self._tmp = tempfile.TemporaryDirectory(prefix="wt_launch_")
        for n in names:
            settings = dict(common)
            if n == "recorder_node":
                settings["output"] = str(self.record)
                if split_size:
                    settings["split_size"] = float(split_size)
                if split_duration:
                    settings["split_duration"] = float(split_duration)
            settings.update((extra or {}).get(n, {}))
            self.nodes.append(NodeProcess(n, node_argv(n, self.configs, settings,
                                                       settings_file=Path(self._tmp.name) / f"{n}.yaml")))
        self.external: NodeProcess | None = None
        if external_controller:
            self.external = NodeProcess(EXTERNAL, [str(a) for a in external_controller])
        self._stop_signal: str | None = None

    # ------------------------------------------------------------------------------------------
    def _say(self, text: str) -> None:
        print(f"[launch] {text}", file=self.out, flush=True)

    def _pump(self, np_: NodeProcess) -> None:
        assert np_.proc is not None and np_.proc.stdout is not None
        for raw in np_.proc.stdout:
            line = raw.rstrip("\n")
            np_.lines.append(line)
            if not self.quiet:
                print(f"[{np_.name}] {line}", file=self.out, flush=True)

    def _on_signal(self, signum, _frame) -> None:
        self._stop_signal = signal.Signals(signum).name

    def _all(self) -> list[NodeProcess]:
        return self.nodes + ([self.external] if self.external is not None else [])

    def start(self) -> None:
        for n in ([self.external] if self.external is not None else []) + self.nodes:
            n.proc = subprocess.Popen(n.argv, env=self.env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                      text=True, bufsize=1, start_new_session=True)
            n.started = time.monotonic()
            threading.Thread(target=self._pump, args=(n,), daemon=True).start()
            self._say(f"started {n.name} (pid {n.proc.pid})")

    def _poll(self) -> None:
        for n in self._all():
            if n.code is None and n.proc is not None:
                c = n.proc.poll()
                if c is not None:
                    n.code = c
                    n.ended = time.monotonic()

    def stop_all(self, grace: float = 5.0) -> None:
        """SIGINT the running nodes, then SIGTERM, then SIGKILL."""
        for sig, wait in ((signal.SIGINT, grace), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
            running = [n for n in self._all() if n.code is None and n.proc is not None]
            if not running:
                return
            for n in running:
                try:
                    n.proc.send_signal(sig)
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + wait
            while time.monotonic() < deadline:
                self._poll()
                if all(n.code is not None for n in running):
                    break
                time.sleep(0.02)
        self._poll()

    @staticmethod
    def describe_code(code: int | None) -> str:
        if code is None:
            return "still running"
        if code < 0:
            try:
                return f"{code} ({signal.Signals(-code).name})"
            except ValueError:
                return str(code)
        return str(code)

    def run(self) -> LaunchResult:
        t0 = time.monotonic()
        old = {s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM)} \
            if threading.current_thread() is threading.main_thread() else {}
        self._say(f"ROS_DOMAIN_ID={self.env['ROS_DOMAIN_ID']} ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST")
        ok, message = True, ""
        try:
            self.start()
            first_done: float | None = None
            while True:
                time.sleep(0.02)
                self._poll()
                if self._stop_signal:
                    ok, message = False, f"interrupted by {self._stop_signal}"
                    break
                failed = [n for n in self.nodes if n.code not in (None, 0)]
                ext = self.external
                if ext is not None and ext.code is not None and not all(n.code == 0 for n in self.nodes):
                    failed.append(ext)          # an external controller that ends before the run does
                if failed:
                    f = min(failed, key=lambda n: n.ended)
                    ok = False
                    message = f"{f.name} died with exit code {self.describe_code(f.code)}"
                    reason = _error_line(f.lines)
                    if reason:
                        message += f": {reason}"
                    break
                done = [n for n in self.nodes if n.code == 0]
                if len(done) == len(self.nodes):
                    message = "all nodes finished"
                    break
                if done and first_done is None:
                    first_done = time.monotonic()
                if first_done is not None and time.monotonic() - first_done > self.timeout + 5.0:
                    late = [n.name for n in self.nodes if n.code is None]
                    ok, message = False, f"{', '.join(late)} did not finish {self.timeout + 5:.0f} s after the others"
                    break
        finally:
            self.stop_all()
            for s, h in old.items():
                signal.signal(s, h)
        wall = time.monotonic() - t0
        result = LaunchResult(ok, message, {n.name: n.code for n in self._all()}, wall, 0.0,
                              self.env["ROS_DOMAIN_ID"], self.record, logs={n.name: n.lines for n in self._all()})
        for line in next((n.lines for n in self.nodes if n.name == "drivetrain_node"), []):
            if "RUN-SUMMARY" in line:
                kv = _kv(line, "RUN-SUMMARY")
                result.steps = int(kv.get("steps", 0))
                result.run_wall_s = float(kv.get("wall", 0.0))
        for n in self.nodes:
            for line in n.lines:
                if "]: STATS " in line:
                    result.stats[n.name] = {k: _number(v) for k, v in _kv(line, "STATS").items()}
                elif "]: PUBLISHED " in line:
                    result.published.update({k: int(v) for k, v in _kv(line, "PUBLISHED").items()})
                elif "]: RECORDED " in line:
                    result.recorded = {k: int(v) for k, v in _kv(line, "]: RECORDED ").items() if k.startswith("/")}
                elif "]: BAG-FILES " in line:
                    result.bag_files = [Path(p) for p in line.split("]: BAG-FILES ", 1)[1].split()]
        return result


def _kv(line: str, marker: str) -> dict[str, str]:
    text = line.split(marker, 1)[1] if marker else line
    return dict(p.rsplit("=", 1) for p in text.split() if "=" in p)


def _number(v: str) -> float:
    try:
        return int(v)
    except ValueError:
        try:
            return float(v)
        except ValueError:
            return float("nan")


def _error_line(lines: list[str]) -> str:
    for line in reversed(lines[-50:]):
        if ": error: " in line or "[ERROR]" in line:
            return line.split(": error: ", 1)[-1].strip() if ": error: " in line else line.strip()
    return ""


#: command counters of aero/generator with a controller (docs/control.md)
CONTROL_COUNTERS = ("commands", "held_commands", "late_commands", "bad_stamp", "duplicate_commands")


def summary_text(res: LaunchResult) -> str:
    rows = [f"{'node':<16} exit code"]
    rows += [f"{n:<16} {Launcher.describe_code(c)}" for n, c in res.codes.items()]
    rows.append(f"result: {'OK' if res.ok else 'FAILED'} - {res.message}")
    rows.append(f"wall time {res.wall_s:.1f} s; drivetrain {res.steps} steps in {res.run_wall_s:.2f} s "
                f"({res.steps_per_s:.0f} steps/s); ROS_DOMAIN_ID={res.domain_id}")
    counters = []
    for node, keys in (("drivetrain_node", ("overruns", "stale_inputs", "rejected", "window_waits")),
                       ("clock_node", ("overruns",)), ("aero_node", ("skipped", "rejected")),
                       ("generator_node", ("skipped", "rejected")), ("recorder_node", ("drops",))):
        st = res.stats.get(node)
        if st:
            counters.append(f"{node.removesuffix('_node')}: " + ", ".join(f"{k} {st.get(k, 0):g}" for k in keys))
    for node, keys in (("aero_node", CONTROL_COUNTERS + ("nonfinite_pitch", "pitch_clamped")),
                       ("generator_node", CONTROL_COUNTERS + ("nonfinite_torque", "torque_clamped")),
                       ("controller_node", ("answered", "law_nonfinite", "stalled"))):
        st = res.stats.get(node)
        if st and keys[0] in st:
            counters.append(f"{node.removesuffix('_node')}: " + ", ".join(f"{k} {st.get(k, 0):g}" for k in keys))
    if counters:
        rows.append("counters: " + "; ".join(counters))
    if res.bag is not None:
        lost = {t: c for t, c in res.lost.items() if c}
        split = len(res.bag_files) > 1 or (res.bag_files and res.bag_files[0] != res.bag)
        files = f" split into {len(res.bag_files)} files {', '.join(p.name for p in res.bag_files)}" if split else ""
        rows.append(f"bag: {res.bag}{files}" + (f" ({sum(res.recorded.values())} messages recorded; "
                                          + ("nothing lost" if not lost else
                                             "LOST " + ", ".join(f"{t} {c}" for t, c in sorted(lost.items())))
                                          + ")" if res.recorded else ""))
    return "\n".join(rows)
