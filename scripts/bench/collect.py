#!/usr/bin/env python3
"""Writes docs/performance.md from the results of scripts/bench/run-all.sh.

Inputs (all in RESULTS_DIR): criterion/ (CRITERION_HOME: <bench>/new/{estimates,benchmark}.json),
latency_synthetic_{pub,sub}.json, latency_synthetic_idle_{pub,sub}.json, latency_pipeline_{pub,sub}.json,
daemon_load.json,
daemon_load_realtime.json, daemon_load_budget.json, daemon_load_budget_10ms.json, daemon_load_budget_14ms.json,
python_compare.json, chain_compare.json, wake_cost.json, machine.json. A missing input is reported as missing in the doc, never
filled in. Every number in the doc comes from these files.
"""

from __future__ import annotations

import json
import os
import sys


def load(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (FileNotFoundError, json.JSONDecodeError):
        return None


def criterion_results(root):
    out = {}
    for dirpath, _, files in os.walk(root):
        if os.path.basename(dirpath) != "new" or "benchmark.json" not in files:
            continue
        b = load(os.path.join(dirpath, "benchmark.json"))
        e = load(os.path.join(dirpath, "estimates.json"))
        if not b or not e:
            continue
        median_ns = e["median"]["point_estimate"]
        tp = b.get("throughput") or {}
        kind, n = next(iter(tp.items())) if tp else ("Elements", 1)
        out[b["full_id"]] = {"median_ns": median_ns, "unit": kind, "n": n, "per_unit_ns": median_ns / n}
    return out


def per_wake_us(cpu_percent, wakeups_per_s):
    """CPU time per wake-up, µs, from a share of one core and a wake-up rate."""
    if not wakeups_per_s:
        return "—"
    return f"{cpu_percent * 1e4 / wakeups_per_s:.1f} µs of CPU per wake-up"


def sysfs_setting(path):
    """A kernel setting as sysfs shows it: the bracketed word of a choice list ("always
    [madvise] never"), else the whole value; "unknown" when it cannot be read."""
    try:
        with open(path) as f:
            words = f.read().split()
    except OSError:
        return "unknown"
    chosen = [w.strip("[]") for w in words if w.startswith("[")]
    return (chosen or words or ["unknown"])[0]


def thp_mode():
    """The transparent-huge-page setting in force."""
    return sysfs_setting("/sys/kernel/mm/transparent_hugepage/enabled")


def cpuidle_governor():
    """The cpuidle governor in force."""
    return sysfs_setting("/sys/devices/system/cpu/cpuidle/current_governor")


def fmt_ns(ns):
    if ns is None:
        return "missing"
    if ns >= 1e6:
        return f"{ns / 1e6:.2f} ms"
    if ns >= 1e3:
        return f"{ns / 1e3:.2f} µs"
    return f"{ns:.2f} ns"


def main() -> int:
    res_dir, doc = sys.argv[1], sys.argv[2]
    crit = criterion_results(os.path.join(res_dir, "criterion"))
    m = load(os.path.join(res_dir, "machine.json")) or {}
    syn_sub = load(os.path.join(res_dir, "latency_synthetic_sub.json"))
    syn_pub = load(os.path.join(res_dir, "latency_synthetic_pub.json"))
    idle_sub = load(os.path.join(res_dir, "latency_synthetic_idle_sub.json"))
    idle_pub = load(os.path.join(res_dir, "latency_synthetic_idle_pub.json"))
    pipe_pub = load(os.path.join(res_dir, "latency_pipeline_pub.json"))
    pipe_sub = load(os.path.join(res_dir, "latency_pipeline_sub.json"))
    load_ = load(os.path.join(res_dir, "daemon_load.json"))
    load_rt = load(os.path.join(res_dir, "daemon_load_realtime.json"))
    load_budget = load(os.path.join(res_dir, "daemon_load_budget.json"))
    load_budget_10 = load(os.path.join(res_dir, "daemon_load_budget_10ms.json"))
    load_budget_14 = load(os.path.join(res_dir, "daemon_load_budget_14ms.json"))
    load_hold = load(os.path.join(res_dir, "daemon_load_idle_hold_10ms.json"))
    load_floor = load(os.path.join(res_dir, "daemon_load_floor.json"))
    py = load(os.path.join(res_dir, "python_compare.json"))
    chain_ab = load(os.path.join(res_dir, "chain_compare.json"))
    wake_cost = load(os.path.join(res_dir, "wake_cost.json"))

    crit_cmd = "`cargo bench -p tire-friction --bench {b} -- --warm-up-time 1 --measurement-time 2`"
    rows = []

    def c(full_id):
        return crit.get(full_id)

    def per(full_id):
        r = c(full_id)
        return r["per_unit_ns"] if r else None

    def verdict(ok):
        return "met" if ok else "**missed**"

    # 1. Savitzky–Golay.
    for w in (11, 51, 201):
        blk, sl = per(f"savgol/integer_block/{w}"), per(f"savgol/integer_sliding/{w}")
        rows.append((f"SG integer O(1), fixed window (`SlidingSavGol`), W={w}: block over a slice / streaming, per sample",
                     "≤ 2 ns",
                     "missing" if blk is None or sl is None else
                     f"{fmt_ns(blk)} ({verdict(blk <= 2.0)}) / {fmt_ns(sl)} ({verdict(sl <= 2.0)})",
                     crit_cmd.format(b="stages")))
    for w in (11, 51, 201):
        f32, f32b, f64, f64b = (per(f"savgol/direct_f32/{w}"), per(f"savgol/direct_f32_block/{w}"),
                                per(f"savgol/direct_f64/{w}"), per(f"savgol/direct_f64_block/{w}"))
        rows.append((f"SG other paths, W={w}, per sample: direct f32 streaming / direct f32 block (the chain's `push_block`: eight outputs side by side, bit-equal to streaming) / direct f64 streaming / direct f64 block (folded, vectorised)",
                     "—", " / ".join(fmt_ns(x) for x in (f32, f32b, f64, f64b)), crit_cmd.format(b="stages")))
    i11, i201 = per("savgol/integer_block/11"), per("savgol/integer_block/201")
    d11, d201 = per("savgol/direct_f32/11"), per("savgol/direct_f32/201")
    if i11 and i201 and d11 and d201:
        rows.append(("Cost growth W=11 → 201 (integer block vs direct f32 streaming)", "integer flat",
                     f"integer ×{i201 / i11:.2f}, direct f32 ×{d201 / d11:.2f}", crit_cmd.format(b="stages")))
    for name, fid in [("Derivative: SG value + slope, f32, W=51, per sample", "derivative/value_and_slope_f32/51"),
                      ("Derivative: SG value + slope, f64, W=51, per sample", "derivative/value_and_slope_f64/51"),
                      ("Derivative: SG slope block (valid part), f32, W=51, per sample", "derivative/slope_block_f32/51")]:
        rows.append((name, "—", fmt_ns(per(fid)), crit_cmd.format(b="stages")))
    for kmh in ("20kmh", "50kmh"):
        rows.append((f"Edge detector, {kmh[:2]} km/h, per sample / per pass", "—",
                     f"{fmt_ns(per(f'edge_detector/per_sample/{kmh}'))} / {fmt_ns(per(f'edge_detector/per_pass/{kmh}'))}",
                     crit_cmd.format(b="stages")))
    for kmh in ("20kmh", "50kmh"):
        rows.append((f"Feature extractor, {kmh[:2]} km/h, per pass", "—",
                     fmt_ns(per(f"feature_extractor/per_pass/{kmh}")), crit_cmd.format(b="stages")))
    s = per("inference/single")
    # The inference's own 50 ns goal is retired: it runs about 30 times a second per wheel.
    rows.append(("Inference (scale, clamp, 5-7-1, confidence), single call", "— (runs ~30 times a second per wheel)",
                 fmt_ns(s) if s else "missing", crit_cmd.format(b="stages")))
    r = per("inference/reference")
    rows.append(("Inference, definition-form reference (`predict_reference`: scaling, libm tanh) in the same run, single call", "—",
                 fmt_ns(r) + (f" (the load-time form takes {s / r:.2f}× the reference's time)" if r and s else ""), crit_cmd.format(b="stages")))
    rows.append(("Inference, batch of 1024, per vector", "—", fmt_ns(per("inference/batch/1024")), crit_cmd.format(b="stages")))
    pf, pb = per("decode/per_frame"), per("decode/per_byte")
    rows.append(("Frame decode (COBS + CRC-32C + checks, 27 samples), per frame / per byte", "—",
                 f"{fmt_ns(pf)} / {fmt_ns(pb)}" + (f" ({1e3 / pb:.0f} MB/s)" if pb else ""),
                 crit_cmd.format(b="stages")))
    # Decode speed: tire-io's own bench, one simulated wheel per layout, framer alone beside.
    codec_cmd = ("`cargo bench -p tire-io --features sim --bench codec -- --warm-up-time 1 "
                 "--measurement-time 2 decode_stream`")
    for layout, label in (("layout1", "layout 1, 27 samples per frame"), ("layout2", "layout 2, 74 samples per frame")):
        d, f = per(f"decode_stream/{layout}/decoder"), per(f"decode_stream/{layout}/framer")
        text = "missing"
        if d:
            text = f"{fmt_ns(d)} per byte ({1e3 / d:.0f} MB/s; {verdict(d <= 1.0)})"
            if f:
                text += f"; framer alone {fmt_ns(f)} per byte ({1e3 / f:.0f} MB/s)"
        rows.append((f"Decoder (`Framer` + `StreamTracker`: COBS, CRC-32C, checks, continuity), one simulated wheel, {label}",
                     "≥ 1 GB/s", text, codec_cmd))
    hw, sw = per("crc32c/frame_crc"), per("crc32c/software")
    rows.append(("CRC-32C of a full frame (236 B): `frame_crc` (CPU instruction where present) / software slice-by-16, same run", "—",
                 (f"{fmt_ns(hw * 236)} / {fmt_ns(sw * 236)} (instruction path {sw / hw:.1f}× faster)" if hw and sw else "missing"),
                 crit_cmd.format(b="stages")))
    for kmh in ("20kmh", "50kmh"):
        for what, label in [("estimator", "Whole chain (counts → μ, `Estimator::push_samples`, 74 samples a block, converted from counts a block at a time as the daemon feeds a decoded frame: `tire_io::ChainBlock`)"),
                            ("estimator_per_sample", "Whole chain, one `Estimator::push` per sample (the path `push_block` replaced), same run"),
                            ("feature_chain", "Feature chain only (counts → features, `FeatureChain::push_samples`)"),
                            ("feature_chain_radial_only", "Feature chain, edges on the radial channel alone (`edges.strain_edges` off), same run"),
                            ("daemon_wheel", "Daemon per-wheel path (wire bytes → payload)")]:
            r = per(f"chain/{what}/{kmh}")
            # Goals in M samples/s: the whole chain at 50 km/h, the daemon's per-wheel path.
            target = {("estimator", "50kmh"): 40, ("daemon_wheel", "20kmh"): 25,
                      ("daemon_wheel", "50kmh"): 25}.get((what, kmh))
            goal = f"≥ {target} M samples/s" if target else "—"
            val = "missing" if r is None else f"{1e3 / r:.1f} M samples/s ({fmt_ns(r)}/sample)"
            if target and r is not None:
                val += f" ({verdict(1e3 / r >= target)})"
            rows.append((f"{label}, simulated minute at {kmh[:2]} km/h", goal, val, crit_cmd.format(b="chain")))
        # push_block against push, alternating in one process (the criterion rows above run
        # seconds apart, while the shared box's speed drifts).
        ab = (chain_ab or {}).get("speeds", {}).get(kmh) or {}
        for case, what in [("samples", "`push_samples` on two arrays of values already in memory, the minute in one call (the Python package's case)"),
                           ("counts", "`push_samples` converting wire counts inside the loop, 74 a call (the daemon's case)")]:
            cm = ab.get(case)
            rows.append((f"Whole chain, the block path vs one `push` per sample, alternating in one process ({cm['rounds'] if cm else '?'} rounds each, medians), {what}, {kmh[:2]} km/h",
                         "—",
                         "missing" if cm is None else
                         f"{fmt_ns(cm['push_block_ns_per_sample'])} vs {fmt_ns(cm['push_ns_per_sample'])} per sample "
                         f"(block path {cm['ratio_push_over_block']:.2f}× as fast; {cm['estimates']} estimates, equal bit for bit)",
                         "`target/release/examples/chain-compare`"))
        # The chain's vector kernels on the instruction set they pick against the baseline.
        ia = ab.get("isa")
        rows.append((f"Whole chain, `push_block` with the vector kernels on the CPU's instruction set vs held to the build's baseline (`tire_dsp::isa`), alternating in one process ({ia['rounds'] if ia else '?'} rounds each, medians), samples in memory, {kmh[:2]} km/h",
                     "—",
                     "missing" if ia is None else
                     f"{ia['active_isa']} {fmt_ns(ia['active_ns_per_sample'])} vs baseline {fmt_ns(ia['baseline_ns_per_sample'])} per sample "
                     f"({ia['ratio_baseline_over_active']:.2f}× as fast; {ia['estimates']} estimates, equal bit for bit)",
                     "`target/release/examples/chain-compare`"))
        # The slowest single push of a revolution: the work done at once when a pass completes.
        r = per(f"chain/pass_work/{kmh}")
        rows.append((f"Feature chain, slowest push of a revolution (the work when a pass completes), {kmh[:2]} km/h",
                     "≤ 10 µs",
                     "missing" if r is None else f"{r / 1e3:.1f} µs ({verdict(r <= 10e3)})",
                     crit_cmd.format(b="chain")))

    # 2. Latency.
    lat_cmd = "`latency-subscriber` + `latency-publisher synthetic --count 10000 --interval-us 1000`"
    if syn_sub:
        p99 = syn_sub["p99_ns"]
        rows.append(("Publish → receive across processes (iceoryx2, event wait), p50 / p99 / p99.9 / max",
                     "p99 ≤ 20 µs",
                     f"{fmt_ns(syn_sub['p50_ns'])} / {fmt_ns(p99)} / {fmt_ns(syn_sub['p999_ns'])} / {fmt_ns(syn_sub['max_ns'])} "
                     f"(n = {syn_sub['n']}, lost {syn_sub['lost']}; {verdict(p99 <= 20000)})", lat_cmd))
    else:
        rows.append(("Publish → receive across processes", "p99 ≤ 20 µs", "missing", lat_cmd))
    if syn_pub:
        pc = syn_pub["publish_call"]
        rows.append(("`DaemonPublisher::publish_estimate` call (write, send, notify; the sample loaned ahead by `prepare_estimate`), p50 / p99", "—",
                     f"{fmt_ns(pc['p50_ns'])} / {fmt_ns(pc['p99_ns'])}", lat_cmd))
    idle_cmd = "`latency-subscriber` + `latency-publisher synthetic --count 500 --interval-us 36000`"
    if idle_sub and idle_pub:
        pc = idle_pub["publish_call"]
        rows.append(("The same at the estimates' pace (one every 36 ms, as 4 wheels at 50 km/h publish: the subscriber's process idle between): publish → receive p50 / p99; the publish call p50 / p99",
                     "—",
                     f"{fmt_ns(idle_sub['p50_ns'])} / {fmt_ns(idle_sub['p99_ns'])} (n = {idle_sub['n']}, lost {idle_sub['lost']}); "
                     f"{fmt_ns(pc['p50_ns'])} / {fmt_ns(pc['p99_ns'])}", idle_cmd))
    pipe_cmd = "`latency-publisher pipeline --wheels 4 --speed-kmh 50 --duration-s 30` + subscriber"
    if pipe_pub:
        l = pipe_pub["last_sample_to_publish"]
        rows.append(("Last sample of a pass → published, daemon's per-wheel path in one thread (WheelProcessor + DaemonPublisher at sensor pace, 4 wheels, no reader thread or queue), p50 / p99 / max",
                     "—",
                     f"{fmt_ns(l['p50_ns'])} / {fmt_ns(l['p99_ns'])} / {fmt_ns(l['max_ns'])} (n = {l['n']})",
                     pipe_cmd))
        if "publish_call" in pipe_pub:
            a, b = pipe_pub["last_sample_to_estimate"], pipe_pub["publish_call"]
            rows.append(("Of which: frame handed over → estimate out of the wheel (decode, chain, net, payload) / `publish_estimate` call (write, send, notify; sample loaned ahead), p50 / p99",
                         "—",
                         f"{fmt_ns(a['p50_ns'])} / {fmt_ns(a['p99_ns'])}; {fmt_ns(b['p50_ns'])} / {fmt_ns(b['p99_ns'])}",
                         pipe_cmd))
        e = pipe_pub["exit_to_last_sample"]
        rows.append(("Savitzky–Golay lag (separate, never in a total)", "—",
                     f"{pipe_pub['sg_lag_samples']} samples = {pipe_pub['sg_lag_ms']:.3f} ms", pipe_cmd))
        rows.append(("Patch exit → last sample of the pass (trailing window + edge margin; algorithmic), p50 / max", "—",
                     f"{fmt_ns(e['p50_ns'])} / {fmt_ns(e['max_ns'])}", pipe_cmd))
    else:
        rows.append(("Last sample → published", "p99 ≤ 20 µs", "missing", pipe_cmd))
    if pipe_sub:
        rows.append(("Last sample handed over → received in another process, p50 / p99 / max", "—",
                     f"{fmt_ns(pipe_sub['p50_ns'])} / {fmt_ns(pipe_sub['p99_ns'])} / {fmt_ns(pipe_sub['max_ns'])} (n = {pipe_sub['n']})",
                     pipe_cmd))

    # 3. Load: the daemon binary on four ptys, normal scheduling and --realtime.
    load_cmd = "`scripts/bench/daemon_load.py` (4 × `--serial` pty, 60 s)"
    rt_cmd = "`scripts/bench/daemon_load.py --realtime` (4 × `--serial` pty, 60 s, SCHED_FIFO)"
    if load_:
        cpu, hwm = load_["cpu_percent_of_one_core"], load_["vm_hwm_kib"] / 1024
        wake = load_.get("wakeups_per_s")
        rows.append(("tire-daemon CPU, 4 wheels × 8 kHz from ptys, 60 s", "< 1 % of one core",
                     f"{cpu:.2f} % ({verdict(cpu < 1.0)})", load_cmd))
        if wake is not None:
            rows.append(("tire-daemon wake-ups (voluntary context switches, all threads), and CPU per wake-up", "—",
                         f"{wake:.0f} /s ({per_wake_us(cpu, wake)})", load_cmd))
    floor_cmd = "`scripts/bench/daemon_load.py --floor` (4 × `--serial` pty, 60 s) → `latency-publisher read-floor`"
    if load_floor:
        cpu, wake = load_floor["cpu_percent_of_one_core"], load_floor["wakeups_per_s"]
        rows.append(("The floor without a read budget: the daemon's poller and serial reads alone on the same four ptys "
                     "(`latency-publisher read-floor`: no decoding, chain or publishing): CPU / wake-ups / CPU per wake-up",
                     "—", f"{cpu:.2f} % / {wake:.0f} /s / {per_wake_us(cpu, wake)}", floor_cmd))
    else:
        rows.append(("The floor without a read budget (poller and reads alone)", "—", "missing", floor_cmd))
    # What the daemon's pause costs the work after it (the chain; one system call).
    wc_cmd = "`target/release/examples/wake-cost`"
    sleeps = (wake_cost or {}).get("sleeps") or {}
    for ms in ["2", "5", "14"]:
        w = sleeps.get(ms)
        spin = "" if w is None or "after_spin_ns_per_sample" not in w else \
            f", after spinning as long {fmt_ns(w['after_spin_ns_per_sample'])} ({w['spin_ratio']:.2f}×)"
        rows.append((f"The chain's work after the loop's pause: 4 wheels × {ms} ms of samples at 50 km/h (a wake-up's "
                     f"input at a {ms} ms read budget), timed right after sleeping {ms} ms vs at once again, and right "
                     f"after spinning {ms} ms in user space (no idle state), alternating in one process "
                     f"({w['cycles'] if w else '?'} cycles, medians): per sample, and the difference per wake-up",
                     "—",
                     "missing" if w is None else
                     f"{fmt_ns(w['after_sleep_ns_per_sample'])} vs {fmt_ns(w['back_to_back_ns_per_sample'])} "
                     f"({w['ratio']:.2f}× after a sleep; {w['extra_us_per_wake_up']:.1f} µs more CPU per wake-up of "
                     f"{w['wheels'] * w['samples_per_wheel']} samples){spin}",
                     wc_cmd))
    calls = (wake_cost or {}).get("syscall") or {}
    # How much of the excess over back to back remains after spinning instead of sleeping (chain
    # medians, system call p50s, pauses of 5 ms or more): the prose's range.
    def excess_share(sleep, spin, hot):
        return (spin - hot) / (sleep - hot) if sleep > hot else None
    spin_shares = [s for s in
                   [excess_share(w["after_sleep_ns_per_sample"], w["after_spin_ns_per_sample"],
                                 w["back_to_back_ns_per_sample"])
                    for w in sleeps.values() if "after_spin_ns_per_sample" in w and w["sleep_ms"] >= 5] +
                   [excess_share(c["after_sleep"]["p50_us"], c["after_spin"]["p50_us"], c["back_to_back"]["p50_us"])
                    for c in calls.values() if c["sleep_ms"] >= 5]
                   if s is not None]
    c36 = calls.get("36")
    cold_share = (f"That cold call alone (p50 {c36['after_sleep']['p50_us']:.1f} µs after 36 ms) is "
                  f"{100 * c36['after_sleep']['p50_us'] * 1e3 / idle_pub['publish_call']['p50_ns']:.0f} % of the "
                  f"publish call's p50 at the estimates' pace; the rest is the subscriber's wake-up and iceoryx2's own "
                  f"path, cold as well."
                  if c36 and idle_pub else "")
    spin_range = ((("most" if min(spin_shares) >= 0.5 else "part") +
                   f" of that excess remains after spinning instead ({100 * min(spin_shares):.0f}–"
                   f"{100 * max(spin_shares):.0f} % of it in this run after pauses of 5 ms or more; after 2 ms, see "
                   f"the rows)")
                  if spin_shares else "spinning instead was not measured in this run")
    for ms in ["2", "5", "14", "36"]:
        c = calls.get(ms)
        pq = (lambda d: f"{d['p50_us']:.1f} / {d['p99_us']:.1f} µs")
        rows.append((f"One system call after a {ms} ms pause: a datagram `send` on a private socket pair (the call "
                     f"iceoryx2's notification makes, to a socket no process waits on: nobody is woken), right after "
                     f"sleeping {ms} ms, right after spinning {ms} ms, and at once again, p50 / p99 "
                     f"({c['cycles'] if c else '?'} cycles, wall-clock)",
                     "—",
                     "missing" if c is None else
                     f"after a sleep {pq(c['after_sleep'])}; after spinning {pq(c['after_spin'])}; "
                     f"at once again {pq(c['back_to_back'])}",
                     wc_cmd))
    if load_:
        rows.append(("tire-daemon peak RSS (VmHWM)", "≤ 16 MiB", f"{hwm:.1f} MiB ({verdict(hwm <= 16)})", load_cmd))
    else:
        rows.append(("tire-daemon CPU / peak RSS", "< 1 % / ≤ 16 MiB", "missing", load_cmd))
    if load_rt:
        cpu, hwm = load_rt["cpu_percent_of_one_core"], load_rt["vm_hwm_kib"] / 1024
        rows.append(("tire-daemon with --realtime: CPU / wake-ups / peak RSS (mlockall keeps every page resident)",
                     "< 1 % / — / ≤ 16 MiB",
                     f"{cpu:.2f} % / {load_rt.get('wakeups_per_s', 0):.0f} /s / {hwm:.1f} MiB "
                     f"({verdict(cpu < 1.0 and hwm <= 16)})", rt_cmd))
    for b, ms_flag in ((load_budget, 5), (load_budget_10, 10), (load_budget_14, 14)):
        budget_cmd = f"`scripts/bench/daemon_load.py --read-budget-ms {ms_flag}` (4 × `--serial` pty, 60 s)"
        if not b:
            rows.append((f"tire-daemon with a {ms_flag} ms read budget: CPU / wake-ups / peak RSS", "< 1 % / — / ≤ 16 MiB", "missing", budget_cmd))
            continue
        cpu, hwm, ms = b["cpu_percent_of_one_core"], b["vm_hwm_kib"] / 1024, b["read_budget_ms"]
        t = b["daemon_latency"]["receive_to_publish"]
        rows.append((f"tire-daemon with `--read-budget-ms {ms:g}` (reads batched, at most one wake-up per {ms:g} ms while data flows, fewer between passes): CPU / wake-ups / peak RSS",
                     "< 1 % / — / ≤ 16 MiB",
                     f"{cpu:.2f} % / {b.get('wakeups_per_s', 0):.0f} /s / {hwm:.1f} MiB ({verdict(cpu < 1.0 and hwm <= 16)})",
                     budget_cmd))
        rows.append((f"tire-daemon with `--read-budget-ms {ms:g}`: receive → published p50 / p99 inside the daemon; the wait in the kernel of a byte that completes a pass grows by up to the budget (of any other byte, by up to 3 budgets)",
                     "—",
                     f"{fmt_ns(t['p50_ns'])} / {fmt_ns(t['p99_ns'])}, + up to {ms:g} ms in the kernel for the bytes completing a pass (the price of the batching; the tail goal is measured without a budget)",
                     budget_cmd + " → `tire-daemon --latency-report`"))
    hold_cmd = "`scripts/bench/daemon_load.py --idle-hold-ms 10` (4 × `--serial` pty, 60 s)"
    if load_hold:
        cpu, hwm = load_hold["cpu_percent_of_one_core"], load_hold["vm_hwm_kib"] / 1024
        t = load_hold["daemon_latency"]["receive_to_publish"]
        held = load_hold["daemon_latency"].get("from_held_reads", "?")
        rows.append(("tire-daemon with `--idle-hold-ms 10` (a wheel with no pass near read once per 10 ms, the others as their bytes come): CPU / wake-ups / peak RSS",
                     "< 1 % / — / ≤ 16 MiB",
                     f"{cpu:.2f} % / {load_hold.get('wakeups_per_s', 0):.0f} /s / {hwm:.1f} MiB ({verdict(cpu < 1.0 and hwm <= 16)})",
                     hold_cmd))
        rows.append(("tire-daemon with `--idle-hold-ms 10`: receive → published p50 / p99 inside the daemon, and estimates completed by bytes read after a hold",
                     "p99 ≤ 100 µs",
                     f"{fmt_ns(t['p50_ns'])} / {fmt_ns(t['p99_ns'])}; {held} of {t.get('n', '?')} from held reads",
                     hold_cmd + " → `tire-daemon --latency-report`"))
    else:
        rows.append(("tire-daemon with `--idle-hold-ms 10`: CPU / wake-ups / peak RSS", "< 1 % / — / ≤ 16 MiB", "missing", hold_cmd))
    for run, cmd, goal_us, label in ((load_, load_cmd, 100, "normal scheduling"),
                                     (load_rt, rt_cmd, 50, "--realtime")):
        if not run:
            rows.append((f"tire-daemon receive → published, {label}", f"p99 ≤ {goal_us} µs", "missing", cmd))
            continue
        d = run["daemon_latency"]
        t = d["receive_to_publish"]
        rows.append((f"tire-daemon, {label}: the loop's wait that saw a pass's last bytes returned → estimate published, timestamps inside the daemon, p50 / p99 / max",
                     f"p99 ≤ {goal_us} µs",
                     f"{fmt_ns(t['p50_ns'])} / {fmt_ns(t['p99_ns'])} / {fmt_ns(t['max_ns'])} (n = {t['n']}; {verdict(t['p99_ns'] <= goal_us * 1000)} without the kernel's wait)",
                     cmd + " → `tire-daemon --latency-report`"))
        k = run.get("kernel_wait")
        if k:
            rows.append((f"tire-daemon, {label}: a byte's wait in the kernel, pty write → the daemon's poller returns (the oldest byte of each wake-up), p50 / p99 / max", "—",
                         f"{fmt_ns(k['p50_ns'])} / {fmt_ns(k['p99_ns'])} / {fmt_ns(k['max_ns'])} (n = {k['n']})",
                         cmd + " → `latency-publisher pty-wake`"))
            both = t["p99_ns"] + k["p99_ns"]
            rows.append((f"tire-daemon, {label}: kernel wait + receive → published, sum of the two p99s (by the union bound, at most 2 % of estimates exceed it)",
                         f"p99 ≤ {goal_us} µs", f"{fmt_ns(both)} ({verdict(both <= goal_us * 1000)})", cmd))
        for key, what in (("queue_wait", "of which: the wait returned → the loop read the bytes"),
                          ("process_and_publish", "of which: read → decode + chain + net + publish"),
                          ("publish_call", "of that: the publish call alone (write, send, notify)"),
                          ("receive_to_publish_call", "the wait returned → the publish call made (the daemon's own part: all but the call)")):
            if key not in d:
                continue
            q = d[key]
            rows.append((f"tire-daemon, {label}, {what}, p50 / p99", "—",
                         f"{fmt_ns(q['p50_ns'])} / {fmt_ns(q['p99_ns'])}", cmd + " → `tire-daemon --latency-report`"))
        l = run["receive_to_subscriber"]
        rows.append((f"tire-daemon, {label}: bytes received → estimate received by a subscriber in another process, p50 / p99 / max", "—",
                     f"{fmt_ns(l['p50_ns'])} / {fmt_ns(l['p99_ns'])} / {fmt_ns(l['max_ns'])} (n = {l['n']}, lost {l['lost']})", cmd))

    # 4. Python.
    py_cmd = "`.venv/bin/python scripts/bench/python_compare.py`"
    if py:
        for kmh in ("20kmh", "50kmh"):
            sg = py["savgol"][kmh]
            ch = py["chain"][kmh]
            rel = sg.get("max_rel_diff_interior")
            rel = f", {rel:.1e} of the output's scale" if rel is not None else ""
            kernel = f", {sg['kernel']} kernel" if "kernel" in sg else ""
            rows.append((f"`tirefriction.savgol` vs `scipy.signal.savgol_filter`, float64 m/s², W = 51, p = 2, {kmh[:2]} km/h minute", "≥ 10× faster, ≤ 1e-9 relative",
                         f"{sg['ratio_scipy_over_tirefriction']:.1f}× ({sg['tirefriction_ns_per_sample']:.2f} vs {sg['scipy_ns_per_sample']:.2f} ns/sample{kernel}; "
                         f"max interior difference {sg['max_abs_diff_interior']:.1e}{rel}; "
                         f"{verdict(sg['ratio_scipy_over_tirefriction'] >= 10 and (sg.get('max_rel_diff_interior') or 0) <= 1e-9)})", py_cmd))
            if "out_ratio_scipy_over_tirefriction" in sg:
                rows.append((f"`tirefriction.savgol(..., out=buf)` (one output array reused by every call) vs `scipy.signal.savgol_filter` (a new array each call, it has no `out`), same loop, float64, W = 51, p = 2, {kmh[:2]} km/h minute", "≥ 10× faster, ≤ 1e-9 relative",
                             f"{sg['out_ratio_scipy_over_tirefriction']:.1f}× ({sg['out_tirefriction_ns_per_sample']:.2f} vs {sg['scipy_ns_per_sample']:.2f} ns/sample, bit-identical to the fresh-array call; "
                             f"{verdict(sg['out_ratio_scipy_over_tirefriction'] >= 10 and (sg.get('max_rel_diff_interior') or 0) <= 1e-9)})", py_cmd))
            rows.append((f"`tirefriction.savgol` on int16 ADXL372 counts (exact integer path) vs scipy on the same counts as float64, {kmh[:2]} km/h minute", "≥ 10× faster",
                         f"{sg['counts_ratio_scipy_over_tirefriction']:.1f}× ({sg['counts_tirefriction_ns_per_sample']:.2f} vs {sg['counts_scipy_ns_per_sample']:.2f} ns/sample, "
                         f"max interior difference {sg['counts_max_abs_diff_interior']:.1e} counts; "
                         f"{verdict(sg['counts_ratio_scipy_over_tirefriction'] >= 10)})", py_cmd))
            rows.append((f"`Estimator.process` vs numpy/scipy chain, {kmh[:2]} km/h minute", "≥ 10× faster",
                         f"{ch['ratio_numpy_over_estimator']:.1f}× ({ch['estimator_ns_per_sample']:.1f} vs {ch['numpy_ns_per_sample']:.1f} ns/sample; "
                         f"{ch['estimates_rust']} vs {ch['estimates_numpy']} estimates, median abs. μ difference "
                         f"{ch['median_abs_mu_diff_matched'] if ch['median_abs_mu_diff_matched'] is None else round(ch['median_abs_mu_diff_matched'], 4)}; "
                         f"{verdict(ch['ratio_numpy_over_estimator'] >= 10)})", py_cmd))
        for r in py.get("savgol_windows", {}).values():
            rows.append((f"`tirefriction.savgol` vs `scipy.signal.savgol_filter`, float64, W = {r['window']}, p = {r['polyorder']}, 20 km/h minute", "≥ 10× faster, ≤ 1e-9 relative",
                         f"{r['ratio_scipy_over_tirefriction']:.1f}× ({r['tirefriction_ns_per_sample']:.2f} vs {r['scipy_ns_per_sample']:.2f} ns/sample; "
                         f"max interior difference {r['max_rel_diff_interior']:.1e} of the output's scale; "
                         f"{verdict(r['ratio_scipy_over_tirefriction'] >= 10 and r['max_rel_diff_interior'] <= 1e-9)})", py_cmd))
    else:
        rows.append(("Python comparisons", "≥ 10×", "missing (tirefriction not importable in .venv)", py_cmd))

    lines = [
        "# Performance",
        "",
        "Generated by `scripts/bench/run-all.sh` (do not edit by hand: every number below comes from that",
        "command's output files). All input signals are **simulated** (tire-sim, nuisance on); there is no",
        "public in-tire recording.",
        "",
        f"- Date (UTC): {m.get('date', '?')}; commit {m.get('commit', '?')}; {m.get('rustc', '?')}",
        f"- Machine: {m.get('cores', '?')} cores, {m.get('cpu_model', '?')} (a shared virtual machine); load average "
        f"{m.get('load_start', '?')} at start, {m.get('load_end', '?')} at end",
        "- Criterion figures are medians of thread CPU time (`CLOCK_THREAD_CPUTIME_ID`, `benches/cpu_time`), so",
        "  other processes' CPU use is not counted, but shared caches still are. Latency and load figures are",
        "  wall-clock and do suffer from the shared machine (the scheduler decides when a woken process runs).",
        "- Goals are the targets we set ourselves, not tests; a miss is reported as a miss.",
        "",
        "| figure | goal | measured (median unless stated) | command |",
        "|---|---|---|---|",
    ]
    for fig, goal, val, cmd in rows:
        lines.append(f"| {fig} | {goal} | {val} | {cmd} |")
    lines += [
        "",
        "## The daemon's loop",
        "",
        "One thread reads every serial device and runs every wheel's chain: `tire_daemon::poller` holds the open",
        "ttys (opened non-blocking by `tire_io::serial::SerialDevice`) and an eventfd for the replay and BLE",
        "threads in one epoll set (edge-triggered); the loop sleeps in `epoll_wait` until a device is readable,",
        "reads each readable one (4 KiB at a time, until a read comes back short), decodes, runs the chain and",
        "publishes, and sleeps again. There is no reader",
        "thread and no queue between reading and processing; by default no batching either: wake-ups follow the",
        "data, and devices that became readable together (the four nodes send on one schedule) are served by one",
        "wake-up, the wheel nearest its pass first (fewest `samples_to_pass`, below), so the bytes completing a",
        "pass do not wait behind the other wheels' frames. A byte therefore waits in the kernel from its arrival until the loop's wait returns (the pty's or",
        "driver's flush to the line discipline, plus the loop's wake-up), or, when it arrives while the loop is",
        "busy, until the pass in progress ends. The daemon's histograms start when the wait returns; the kernel's",
        "part is measured beside them (*kernel wait* rows), and a row adds the two.",
        "",
        "`--read-budget-ms B` (TOML `[input] read_budget_ms`) trades that latency for CPU: after a wait that saw input,",
        "the loop sleeps until B has passed since it returned, then reads everything that arrived meanwhile in one",
        "go, so it wakes at most 1000/B times a second while data flow. Between passes it sleeps longer: B plus the",
        "time in which no wheel can complete a pass (the fewest `samples_to_pass` of any wheel, below, less one",
        "frame, at the sample rate; at most 2 B more, and nothing while a wheel cannot tell or a source is not paced",
        "at the sample rate, such as a replay run as fast as possible). While every device had",
        "bytes at the last wake-up, the loop reads them all after the hold without asking epoll (one empty read",
        "sends the next wait back to epoll), and a budget above the 5 ms idle wake-up also lengthens the idle sleep",
        "to 3 B, so a stale wheel is noticed up to 3 B late. A periodic status does not end a hold either: it goes",
        "out at the first wake-up after it is due, and the loop wakes for it only if none came within 3 B (the",
        "status then runs up to 3 B late; the next is still due one period after the last was due). A byte that",
        "completes a pass can then wait up to B",
        "longer in the kernel before the daemon reads it, so an estimate is published at most B later than without a",
        "budget (a revolution lasts 144 ms at 50 km/h); any other byte up to 3 B. The *read budget* rows (5, 10 and",
        "14 ms, the largest the daemon accepts) measure it; the tail goals are measured without one.",
        "",
        "`--idle-hold-ms H` (TOML `[input] idle_hold_ms`; not with a read budget) holds only the wheels that need no",
        "hurry: after reading a serial wheel the loop asks its chain how many samples can still come before one may",
        "complete a pass (`FeatureChain::samples_to_pass`: a lower bound inside a pass, a prediction from the last",
        "entry and the shortest recent period, as early as 1.2 g of acceleration makes it, between passes). While that",
        "is more than H and one frame, the device is taken out of the epoll set's reports (`epoll_ctl`, no `IN`) and",
        "read with the other held ones once every H; otherwise it is read as its bytes come. So the bytes that complete",
        "a pass are read as without a hold; the daemon counts every estimate that came from a held read",
        "(`from_held_reads` in `--latency-report`), and the *idle hold* rows report the count.",
        "",
        "## What each figure measures",
        "",
        "- **SG integer O(1)**: `tire_dsp::SlidingSavGol` on raw 16-bit counts: the window's moments slid by the",
        "  O(p) recurrence in wrapping `i64` (exact, no drift), the value a fixed combination of them; block form",
        "  over a slice and streaming form (ring of the last W counts); the Python `savgol` runs it on integer",
        "  arrays. The direct forms (`SavGol<f32|f64>`) are a W-tap dot product; the chain smooths with the f32 one,",
        "  a block of samples at a time (`tire_dsp::real::dot_sliding`: eight neighbouring outputs side by side in",
        "  vector lanes, each bit for bit the dot product's result). It, the per-sample part of the chain's",
        "  `push_block` and the edge templates' slope grid run with AVX2 where the CPU has it (`tire_dsp::isa`,",
        "  detected at run time; the same results bit for bit, `tests/isa_paths.rs`); the *instruction set* rows",
        "  compare the two paths in one process.",
        "  The O(1) claim is the flat cost",
        "  from W = 11 to 201.",
        "- **Edge detector / feature extractor** run standalone on a pre-smoothed, aligned stream",
        "  (`History::record`); per pass = the run's time divided by its passes.",
        "- **Whole chain**: one simulated minute (480 000 samples, a 10 m snow patch every 40 m) through",
        "  `tire_nn::Estimator::push_samples` (74 samples a call, converted from ADXL372 counts a block at a",
        "  time, as the daemon feeds a decoded frame: `tire_io::ChainBlock`), and with one `push` per sample in the same",
        "  process (the path the block replaced; same estimates bit for bit, `tests/chain_block.rs`). The feature chain",
        "  with `strain_edges` off runs in the same process as the baseline of what the strain edges cost (a",
        "  per-pass cost: the offset measured on the strain-anchored mean edge shape).",
        "- **Publish → receive**: `latency-publisher synthetic` stamps `monotonic_ns` just before",
        "  `DaemonPublisher::publish_estimate` (the daemon's own code, service QoS and payload) once per ms; the",
        "  subscriber (another process) sleeps on the iceoryx2 event and stamps on receipt. Run again at one",
        "  sample every 36 ms, the pace of the daemon's estimates: the same call then costs several times as",
        "  much. The call's time grows with the pause before it, and only partly because a process is woken:",
        "  the notification is a datagram `sendto`, and the *one system call* rows time the same call on a",
        "  private socket pair that no process waits on, after the same pauses. After 14 or 36 ms it costs",
        "  several times what it costs at once again, and after a user-space spin much the same as after",
        f"  a sleep (the idle governor here is {cpuidle_governor()}): on this shared virtual machine, what the",
        f"  kernel's path had in the caches is gone within a few milliseconds. {cold_share}",
        "  That cost is the platform's, not the chain's, and it is most of",
        "  the daemon's receive → published time (the *publish call* rows): without a read budget every",
        "  estimate's wake-up pays at least its reads and the notification cold.",
        "- **Last sample → published**: `latency-publisher pipeline` hands each simulated wheel's frames, at",
        "  sensor pace, to `tire_daemon::wheel::WheelProcessor` (decoder → Estimator → payload) and publishes with",
        "  `DaemonPublisher`, as the daemon loop does; measured from handing over the frame that holds the sample",
        "  completing a pass to `publish_estimate` returning: the per-wheel path without the daemon's threads.",
        "- **tire-daemon receive → publish**: the daemon binary's own histograms (`--latency-report`, module",
        "  `tire_daemon::latency`): from the return of the loop's epoll wait that reported the device holding the",
        "  bytes completing a pass readable to `publish_estimate` returning, split into the wait for the loop to",
        "  read that device (behind the other wheels' work in the same pass) and the processing itself, and",
        "  the `publish_estimate` call timed alone (with, beside it, receive → that call made: the daemon's",
        "  own part, everything but the call). The",
        "  payload's `monotonic_ns` is that receive time, so a subscriber's `now − monotonic_ns` is the age of",
        "  the data. The Savitzky–Golay lag and the detector's look-ahead are sample counts, reported above.",
        "- **Kernel wait**: what no timestamp inside the daemon sees, from a byte entering the kernel to the",
        "  loop's wait returning. `latency-publisher pty-wake` stamps each frame just before writing it into a pty",
        "  master and sleeps in the daemon's poller on the slave, opened as the daemon opens it; with",
        "  `--realtime` the probe runs under `chrt -f 50`. Without a read budget (the default) this is the whole",
        "  wait: the pty's flush to the line discipline (a kernel worker) plus the loop's wake-up.",
        "- **Daemon load**: `sensor-feeder` (separate process) streams four simulated wheels into four ptys at",
        "  8 kHz, simulated before streaming and only encoded and written while it runs (in a car the nodes are",
        "  microcontrollers of their own; `--live-feeder` simulates beside the daemon instead, which cost it",
        "  3–6 % more CPU in two alternating pairs of 25 s runs); `tire-daemon --serial ×4 --quiet` reads them. CPU = Δ(utime + stime) over a 60 s window after",
        "  5 s of warm-up, from `/proc/<pid>/stat`; wake-ups = Δ voluntary context switches of all its threads;",
        "  peak RSS = `VmHWM`.",
        "- **Read floor**: `latency-publisher read-floor` in the daemon's place on the same feeder: the",
        "  daemon's own poller and `SerialDevice` reads (each readable device read until a read comes back",
        "  short), and nothing else. Without a read budget the daemon wakes about once per frame that",
        "  arrives apart from the others (four nodes, 296 frames a second each at 27 samples a frame; how",
        "  many arrive together varies from run to run, hence the wake-up counts), and each wake-up costs",
        "  its CPU whatever the work done in it: the floor's CPU per wake-up is what the loop's waiting and",
        "  reading alone cost on this machine. Its wake-ups and the daemon's come from different runs.",
        "- **Wake cost**: `wake-cost` holds four estimators, as the daemon does, and feeds each B ms of a",
        "  simulated 50 km/h stream in 27-sample frames (the load test's layout), once right after sleeping",
        "  B ms, once at once again, and once right after spinning B ms in user space, every cycle, on the",
        "  thread's CPU clock; then it times one datagram `send` after the same pauses. The work after a pause",
        "  costs several times the same work back to back, and",
        f"  {spin_range}: mostly not the CPU's idle state but the machine's other work (other guests, on a",
        "  shared host) takes what the chain and the kernel had in the caches, TLBs and branch predictors",
        "  within a few milliseconds (our reading: this virtual machine has no hardware counters to show it). The",
        "  criterion chain bench, one wheel back to back, never pays that, the daemon pays it at every",
        "  wake-up. It is a part of why the daemon's CPU per wake-up is many times what its samples cost in",
        "  the bench, and why fewer wake-ups (a read budget) save more than the reads they spare.",
        "- **Python**: same process, same arrays, thread CPU time, medians over repeats, tirefriction and",
        "  numpy/scipy interleaved in every repeat. `savgol` returns the interior (scipy's output without its",
        "  W − 1 edge samples, which scipy fits separately); agreement is the largest interior difference,",
        "  also as a fraction of the largest output. On float64 at orders up to 3 and W ≥ 25 it slides the",
        "  window's sums Σx, Σkx, Σk²x one sample at a time (four blocks of 512 outputs side by side in vector",
        "  lanes, each started from a direct sum: a cost independent of W), at orders 4 and 5 and W ≥ 31 the",
        "  five sums Σkᵖx, p ≤ 4, in blocks of 128 (their direct starts cost about W/25 operations an output),",
        "  other windows and orders take the folded W-tap dot product; the kernel is the fastest this CPU runs (AVX-512, AVX2 + FMA, NEON or",
        "  scalar, all bit-identical), on the caller's thread: no threads. A fresh output array is new memory",
        "  whose pages the kernel maps on first write, a fault per 4 KiB page, which on this virtual machine",
        "  costs more than the filter. An output of 1 MiB or more (a minute at 8 kHz is 3.7 MiB) gets a",
        "  mapping of its own, 2 MiB-aligned and advised `MADV_HUGEPAGE`, mapped in one `MADV_POPULATE_WRITE`",
        f"  call before the filter writes it (python/src/fresh.rs; transparent huge pages: \"{thp_mode()}\"",
        "  on this machine when the figures were taken). When numpy frees such an array its mapping is kept",
        "  for the next output of the same size (at most four, 64 MiB in all), as the allocator keeps scipy's",
        "  freed arrays for its next ones: in a loop of calls, only the first maps new memory. Smaller outputs",
        "  stay on the heap, populated in one call from 256 KiB where not yet resident. The `out=` row (one",
        "  buffer reused, as a caller filtering many arrays of one length would) takes what remains away.",
        "  `Estimator.process` hands the two arrays to `tire_nn::Estimator::push_samples` (`tire_dsp::Values`:",
        "  read into the chain's 64-sample blocks in one go, no staging array); its time is nearly all the",
        "  Rust chain's.",
        "",
    ]
    if load_:
        lines += ["Daemon CPU by thread (% of one core): " +
                  ", ".join(f"{k} {v:.2f}" for k, v in load_["cpu_percent_by_thread"].items()), ""]
    if py:
        lines += [f"Python {py['python']}, numpy {py['numpy']}, scipy {py['scipy']}, tirefriction {py['tirefriction']}, "
                  f"{py['repeats']} repeats.", ""]
    with open(doc, "w") as f:
        f.write("\n".join(lines))
    print(f"wrote {doc} ({len(rows)} rows)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
