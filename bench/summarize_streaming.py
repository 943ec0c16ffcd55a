#!/usr/bin/env python3
"""The "Streaming" tables of docs/PERFORMANCE.md from scrubplan-bench JSON output.

Usage: summarize_streaming.py RUN.json [RUN.json ...]

Each file is one `scrubplan-bench --benchmark_filter='Queue|FirstCommand|Jitter'
--benchmark_out=RUN.json --benchmark_out_format=json` run (bench/run.sh's bench.json works too).
With several runs, or repetitions reported one by one, every figure is the range min–max over
them; with aggregates only, the median. Ratios are computed within each run (peer ÷ ours, > 1:
scrubplan is faster), then their range is given.
"""
import json
import sys

UNIT = {"ns": 1e-9, "us": 1e-6, "ms": 1e-3, "s": 1.0}


def load(path):
    with open(path) as f:
        d = json.load(f)
    runs = {}  # name -> list of benchmark entries (iterations, or the median aggregate)
    medians = {}
    for b in d["benchmarks"]:
        if b.get("error_occurred"):
            runs.setdefault(b["run_name"], [])
            continue
        if b.get("run_type") == "aggregate":
            if b.get("aggregate_name") == "median":
                medians[b["run_name"]] = b
            continue
        runs.setdefault(b["run_name"], []).append(b)
    for name, b in medians.items():
        if not runs.get(name):
            runs[name] = [b]
    return runs


def secs(b):
    return b["real_time"] * UNIT[b.get("time_unit", "ns")]


def num(x):
    """Three significant digits, without an exponent."""
    if x == 0:
        return "0"
    if abs(x) >= 100:
        return f"{x:.0f}"
    return f"{x:.3g}"


def rng(values, fmt=None):
    values = [v for v in values if v is not None]
    if not values:
        return "—"
    lo, hi = min(values), max(values)
    f = fmt.format if fmt else num
    if f(lo) == f(hi):
        return f(lo)
    return f(lo) + "–" + f(hi)


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    runs = [load(p) for p in sys.argv[1:]]

    def values(name, key=None, scale=1.0):
        out = []
        for r in runs:
            for b in r.get(name, []) or r.get(name + "/10000", []):
                if key is None or key in b:
                    out.append(scale * (secs(b) if key is None else b[key]))
        return out

    def per_run_ratio(peer, ours, key=None):
        out = []
        for r in runs:
            p, o = r.get(peer), r.get(ours) or r.get(ours + "/10000")
            if not p or not o:
                continue
            pv = [secs(b) if key is None else b[key] for b in p]
            ov = [secs(b) if key is None else b[key] for b in o]
            pm, om = sorted(pv)[len(pv) // 2], sorted(ov)[len(ov) // 2]
            out.append(pm / om if key is None else om / pm)
        return out

    print(f"{len(runs)} run(s); ranges are min–max over them.\n")
    print("#### Queue (item: index + 6 doubles)\n")
    print("| benchmark | scrubplan::SpscQueue | moodycamel::ReaderWriterQueue | ratio |")
    print("|---|---|---|---|")
    q = "BM_Queue/{}/{}"
    s, m = q.format("single", "scrubplan"), q.format("single", "moodycamel")
    print(f"| push + pop, one thread (ns a pair) | {rng(values(s, scale=1e9))} | "
          f"{rng(values(m, scale=1e9))} | {rng(per_run_ratio(m, s), '{:.2f}')}× |")
    s = q.format("throughput", "scrubplan") + "/1048576/real_time"
    m = q.format("throughput", "moodycamel") + "/1048576/real_time"
    print(f"| two threads, 2^20 items (M items/s) | "
          f"{rng(values(s, 'items_per_second', 1e-6))} | "
          f"{rng(values(m, 'items_per_second', 1e-6))} | "
          f"{rng(per_run_ratio(m, s, 'items_per_second'), '{:.2f}')}× |")
    s = q.format("pingpong", "scrubplan") + "/manual_time"
    m = q.format("pingpong", "moodycamel") + "/manual_time"
    for key, what in (("p50_ns", "p50"), ("p99_ns", "p99")):
        print(f"| ping-pong round trip, {what} (µs) | {rng(values(s, key, 1e-3))} | "
              f"{rng(values(m, key, 1e-3))} | "
              f"{rng([1 / x for x in per_run_ratio(m, s, key)], '{:.2f}')}× |")
    print(f"| ping-pong round trip, mean (µs) | {rng(values(s, scale=1e6))} | "
          f"{rng(values(m, scale=1e6))} | {rng(per_run_ratio(m, s), '{:.2f}')}× |")

    print("\n#### Time to first command (default scene, scrubplan-run defaults)\n")
    print("| benchmark | wall (ms) | parts (ms) |")
    print("|---|---|---|")
    f = "BM_FirstCommand/"
    for stride in (1, 4):
        n = f + f"segmented/period_us:10000/stride:{stride}"
        print(f"| segmented, region stride {stride}: prepare() + first next() | "
              f"{rng(values(n, scale=1e3))} | "
              f"prepare {rng(values(n, 'prepare_ms'))}; first next "
              f"{rng(values(n, 'next_ms'))} (geometry "
              f"{rng(values(n, 'next_geometry_ms'))}, start branch "
              f"{rng(values(n, 'next_timing_ms'))}); "
              f"{rng(values(n, 'ik_calls'), '{:.0f}')} IK calls; then the approach chunk "
              f"{rng(values(n, 'approach_chunk_ms'))} |")
    g = f + "segmented_2ms/period_us:2000/stride:1"
    print(f"| segmented at T = 2 ms: prepare() + first next() | {rng(values(g, scale=1e3))} | "
          f"prepare {rng(values(g, 'prepare_ms'))}; first next {rng(values(g, 'next_ms'))}; "
          f"then the approach chunk {rng(values(g, 'approach_chunk_ms'))} |")
    print(f"| plan everything first | {rng(values(f + 'plan_everything_first', scale=1e3))} | "
          f"plan_frame {rng(values(f + 'plan_everything_first', 'plan_frame_ms'))}; "
          f"start candidates + time_parameterize "
          f"{rng(values(f + 'plan_everything_first', 'time_parameterize_ms'))}; "
          f"{rng(values(f + 'plan_everything_first', 'ik_calls'), '{:.0f}')} IK calls |")
    print(f"| segmented, every chunk | {rng(values(f + 'segmented_total', scale=1e3))} | "
          f"{rng(values(f + 'segmented_total', 'chunks'))} chunks, "
          f"{rng(values(f + 'segmented_total', 'setpoints'), '{:.0f}')} setpoints, "
          f"{rng(values(f + 'segmented_total', 'ik_calls'), '{:.0f}')} IK calls |")
    for stride in (1, 4):
        n = f + f"prepare_stages/stride:{stride}"
        print(f"| auto_region (stride {stride}) and every scan line | "
              f"{rng(values(n, scale=1e3))} | "
              f"auto_region {rng(values(n, 'auto_region_ms'))}; scan lines "
              f"{rng(values(n, 'scan_lines_ms'))} |")
    for stride in (1, 4):
        n = f + f"segmented/period_us:10000/stride:{stride}"
        print(f"\nRatio plan everything first ÷ segmented first command (stride {stride}): "
              f"{rng(per_run_ratio(f + 'plan_everything_first', n), '{:.1f}')}×")

    print("\n#### Period jitter (null sink, busy-loop thread; lateness after the deadline)\n")
    print("| period | periods | scheduling | spin | busy threads | p50 (µs) | p99 (µs) | max (ms) | "
          "slips | underruns |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    names = sorted({n for r in runs for n in r if n.startswith("BM_Jitter/")},
                   key=lambda n: (-int(n.split("period_us:")[1].split("/")[0]),
                                  "sleep_until" in n, "/planner/" in n, "busy:2" in n, n))
    for n in names:
        fields = dict(p.split(":") for p in n.split("/") if ":" in p)
        kind = "sleep_until baseline" if "sleep_until" in n else "planner-fed, 100 µs" if (
            "/planner/" in n) else (
            f"{fields.get('spin_us')} µs" if fields.get("spin_us") != "0" else "0")
        period = f"{int(fields['period_us']) / 1000:g} ms"
        sched = fields.get("sched", "0")
        if sched == "2":
            granted = values(n, "realtime")
            rt = "SCHED_FIFO" if granted and min(granted) >= 1 else "SCHED_FIFO asked, not granted"
        elif sched == "1":
            granted = values(n, "short_slice")
            rt = ("normal, 0.1 ms slice + 1 ns slack" if granted and min(granted) >= 1
                  else "normal, 1 ns slack (slice not granted)")
        else:
            rt = "normal, kernel defaults"
        busy = fields.get("busy", "1")
        print(f"| {period} | {fields['periods']} | {rt} | {kind} | {busy} | "
              f"{rng(values(n, 'p50_us'))} | {rng(values(n, 'p99_us'))} | "
              f"{rng(values(n, 'max_us', 1e-3))} | {rng(values(n, 'slips'), '{:.0f}')} | "
              f"{'—' if 'sleep_until' in n else rng(values(n, 'underruns'), '{:.0f}')} |")
    planner = [n for n in names if "/planner/" in n]
    if planner:
        print("\nPlanner-fed streams: time to first command (ms) and the producer's planning time "
              "(ms, until it stopped at N setpoints)\n")
        print("| stream | first command (ms) | planning (ms) |")
        print("|---|---|---|")
        for n in planner:
            print(f"| {n.split('/iterations')[0]} | {rng(values(n, 'first_command_ms'))} | "
                  f"{rng(values(n, 'planning_ms'))} |")


if __name__ == "__main__":
    main()
