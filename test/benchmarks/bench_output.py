"""Output and analysis at solver speed (issue 13): `simulate --out` end to end, `analyze` of its bag,
peak memory, beside the machine's own limits measured in the same run (sequential disk write of the
bag's size, zstd compression of its bytes).  Everything runs through the venv's CLI under
/usr/bin/time -v (peak RSS of the process)."""
from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
CLI = str(Path(sys.executable).parent / "wt-drivetrain")
CONFIGS = [str(REPO / "config" / "paper.yaml"), str(REPO / "config" / "generating.yaml")]


def _timed(args: list[str]) -> tuple[float, float, float]:
    """(wall s, peak RSS MiB, CPU s = user + system of all its threads) of one CLI run."""
    t0 = time.perf_counter()
    p = subprocess.run(["/usr/bin/time", "-v", *args], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if p.returncode:
        raise RuntimeError(f"{' '.join(args)} failed: {p.stderr[-2000:]}")
    rss = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", p.stderr).group(1)) / 1024
    cpu = sum(float(re.search(rf"{k} time \(seconds\): ([0-9.]+)", p.stderr).group(1)) for k in ("User", "System"))
    return wall, rss, cpu


def _simulate(duration: float, out: Path) -> tuple[float, float, float]:
    return _timed([CLI, "simulate", *CONFIGS, "--duration", str(duration), "--wind", "turbulent",
                   "--out", str(out), "--no-progress", "--json"])


def _disk_write(path: Path, size: int) -> float:
    """Sequential write of ``size`` bytes (8 MiB writes, fsync at the end) [MB/s]."""
    block = os.urandom(8 << 20)
    t0 = time.perf_counter()
    with open(path, "wb") as f:
        left = size
        while left > 0:
            f.write(block[:min(left, len(block))])
            left -= len(block)
        f.flush()
        os.fsync(f.fileno())
    dt = time.perf_counter() - t0
    path.unlink()
    return size / dt / 1e6


def _zstd_speed(bag: Path, limit: int = 256 << 20, level: int = -3) -> tuple[float, int]:
    """zstd (``level``: -3 is the solver's bag writer's, one thread) compression speed of the bag's own
    chunk bytes, cut into the writer's 256 KiB chunks [MB/s], and the bag's uncompressed record bytes."""
    import zstandard

    from wt_drivetrain.bags import McapFile, ReadReport

    chunks, total, uncompressed = [], 0, 0
    with McapFile(bag) as mf:
        for ci in mf.summary.chunk_indexes:
            uncompressed += ci.uncompressed_size
        for blk in mf.blocks(ReadReport(bag)):
            if total < limit:
                b = blk.buf.tobytes()
                chunks.append(b)
                total += len(b)
    chunks = [b[i:i + (256 << 10)] for b in chunks for i in range(0, len(b), 256 << 10)]
    c = zstandard.ZstdCompressor(level=level, write_checksum=True)
    t0 = time.perf_counter()
    for b in chunks:
        c.compress(b)
    return total / (time.perf_counter() - t0) / 1e6, uncompressed


def run() -> list[dict]:
    rows = []
    with tempfile.TemporaryDirectory(prefix="wt_bench_out_") as d:
        d = Path(d)
        _simulate(2.0, d / "warm")                      # numba cache, surface cache
        # best of 2 (of 3 for analyze): the host's other tenants make single runs vary by up to 2x; the
        # fastest run is the program's own cost (every run is listed in the note)
        s2 = [_simulate(2.0, d / "s2") for _ in range(2)]
        w60, r60, _ = _simulate(60.0, d / "s60")
        s600 = [_simulate(600.0, d / "s600") for _ in range(2)]
        w2, r2, c2 = min(s2)
        w600, r600, c600 = min(s600)
        r600 = max(r for _, r, _ in s600)
        bag = d / "s600" / "run.mcap"
        size = bag.stat().st_size
        rtf = (600 - 2) / (w600 - w2)
        rows.append({"name": "simulate --out, 600 s full rate, every topic, end to end", "value": rtf,
                     "unit": "x real time", "note": f"target >= 100x: (600 - 2) / (wall(600 s) {w600:.2f} s - "
                                                    f"wall(2 s) {w2:.2f} s), best of 2 (600 s: "
                                                    f"{', '.join(f'{w:.2f}' for w, _, _ in s600)} s; 2 s: "
                                                    f"{', '.join(f'{w:.2f}' for w, _, _ in s2)} s); bag "
                                                    f"{size / 2**20:.0f} MiB zstd; "
                                                    f"CPU(600 s) - CPU(2 s) {c600 - c2:.2f} s on 2 cores"})
        rows.append({"name": "simulate --out peak RSS, 60 s / 600 s", "value": r600, "unit": "MiB",
                     "note": f"target <= 600 MiB, flat: 60 s {r60:.0f} MiB, 600 s {r600:.0f} MiB, 2 s {r2:.0f} MiB"})
        an = [_timed([CLI, "analyze", str(bag), "--json"]) for _ in range(3)]
        wa, _, ca = min(an)
        ra = max(r for _, r, _ in an)
        rows.append({"name": "analyze of the 600 s bag", "value": 600.0 / wa, "unit": "simulated s per wall s",
                     "note": f"target >= 100; {wa:.2f} s wall, best of 3 ({', '.join(f'{w:.2f}' for w, _, _ in an)} s; "
                             f"process start and summary included), peak RSS {ra:.0f} MiB (target <= 600 MiB), "
                             f"CPU {ca:.2f} s (its coupled-modes helper process included)"})
        wi, _, _ = _timed([CLI, "info", str(bag), "--quick"])
        rows.append({"name": "info --quick of the 600 s bag (summary only)", "value": wi, "unit": "s", "note": ""})
        disk = _disk_write(d / "disk.bin", size)
        zs, raw = _zstd_speed(bag)
        z1, _ = _zstd_speed(bag, level=1)
        rows.append({"name": "machine limit: sequential disk write of the bag's size", "value": disk, "unit": "MB/s",
                     "note": f"{size / 1e6:.0f} MB in {size / 1e6 / disk:.2f} s (floor of any writer of this bag)"})
        rows.append({"name": "machine limit: zstd level -3 (the writer's) compression of the bag's bytes (1 thread)",
                     "value": zs, "unit": "MB/s",
                     "note": f"{raw / 1e6:.0f} MB of records: {raw / 1e6 / zs:.2f} s on one core "
                             f"= {600 / (raw / 1e6 / zs):.0f}x real time if compression were all; level 1: {z1:.0f} MB/s "
                             f"({raw / 1e6 / z1:.2f} s); the writer compresses in 2 threads beside the solver"})
    return rows


if __name__ == "__main__":
    for r in run():
        print(f"{r['name']}: {r['value']:.4g} {r['unit']}  {r['note']}")
