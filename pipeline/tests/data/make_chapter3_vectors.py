#!/usr/bin/env python3
"""Writes chapter3_vectors.json: an independent numpy/scipy reference of chapter 3 per trip.

A dev tool (CI only reads the JSON):

    pip install scipy numpy
    python3 pipeline/tests/data/make_chapter3_vectors.py

Synthetic truck traces (seeded) at 20, 10, 50 and 1 Hz with timing jitter, sensor noise, 1/256
km/h CAN quantisation, out-of-order and duplicated samples, invalid speeds (NaN, negative,
> 60 m/s), a gap and a short piece go through this file's own implementation of DESIGN.md
"Chapter 3 semantics" points 1-5 (numpy sort/interp, scipy butter/filtfilt, numpy extrema).
The unit test `chapter3::tests::matches_numpy_reference` runs `process_trace` on the same
samples and compares counts and every kept deceleration.

Speeds are stored as integers q in units of 1/256 km/h (v = q / 256 / 3.6 m/s, the same
IEEE operations in both languages); `null` stands for NaN. Times are µs offsets from `t0_us`.
"""
import json
import math
import os

import numpy as np
import scipy
from scipy import signal

rng = np.random.default_rng(3)

MIN_GAP_S, GAP_FACTOR, MIN_SEGMENT_S, VMAX = 1.0, 5.0, 10.0, 60.0
CUTOFF_HZ, ORDER = 1.0, 2
BIN_W, TOP, TRIM, MIN_GAP_BINS = 5.0, 90.0, 0.1, 2


def drive(duration_s, fs):
    """A truck speed profile: cruise, decelerate (sometimes to a stop), accelerate."""
    n = int(duration_s * fs)
    v = np.empty(n)
    cur, target, rate, phase_left = 15.0, 15.0, 0.0, 10.0 * fs
    for i in range(n):
        if phase_left <= 0:
            if cur > 8.0 and rng.random() < 0.6:
                target = 0.0 if rng.random() < 0.3 else rng.uniform(2.0, cur - 4.0)
                rate = -rng.uniform(0.3, 1.5)
            else:
                target = rng.uniform(min(cur + 5.0, 24.0), 25.0)
                rate = rng.uniform(0.4, 1.0)
            phase_left = rng.uniform(3.0, 8.0) * fs
        if (rate < 0 and cur > target) or (rate > 0 and cur < target):
            cur = cur + rate / fs
            cur = max(cur, target) if rate < 0 else min(cur, target)
        else:
            phase_left -= 1
            cur = target + (0.15 * math.sin(i / fs * 0.7) if target > 0 else 0.0)
        v[i] = cur
    return v


def make_trace(name, fs, duration_s, jitter_frac, dirty):
    n = int(duration_s * fs)
    dt_us = int(round(1e6 / fs))
    ts = np.arange(n, dtype=np.int64) * dt_us
    ts = ts + np.round(rng.uniform(-jitter_frac, jitter_frac, n) * dt_us).astype(np.int64)
    ts = np.sort(ts)
    v = drive(duration_s, fs) + rng.normal(0, 0.03, n)
    q = np.round(np.maximum(v, 0.0) * 3.6 * 256).astype(np.int64)
    q = [int(x) for x in q]
    ts = [int(x) for x in ts]
    if dirty:
        # a 3 s gap, then a 5 s piece, then a 2 s gap
        g0 = n // 3
        shift = 3_000_000
        ts = ts[:g0] + [t + shift for t in ts[g0:]]
        g1 = g0 + int(5 * fs)
        ts = ts[:g1] + [t + 2_000_000 for t in ts[g1:]]
        for k in range(5):  # swapped neighbours (out of order)
            i = int(rng.integers(10, n - 10))
            ts[i], ts[i + 1] = ts[i + 1], ts[i]
            q[i], q[i + 1] = q[i + 1], q[i]
        for k in range(4):  # duplicates appended later with another value
            i = int(rng.integers(10, n - 10))
            j = min(i + int(rng.integers(1, 5)), n - 1)
            ts.insert(j, ts[i])
            q.insert(j, q[i] + 100)
        for i in rng.integers(10, n - 10, 3):
            q[int(i)] = None  # NaN
        q[int(rng.integers(10, n - 10))] = -300  # negative
        q[int(rng.integers(10, n - 10))] = int(70 * 3.6 * 256)  # too fast
    return dict(name=name, vehicle_id="synth", trip_id=name, t0_us=1_700_000_000_000_000, ts_offset_us=ts, speed_q=q)


def reference(tr):
    t0 = tr["t0_us"]
    ts_all = np.array([t0 + t for t in tr["ts_offset_us"]], dtype=np.int64)
    v_all = np.array([np.nan if q is None else q / 256 / 3.6 for q in tr["speed_q"]])
    counts = dict(samples_in=len(v_all))
    fin = np.isfinite(v_all)
    counts["invalid_non_finite"] = int((~fin).sum())
    counts["invalid_negative"] = int((fin & (v_all < 0)).sum())
    counts["invalid_too_fast"] = int((fin & (v_all > VMAX)).sum())
    ok = fin & (v_all >= 0) & (v_all <= VMAX)
    ts, v = ts_all[ok], v_all[ok]
    counts["out_of_order"] = int((np.diff(ts) < 0).sum())
    o = np.argsort(ts, kind="stable")
    ts, v = ts[o], v[o]
    keep = np.concatenate([[True], np.diff(ts) != 0])
    counts["duplicates"] = int((~keep).sum())
    ts, v = ts[keep], v[keep]
    med = float(np.median(np.diff(ts)))
    thr = max(MIN_GAP_S * 1e6, GAP_FACTOR * med)
    cuts = np.where(np.diff(ts) > thr)[0] + 1
    counts["gaps"] = len(cuts)
    counts.update(segments=0, dropped_short=0, filtered=0, unfiltered_nyquist=0, dropped_too_short=0)
    decels = []
    for p in np.split(np.arange(len(ts)), cuts):
        pt, pv = ts[p], v[p]
        if len(p) < 2:
            counts["dropped_short"] += 1
            continue
        dt_us = float(np.median(np.diff(pt)))
        n = int(math.floor((pt[-1] - pt[0]) / dt_us)) + 1
        if (n - 1) * (dt_us / 1e6) < MIN_SEGMENT_S:
            counts["dropped_short"] += 1
            continue
        counts["segments"] += 1
        grid = np.arange(n) * dt_us
        s = np.interp(grid, (pt - pt[0]).astype(float), pv)
        dt_s = dt_us / 1e6
        wn = CUTOFF_HZ / (0.5 / dt_s)
        if wn >= 1.0:
            counts["unfiltered_nyquist"] += 1
            f = s
        else:
            b, a = signal.butter(ORDER, wn)
            if n <= 3 * max(len(a), len(b)):
                counts["dropped_too_short"] += 1
                continue
            counts["filtered"] += 1
            f = signal.filtfilt(b, a, s)
        decels += detect(f, int(pt[0]), dt_s)
    return counts, decels


def bin_of(v):
    return int(min(math.floor(max(v * 3.6, 0.0) / BIN_W), round(TOP / BIN_W) - 1))


def crossing(f, i, j, level):
    if f[i] <= level:
        return float(i)
    k = i + 1 + int(np.argmax(f[i + 1 : j + 1] <= level))
    return (k - 1) + (f[k - 1] - level) / (f[k - 1] - f[k])


def detect(f, t0_us, dt_s):
    starts = np.concatenate([[0], np.where(np.diff(f) != 0)[0] + 1])
    vals = f[starts]
    ext = []
    for r in range(1, len(starts) - 1):
        if vals[r - 1] < vals[r] > vals[r + 1]:
            ext.append((int(starts[r]), "max"))
        elif vals[r - 1] > vals[r] < vals[r + 1]:
            ext.append((int(starts[r]), "min"))
    out = []
    for (i, ki), (j, kj) in zip(ext, ext[1:]):
        if ki != "max" or kj != "min":
            continue
        v1, v2 = f[i], f[j]
        b1, b2 = bin_of(v1), bin_of(v2)
        if b1 - b2 < MIN_GAP_BINS:
            continue
        drop = v1 - v2
        hi = crossing(f, i, j, v1 - TRIM * drop)
        lo = crossing(f, i, j, v2 + TRIM * drop)
        rate = (1 - 2 * TRIM) * drop / ((lo - hi) * dt_s)
        us = lambda pos: t0_us + int(math.floor(pos * dt_s * 1e6 + 0.5))
        out.append(dict(t_start_us=us(i), t_end_us=us(j), t_trim_start_us=us(hi), t_trim_end_us=us(lo),
                        v1_mps=float(v1), v2_mps=float(v2), rate_mps2=float(rate), bin1=b1, bin2=b2))
    return out


def main():
    traces = [
        make_trace("fs20_dirty", 20.0, 480, 0.15, True),
        make_trace("fs10_clean", 10.0, 300, 0.0, False),
        make_trace("fs50_jitter", 50.0, 90, 0.3, False),
        make_trace("fs1_nyquist", 1.0, 900, 0.0, False),
        make_trace("fs2.5_dirty", 2.5, 600, 0.1, True),
    ]
    cases = []
    for tr in traces:
        counts, decels = reference(tr)
        cases.append(dict(trace=tr, counts=counts, decelerations=decels))
        print(tr["name"], counts, len(decels), "decelerations")
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "chapter3_vectors.json")
    with open(path, "w") as fh:
        json.dump(dict(generator="pipeline/tests/data/make_chapter3_vectors.py", scipy=scipy.__version__,
                       numpy=np.__version__, cases=cases), fh, separators=(",", ":"))
        fh.write("\n")
    print(f"wrote {path} ({os.path.getsize(path)} bytes)")


if __name__ == "__main__":
    main()
