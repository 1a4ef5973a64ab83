"""ROS benchmarks: rclpy ping-pong round trip, lockstep steps/s of the full system with the recorder,
recorder throughput and CPU share (all in the same run, on this machine)."""
from __future__ import annotations

import os
import random
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]

PONG = r"""
import rclpy
from rclpy.node import Node
from std_msgs.msg import Header
from wt_drivetrain.nodes._base import step_qos
rclpy.init(); n = Node("pong")
pub = n.create_publisher(Header, "/bench/pong", step_qos())
n.create_subscription(Header, "/bench/ping", lambda m: pub.publish(m), step_qos())
print("ready", flush=True)
try:
    rclpy.spin(n)
except BaseException:
    pass
"""


def _env():
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(random.SystemRandom().randrange(10, 100))
    return env


def ping_pong(n: int = 2000) -> float:
    """Mean round trip [ms] publish -> other process -> back (rclpy, SingleThreadedExecutor)."""
    env = _env()
    os.environ.update({k: env[k] for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID")})
    pong = subprocess.Popen([sys.executable, "-c", PONG], env=env, stdout=subprocess.PIPE, text=True)
    try:
        assert pong.stdout.readline().strip() == "ready"
        import rclpy
        from rclpy.node import Node
        from std_msgs.msg import Header

        from wt_drivetrain.nodes._base import step_qos

        rclpy.init()
        node = Node("ping")
        got = []
        pub = node.create_publisher(Header, "/bench/ping", step_qos())
        node.create_subscription(Header, "/bench/pong", lambda m: got.append(1), step_qos())
        while pub.get_subscription_count() < 1 or node.count_publishers("/bench/pong") < 1:
            rclpy.spin_once(node, timeout_sec=0.05)
        time.sleep(0.5)
        msg = Header()
        for _ in range(100):                          # warm up
            pub.publish(msg)
            while not got:
                rclpy.spin_once(node, timeout_sec=1.0)
            got.clear()
        t0 = time.perf_counter()
        for _ in range(n):
            pub.publish(msg)
            while not got:
                rclpy.spin_once(node, timeout_sec=1.0)
            got.clear()
        rt = (time.perf_counter() - t0) / n * 1e3
        node.destroy_node()
        rclpy.shutdown()
        return rt
    finally:
        pong.kill()
        pong.wait()


def lockstep(duration: float = 10.0) -> dict:
    from wt_drivetrain.launcher import Launcher

    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "bench.mcap"
        res = Launcher([REPO / "config" / "paper.yaml"], duration=duration, record=bag, env=_env(), quiet=True).run()
        if not res.ok:
            raise RuntimeError(res.message)
        line = next(l for l in res.logs["recorder_node"] if "RECORDED" in l)
        msgs = int(re.search(r"RECORDED (\d+)", line).group(1))
        cpu = float(re.search(r"cpu_s=([\d.]+)", line).group(1))
        size = bag.stat().st_size
        return {"steps_per_s": res.steps_per_s, "run_wall": res.run_wall_s, "messages": msgs, "bytes": size,
                "recorder_cpu_s": cpu, "steps": res.steps}


def run() -> list[dict]:
    rt = ping_pong()
    ls = lockstep()
    w = ls["run_wall"]
    note = f"paper turbine, 10 s sim at 1 kHz, 5 node processes + recorder on {os.cpu_count()} cores"
    return [
        {"name": "rclpy ping-pong round trip (2 processes)", "value": rt, "unit": "ms",
         "note": "publish -> other process -> back, std_msgs/Header, same run as below"},
        {"name": "lockstep full system with recorder", "value": ls["steps_per_s"], "unit": "steps/s",
         "note": f"{note}; target >= 1000 (real time at 1 kHz); {1e3 / ls['steps_per_s']:.3f} ms/step vs "
                 f"{rt:.3f} ms round trip"},
        {"name": "recorder throughput", "value": ls["messages"] / w, "unit": "messages/s",
         "note": f"{ls['messages']} messages in {w:.2f} s of lockstep run (zero loss: counts checked in tests)"},
        {"name": "recorder throughput (bag bytes, zstd)", "value": ls["bytes"] / w / 1e6, "unit": "MB/s",
         "note": f"{ls['bytes'] / 1e6:.2f} MB bag"},
        {"name": "recorder CPU share during lockstep run", "value": 100 * ls["recorder_cpu_s"] / w, "unit": "% of one core",
         "note": "recorder process CPU time (incl. start-up) / run wall time"},
    ]


if __name__ == "__main__":
    for r in run():
        print(r)
