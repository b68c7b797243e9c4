#!/usr/bin/env python3
"""Summary of a soak CSV (bench/longrun/soak.sh): growth of the service's resident memory
after warm-up, threads, Replan p99 and the allocator's heap.

    python3 bench/longrun/soak_summary.py CSV [WARMUP_MIN=2] [WINDOW_MIN=5]

Resident memory is sampled every 30 s and swings by about 2 MB with the phases of the
fleet runs (a run's start plans ten robots, its end frees them), more than the 5% of 30 MB
to be resolved, so the growth is the mean of the last WINDOW_MIN minutes against the mean of
the first WINDOW_MIN minutes after warm-up. The first and last samples and a least-squares
slope are printed too, and the mean per window across the run, so the warm-up can be seen.
"""
import csv
import statistics
import sys


def main():
    path = sys.argv[1]
    warm = float(sys.argv[2] if len(sys.argv) > 2 else 2) * 60
    window = float(sys.argv[3] if len(sys.argv) > 3 else 5) * 60
    rows = [r for r in csv.DictReader(open(path))]
    after = [r for r in rows if float(r["t_s"]) >= warm] or rows
    t = [float(r["t_s"]) for r in after]
    m = [int(r["rss_kb"]) / 1024 for r in after]
    th = [int(r["threads"]) for r in after]
    p99 = [float(r["replan_p99_ms"]) for r in after if r["replan_p99_ms"]]
    n = len(t)
    slope = 0.0
    if n > 1:
        mt, mm = sum(t) / n, sum(m) / n
        den = sum((x - mt) ** 2 for x in t)
        slope = sum((x - mt) * (y - mm) for x, y in zip(t, m)) / den * 3600 if den else 0.0
    print(f"samples after {warm/60:.0f} min warm-up: {n} over {t[-1]-t[0]:.0f} s")
    print(f"RSS MB: first {m[0]:.1f}, last {m[-1]:.1f}, growth {m[-1]-m[0]:+.1f}, max {max(m):.1f}, slope {slope:+.1f} MB/h")
    first = [y for x, y in zip(t, m) if x < t[0] + window]
    last = [y for x, y in zip(t, m) if x > t[-1] - window]
    if first and last:
        a, b = statistics.mean(first), statistics.mean(last)
        print(f"RSS MB, mean of the first / last {window/60:.0f} min after warm-up: {a:.1f} / {b:.1f}, growth {b-a:+.1f} ({(b-a)/a*100:+.1f}%)")
    means = []
    t_all = [float(r["t_s"]) for r in rows]
    k = 0.0
    while k <= t_all[-1]:
        w = [int(r["rss_kb"]) / 1024 for r in rows if k <= float(r["t_s"]) < k + window]
        if w:
            means.append(f"{k/60:.0f}-{(k+window)/60:.0f} min {statistics.mean(w):.1f}")
        k += window
    print("RSS MB, mean per window from the start: " + ", ".join(means))
    print(f"threads: first {th[0]}, last {th[-1]}, max {max(th)}")
    if p99:
        print(f"Replan p99 ms per minute: first {p99[0]:.1f}, last {p99[-1]:.1f}, max {max(p99):.1f}")
    use = [int(r["heap_in_use_kb"]) / 1024 for r in after if r.get("heap_in_use_kb")]
    free = [int(r["heap_free_kb"]) / 1024 for r in after if r.get("heap_free_kb")]
    if use and free:
        print(f"heap in use MB: first {use[0]:.1f}, last {use[-1]:.1f}, max {max(use):.1f}; free MB: first {free[0]:.1f}, last {free[-1]:.1f}, max {max(free):.1f}")


if __name__ == "__main__":
    main()
