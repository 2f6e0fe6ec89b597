#!/usr/bin/env python3
"""The v1 loop of SPEC 2.5 in plain Python (the `math` module, no numpy): the `example1`
preset without noise under Euler–Maruyama with the law at every step (SPEC 2.1-2.6), written
from the SPEC alone. Two uses (issue 25's "one v1 run against the plain Python loop"):

  python3 benches/v1_loop.py [BACKSTEP]           # default target/release/backstep
  python3 benches/v1_loop.py --check [BACKSTEP]   # 1. alone, the factorised loop (1 s)

1. An independent implementation: the indices of its run against `backstep simulate`'s for
   the same spec (`--set sim.scheme="euler_maruyama" --set noise.intensity=0`), which SPEC
   2.5 says agree to rounding in the deterministic case. It prints their relative
   differences and exits 1 past 1e-9 (`.ci/test` runs `--check`).
2. A baseline: the whole process of each, timed (median of 3 runs each, interleaved), and
   their ratio, for two Python loops: the plain one, with ||P(Z)||^2 summed over every node
   as the paper writes it, and one with the factorised axis sums backstep uses (SPEC 2.4).
"""

import json
import math
import subprocess
import sys
import time

# The preset (src/sim/presets.rs; SPEC 2.1-2.4, section 4 of SPEC for the paper's values).
T_END, DT, SAMPLE_DT = 50.0, 0.001, 0.01
X0 = (0.0, 0.0)
BETA = 118.0 / 121.0
LAMBDA = (6.0, 4.0)
SIGMA = (0.01, 0.01)
GAMMA = (0.3, 0.3)
KB = (1.1, 1.74)
ETA = 2.0
GRID = [-5.0 + 10.0 * k / 6.0 for k in range(7)]
ALPHA_H, C_H, B1_H, RHO0 = 1.0, 3.1635, 0.345, 0.0
ONSET = 10.0


def yd(t):
    return 0.6 * math.sin(0.5 * t) + 0.5 * math.sin(t)


def axis(z):
    """One axis of ||P(Z)||^2 for a tensor grid: sum over its points of exp(-2 (z - g)^2 / eta^2)."""
    s = 0.0
    for g in GRID:
        d = z - g
        s += math.exp(-2.0 * d * d / (ETA * ETA))
    return s


NODES1 = [(a, b) for a in GRID for b in GRID]
NODES2 = [(a, b, c) for a in GRID for b in GRID for c in GRID]


def direct(z, nodes):
    """||P(Z)||^2 as the paper writes it: the sum over every node of P_k(Z)^2 =
    exp(-2 ||Z - c_k||^2 / eta^2) (49 and 343 nodes)."""
    s = 0.0
    for c in nodes:
        d = 0.0
        for zi, ci in zip(z, c):
            d += (zi - ci) * (zi - ci)
        s += math.exp(-2.0 * d / (ETA * ETA))
    return s


def pw(z, p):
    """The odd-root power sign(z) |z|^p."""
    if z == 0.0:
        return 0.0
    return math.copysign(abs(z) ** p, z)


def run(factorised=True):
    n_steps = round(T_END / DT)
    every = round(SAMPLE_DT / DT)
    x1, x2 = X0
    th1, th2 = 0.0, 0.0
    v_prev, rho = 0.0, RHO0
    output_index = effort_index = 0.0
    p = 4.0 * BETA - 3.0
    for k in range(n_steps + 1):
        t = k * DT
        # The law, SPEC 2.4 (eqs. (20), (30), (45), (65), (70)).
        y_d = yd(t)
        z1 = x1 - y_d
        d1 = KB[0] ** 4 - z1 ** 4
        p1 = axis(x1) * axis(y_d) if factorised else direct((x1, y_d), NODES1)
        a1 = (-LAMBDA[0] * pw(z1, p) * d1 ** (1.0 - BETA)
              - z1 ** 3 / (2.0 * d1)
              - z1 ** 3 * th1 * p1 / (2.0 * GAMMA[0] ** 2 * d1)
              - 3.0 * z1 / (4.0 * d1 ** (1.0 / 3.0)))
        z2 = x2 - a1
        d2 = KB[1] ** 4 - z2 ** 4
        p2 = (axis(x1) * axis(x2) * axis(th1) if factorised
              else direct((x1, x2, th1), NODES2))
        v = (-LAMBDA[1] * pw(z2, p) * d2 ** (1.0 - BETA)
             - z2 ** 3 / (2.0 * d2)
             - z2 ** 3 * th2 * p2 / (2.0 * GAMMA[1] ** 2 * d2))
        dth1 = -SIGMA[0] * th1 + z1 ** 6 * p1 / (2.0 * GAMMA[0] ** 2 * d1 ** 2)
        dth2 = -SIGMA[1] * th2 + z2 ** 6 * p2 / (2.0 * GAMMA[1] ** 2 * d2 ** 2)
        # The hysteresis from v_{k-1} to v_k, SPEC 2.3 (exact for v moving linearly).
        dv = v - v_prev
        s = (dv > 0) - (dv < 0)
        e = math.exp(-ALPHA_H * abs(dv))
        w = rho - C_H * v_prev
        w = w * e + (B1_H - C_H) * s * (1.0 - e) / ALPHA_H
        rho = C_H * v + w
        v_prev = v
        # The fault, eq. (83).
        if t >= ONSET:
            u = (0.2 + 0.8 * math.exp(-0.2 * t)) * rho + math.cos(x1) ** 2 * x2
        else:
            u = v
        if k % every == 0:
            output_index += z1 * z1
            effort_index += u * u
        if k == n_steps:
            break
        # Example 1's drift, eq. (82), one Euler step (no noise).
        f1 = x1 * x1 + 5.0 * x2 + 0.5 * math.sin(x1 * x1)
        f2 = x2 * x2 * math.sin(x2 * x2) + 3.0 * u + math.sin(u * u)
        x1, x2 = x1 + f1 * DT, x2 + f2 * DT
        th1, th2 = th1 + dth1 * DT, th2 + dth2 * DT
    return {"output_index": output_index, "control_effort_index": effort_index}


def backstep(binary):
    out = subprocess.run(
        [binary, "simulate", "--preset", "example1", "--set", 'sim.scheme="euler_maruyama"',
         "--set", "noise.intensity=0", "--format", "summary"],
        check=True, capture_output=True, text=True).stdout
    return json.loads(out)


def timed(f):
    began = time.perf_counter()
    value = f()
    return time.perf_counter() - began, value


def main():
    if len(sys.argv) > 2 and sys.argv[1] == "--run":
        print(json.dumps(run(factorised=sys.argv[2] == "factorised")))
        return 0
    check = len(sys.argv) > 1 and sys.argv[1] == "--check"
    args = sys.argv[2:] if check else sys.argv[1:]
    binary = args[0] if args else "target/release/backstep"
    theirs = backstep(binary)
    worst = 0.0
    results = {"factorised": run(True)} if check else {"factorised": run(True), "direct": run(False)}
    for loop, ours in results.items():
        for name in ("output_index", "control_effort_index"):
            rel = abs(ours[name] - theirs[name]) / abs(theirs[name])
            worst = max(worst, rel)
            print(f"{name}: Python ({loop} sum) {ours[name]!r}, backstep {theirs[name]!r}, "
                  f"relative difference {rel:.2e}")
    if check:
        print("agree to 1e-9" if worst <= 1e-9 else "DISAGREE past 1e-9")
        return 1 if worst > 1e-9 else 0
    # Whole processes, interleaved: the Python interpreter running each loop, the binary.
    times = {"factorised": [], "direct": [], "backstep": []}
    for _ in range(3):
        for loop in ("factorised", "direct"):
            times[loop].append(timed(lambda: subprocess.run(
                [sys.executable, __file__, "--run", loop], check=True, capture_output=True))[0])
        times["backstep"].append(timed(lambda: backstep(binary))[0])
    with open("/proc/loadavg") as f:
        load = f.read().split()[0]
    bs = sorted(times["backstep"])[1]
    print(f"whole process, median of 3 interleaved rounds ({binary}: {bs * 1e3:.1f} ms, runs "
          f"{', '.join(f'{x * 1e3:.1f}' for x in times['backstep'])}); load {load}, "
          f"Python {sys.version.split()[0]}:")
    for loop, label in (("direct", "the plain loop (the paper's sum over the 49 + 343 nodes)"),
                        ("factorised", "the loop with backstep's factorised sums (SPEC 2.4)")):
        py = sorted(times[loop])[1]
        print(f"  {label}: {py * 1e3:.0f} ms (runs {', '.join(f'{x * 1e3:.0f}' for x in times[loop])}): "
              f"{py / bs:.0f}x (range {min(times[loop]) / max(times['backstep']):.0f}x to "
              f"{max(times[loop]) / min(times['backstep']):.0f}x)")
    return 1 if worst > 1e-9 else 0


if __name__ == "__main__":
    sys.exit(main())
