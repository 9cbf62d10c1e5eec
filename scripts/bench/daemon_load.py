#!/usr/bin/env python3
"""tire-daemon under its real load: four simulated wheels at 8 kHz on pseudo-terminals.

The sensor nodes run in their own process (``sensor-feeder``: tire-sim, run before streaming
unless ``--live-feeder``, + frame encoder at sensor pace, all data simulated) and the daemon
reads the pty slaves with ``--serial``, as it
would read a BLE dongle, so the CPU and memory measured are the daemon's alone. A
``latency-subscriber`` on the daemon's estimate service records, for every estimate, host
receipt minus the payload's ``monotonic_ns`` (when the daemon's serial reader received the
bytes that completed the pass): the real daemon's receive → subscriber latency. The daemon's
own histograms (``--latency-report``: the loop's wait that saw the bytes returned →
published, split into queue wait and process + publish, timestamps taken inside the daemon)
are read back into the result. The part no timestamp inside the daemon sees, a byte's wait in
the kernel before the loop's wait returns, is measured after the run by
``latency-publisher pty-wake`` (pty write → the daemon's own poller returns, same
scheduling as the daemon) and reported beside it. ``--realtime`` runs the daemon with
``--realtime`` (SCHED_FIFO + mlockall) and the probe under ``chrt -f``.

CPU share: utime + stime from /proc/<pid>/stat over a steady window (after start-up),
divided by the wall time of the window; per thread from /proc/<pid>/task/*/stat. Peak RSS:
VmHWM from /proc/<pid>/status just before the daemon exits. Writes JSON (``--out``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

CLK_TCK = os.sysconf("SC_CLK_TCK")


def cpu_ticks(pid: int, tid: int | None = None) -> tuple[str, int]:
    path = f"/proc/{pid}/task/{tid}/stat" if tid else f"/proc/{pid}/stat"
    with open(path) as f:
        text = f.read()
    name = text[text.index("(") + 1 : text.rindex(")")]
    fields = text[text.rindex(")") + 2 :].split()
    # fields[0] is field 3 (state); utime = field 14, stime = field 15.
    return name, int(fields[11]) + int(fields[12])


def threads(pid: int) -> dict[int, tuple[str, int]]:
    out = {}
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            out[int(tid)] = cpu_ticks(pid, int(tid))
        except (FileNotFoundError, ProcessLookupError):
            pass
    return out


def wakeups(pid: int) -> int:
    """Voluntary context switches of every thread of `pid`: each is one sleep (and so one
    wake-up) of a thread that waited for input or a timer."""
    total = 0
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            with open(f"/proc/{pid}/task/{tid}/status") as f:
                for line in f:
                    if line.startswith("voluntary_ctxt_switches:"):
                        total += int(line.split()[1])
        except (FileNotFoundError, ProcessLookupError):
            pass
    return total


def status_kib(pid: int, key: str) -> int:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith(key + ":"):
                return int(line.split()[1])
    raise KeyError(key)


def write_result(result: dict, out: str | None) -> None:
    """The result as JSON into `out`, or on stdout."""
    text = json.dumps(result, indent=2)
    if out:
        with open(out, "w") as f:
            f.write(text)
    else:
        print(text)


def window(a, pid: int) -> dict:
    """CPU share and wake-ups of `pid` over the measured window, after the warm-up."""
    time.sleep(a.warmup_s)
    _, c0 = cpu_ticks(pid)
    v0 = wakeups(pid)
    w0 = time.monotonic()
    time.sleep(a.duration_s)
    _, c1 = cpu_ticks(pid)
    v1 = wakeups(pid)
    wall = time.monotonic() - w0
    return {"window_s": wall, "cpu_percent_of_one_core": (c1 - c0) / CLK_TCK / wall * 100.0,
            "wakeups_per_s": (v1 - v0) / wall}


def read_floor(a, bins: str, feeder, ptys: list[str], total_s: float) -> int:
    """`--floor`: the poller and reads alone, measured as the daemon is."""
    cmd = [f"{bins}/examples/latency-publisher", "read-floor", "--duration-s", str(total_s)]
    for p in ptys:
        cmd += ["--serial", p]
    reader = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    time.sleep(0.5)
    feeder.stdin.write("go\n")
    feeder.stdin.flush()
    result = {"mode": "read-floor", "wheels": 4, "sample_rate_hz": 8000, "speed_kmh": a.speed_kmh,
              "data": "simulated (tire-sim) sensor nodes in a separate process, on ptys"}
    result.update(window(a, reader.pid))
    out, _ = reader.communicate(timeout=60)
    feeder.terminate()
    feeder.wait(timeout=60)
    result["reader_summary"] = out.strip()
    print(f"read floor: CPU {result['cpu_percent_of_one_core']:.2f} % of one core, "
          f"{result['wakeups_per_s']:.0f} wake-ups/s ({out.strip()})", file=sys.stderr)
    write_result(result, a.out)
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bin-dir", required=True, help="directory with tire-daemon and the examples")
    ap.add_argument("--duration-s", type=float, default=60.0, help="measured window, s")
    ap.add_argument("--warmup-s", type=float, default=5.0)
    ap.add_argument("--speed-kmh", type=float, default=50.0)
    ap.add_argument("--model", default=None)
    ap.add_argument("--realtime", action="store_true", help="daemon with --realtime, probe under chrt -f")
    ap.add_argument("--read-budget-ms", type=float, default=0.0,
                    help="daemon with --read-budget-ms (reads batched: at most one wake-up per budget)")
    ap.add_argument("--idle-hold-ms", type=float, default=0.0,
                    help="daemon with --idle-hold-ms (wheels with no pass near read once per hold)")
    ap.add_argument("--live-feeder", action="store_true",
                    help="sensor-feeder simulates while streaming, beside the daemon (default: before)")
    ap.add_argument("--floor", action="store_true",
                    help="instead of the daemon, `latency-publisher read-floor`: the daemon's poller and "
                         "serial reads alone on the same ptys (no decode, chain or publishing)")
    ap.add_argument("--out")
    a = ap.parse_args()

    bins = a.bin_dir
    service = f"bench/load/{os.getpid()}"
    total_s = a.warmup_s + a.duration_s + 3.0
    feeder = subprocess.Popen(
        [f"{bins}/examples/sensor-feeder", "--wheels", "4", "--speed-kmh", str(a.speed_kmh),
         "--duration-s", str(total_s + 5.0)] + (["--live"] if a.live_feeder else []),
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    ptys = []
    for line in feeder.stdout:
        line = line.strip()
        if line == "ready":
            break
        ptys.append(line)
    assert len(ptys) == 4, f"feeder gave {ptys}"
    if a.floor:
        return read_floor(a, bins, feeder, ptys, total_s)
    report = f"/tmp/{service.replace('/', '_')}_latency.json"
    cmd = [f"{bins}/tire-daemon", "--quiet", "--service", service,
           "--status-service", f"{service}/status", "--duration", str(total_s),
           "--latency-report", report]
    if a.model:
        cmd += ["--model", a.model]
    if a.realtime:
        cmd += ["--realtime"]
    if a.read_budget_ms > 0:
        cmd += ["--read-budget-ms", str(a.read_budget_ms)]
    if a.idle_hold_ms > 0:
        cmd += ["--idle-hold-ms", str(a.idle_hold_ms)]
    for p in ptys:
        cmd += ["--serial", p]
    daemon = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
    time.sleep(1.0)
    sub_out = f"/tmp/{service.replace('/', '_')}_sub.json"
    sub = subprocess.Popen(
        [f"{bins}/examples/latency-subscriber", "--service", service, "--out", sub_out,
         "--label", "daemon_receive_to_subscriber", "--idle-exit-ms", "3000",
         "--max-s", str(total_s + 10)],
        stdout=subprocess.PIPE, text=True)
    assert sub.stdout.readline().strip() == "ready"
    feeder.stdin.write("go\n")
    feeder.stdin.flush()
    t_go = time.monotonic()

    time.sleep(a.warmup_s)
    _, c0 = cpu_ticks(daemon.pid)
    th0 = threads(daemon.pid)
    v0 = wakeups(daemon.pid)
    w0 = time.monotonic()
    time.sleep(a.duration_s)
    _, c1 = cpu_ticks(daemon.pid)
    th1 = threads(daemon.pid)
    v1 = wakeups(daemon.pid)
    w1 = time.monotonic()
    hwm = status_kib(daemon.pid, "VmHWM")
    rss = status_kib(daemon.pid, "VmRSS")
    _, stderr = daemon.communicate(timeout=60)
    sub.wait(timeout=60)
    # The feeder's job ends with the window: its simulated rear wheels play runs lengthened by
    # the axle offset (Scenario::behind_front_axle), so it may still be writing.
    feeder.terminate()
    feeder.wait(timeout=60)

    # The kernel's share, measured apart with the daemon's poller on a pty.
    probe_out = f"/tmp/{service.replace('/', '_')}_ptywake.json"
    probe = [f"{bins}/examples/latency-publisher", "pty-wake", "--count", "10000", "--out", probe_out]
    if a.realtime:
        probe = ["chrt", "-f", "50"] + probe
    subprocess.run(probe, check=True)
    with open(probe_out) as f:
        kernel_wait = json.load(f)["write_to_wake"]
    os.unlink(probe_out)

    wall = w1 - w0
    per_thread = {}
    for tid, (name, t1) in th1.items():
        t0 = th0.get(tid, (name, 0))[1]
        per_thread.setdefault(name, 0.0)
        per_thread[name] += (t1 - t0) / CLK_TCK / wall * 100.0
    with open(sub_out) as f:
        latency = json.load(f)
    os.unlink(sub_out)
    with open(report) as f:
        daemon_latency = json.load(f)
    os.unlink(report)
    result = {
        "wheels": 4,
        "sample_rate_hz": 8000,
        "speed_kmh": a.speed_kmh,
        "realtime": a.realtime,
        "read_budget_ms": a.read_budget_ms,
        "idle_hold_ms": a.idle_hold_ms,
        "data": "simulated (tire-sim) sensor nodes in a separate process, on ptys",
        "feeder_simulates_while_streaming": a.live_feeder,
        "window_s": wall,
        "cpu_percent_of_one_core": (c1 - c0) / CLK_TCK / wall * 100.0,
        "cpu_percent_by_thread": dict(sorted(per_thread.items(), key=lambda kv: -kv[1])),
        "clk_tck": CLK_TCK,
        "wakeups_per_s": (v1 - v0) / wall,
        "vm_hwm_kib": hwm,
        "vm_rss_kib_at_end": rss,
        "daemon_summary": [l for l in stderr.splitlines() if "stopped" in l][-1:] or stderr.splitlines()[-3:],
        "receive_to_subscriber": latency,
        "daemon_latency": daemon_latency,
        "kernel_wait": kernel_wait,
        "started_after_go_s": w0 - t_go,
    }
    r2p = daemon_latency["receive_to_publish"]
    print(f"daemon: CPU {result['cpu_percent_of_one_core']:.2f} % of one core, "
          f"{result['wakeups_per_s']:.0f} wake-ups/s, VmHWM {hwm / 1024:.1f} MiB, "
          f"{latency['n']} estimates received; in-daemon receive->publish p50 {r2p['p50_ns'] / 1e3:.1f} us "
          f"p99 {r2p['p99_ns'] / 1e3:.1f} us (n = {r2p['n']}); kernel wait p99 "
          f"{kernel_wait['p99_ns'] / 1e3:.1f} us", file=sys.stderr)
    write_result(result, a.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
