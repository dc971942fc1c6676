"""The cost of the hot calls from Python: Controller.step, FloatingMap.pinned and
pinned_from_floating (best of 5 × 20,000 calls each). Run after `pip install ./python`."""

import timeit

import numpy as np

import hzd_ndob as hz

m = hz.Model("rabbit")
c = hz.Controller(m, "rabbit", observer="hybrid", eps=0.1)
q0 = np.array([0.0294, -0.415, 0.521, 0.0386, 0.170])
qd0 = np.array([-1.0, 0.3, -0.3, 0.3, -0.3])
t = [0.0]


def step():
    t[0] += 1e-3
    c.step(t[0], q0, qd0)


fm = hz.FloatingMap(m, "torso")
base, rate = np.array([0.3, 0.9, 0.1]), np.array([0.7, 0.0, 0.2])
j, jr = q0[1:].copy(), qd0[1:].copy()

for name, f in [
    ("Controller.step", step),
    ("FloatingMap.pinned", lambda: fm.pinned(base, rate, j, jr)),
    ("pinned_from_floating", lambda: hz.pinned_from_floating(m, "torso", base, rate, j, jr)),
]:
    n = 20000
    best = min(timeit.repeat(f, number=n, repeat=5)) / n
    print(f"{name}: {best * 1e6:.2f} µs")
