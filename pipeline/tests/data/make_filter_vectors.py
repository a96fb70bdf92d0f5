#!/usr/bin/env python3
"""Writes filter_vectors.json: scipy reference vectors for `corridor_pipeline::filter`.

Run from anywhere (a dev tool; CI only reads the JSON):

    pip install scipy numpy
    python3 pipeline/tests/data/make_filter_vectors.py

Each case holds `scipy.signal.butter(order, wn)` (b, a), `lfilter_zi(b, a)` and
`filtfilt(b, a, x)` (defaults: odd extension, padlen = 3*max(len(a), len(b))) for one input x.
Rates 20, 10, 50 and 2.5 Hz with the 1 Hz cut-off, orders 1-4, inputs: random noise, a step,
a speed-like trace (ramps, cruise with fluctuations, a stop, 1/256 km/h quantisation), and
random inputs of length padlen+1 and padlen+2 (the shortest scipy accepts); plus a few other
cut-offs at 20 Hz. The random generator is seeded, so the file is reproducible for a given
numpy/scipy version.
"""
import json
import os

import numpy as np
import scipy
from scipy import signal

rng = np.random.default_rng(20170101)


def speed_like(n, fs):
    t = np.arange(n) / fs
    v = np.empty(n)
    for i, ti in enumerate(t):
        if ti < 3:
            v[i] = 1.2 * ti  # accelerate from 0
        elif ti < 8:
            v[i] = 3.6 + 0.3 * np.sin(2 * np.pi * 0.4 * ti)  # cruise
        elif ti < 12:
            v[i] = max(3.6 - 0.9 * (ti - 8), 0.0)  # stop
        else:
            v[i] = 0.0
    v = v * 4.0 + rng.normal(0, 0.05, n)
    v = np.maximum(v, 0.0)
    return np.round(v * 3.6 * 256) / 256 / 3.6


def main():
    cases = []

    def add(name, order, wn, x):
        b, a = signal.butter(order, wn)
        zi = signal.lfilter_zi(b, a)
        y = signal.filtfilt(b, a, x)
        cases.append(
            dict(name=name, order=order, wn=float(wn), b=b.tolist(), a=a.tolist(), zi=zi.tolist(),
                 x=np.asarray(x, dtype=float).tolist(), y=y.tolist())
        )

    for fs in (20.0, 10.0, 50.0, 2.5):
        for order in (1, 2, 3, 4):
            wn = 1.0 / (fs / 2.0)
            padlen = 3 * (order + 1)
            tag = f"fs{fs:g}_N{order}"
            add(f"{tag}_random", order, wn, 15.0 + 3.0 * rng.standard_normal(150))
            add(f"{tag}_step", order, wn, np.where(np.arange(60) < 30, 2.0, 22.0))
            add(f"{tag}_speed", order, wn, speed_like(int(14 * fs) if fs >= 10 else 40, fs))
            add(f"{tag}_padlen+1", order, wn, 10.0 + rng.standard_normal(padlen + 1))
            add(f"{tag}_padlen+2", order, wn, 10.0 + rng.standard_normal(padlen + 2))
    for order in (6, 8):
        add(f"fs20_N{order}_random", order, 0.1, 15.0 + 3.0 * rng.standard_normal(120))
    for cutoff in (0.3, 3.0, 7.5):
        add(f"fs20_N2_cut{cutoff:g}_random", 2, cutoff / 10.0, 15.0 + 3.0 * rng.standard_normal(120))

    out = dict(
        generator="pipeline/tests/data/make_filter_vectors.py",
        scipy=scipy.__version__,
        numpy=np.__version__,
        cases=cases,
    )
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "filter_vectors.json")
    with open(path, "w") as f:
        json.dump(out, f, separators=(",", ":"))
        f.write("\n")
    print(f"wrote {len(cases)} cases to {path} ({os.path.getsize(path)} bytes)")


if __name__ == "__main__":
    main()
