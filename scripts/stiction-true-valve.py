#!/usr/bin/env python3
"""What the Hammerstein fit could reach on the simulated stiction benchmark.

A research aid for docs/stiction.md, not part of the product or the tests.
It reads the records that `stiction_bench --dump A..B DIR` writes (pv, op,
sp, mode and the simulator's true valve position per sample, and each
case's parameters) and, with a NumPy replica of the fit's one-step
criterion (`src/diag/stiction/arx.rs`: pv's increments from its own last
two increments, its smoothed state, the set point's moves, the input's
last three increments at delay d, the input's level where the process
integrates and pv's level where it does not; each input at its best delay
of 1 to 10), prints per sticky case (Choudhury valve) the LR against op of

- the true valve position (what any valve model could reach), and
- Choudhury's model driven by the *logged* op at the true S and J (the
  best of the fit's three first break-aways): what the fit can reach,

and the correlation of the two valves' increments. With `--proportional`
it also prints the LR of Choudhury's model (true S and J) driven by op less
the controller's proportional answer, op − α K̂c e (K̂c from Δop on Δe and
e, α ½ and 1): the driver with the controller's answer to a slip taken out.

Then it sums both by the number of controller steps per logged sample.
Where the controller runs faster than the historian logs, the valve's
break-aways are decided by op between two samples, and the model on the
logged op loses their timing.

    mkdir -p DIR
    cargo run --release --example stiction_bench -- --dump 0..600 DIR
    python3 scripts/stiction-true-valve.py DIR [--max-samples 3000] [--proportional]

Needs NumPy. Records longer than 6000 samples are block-averaged to about
3000 rows, as the fit does.
"""

import argparse
import collections
import csv
import json
import os

import numpy as np

YES = 16.0  # thresholds::HAMMERSTEIN_LR[2]


def ewma(x, a, ok):
    out = np.zeros_like(x)
    s = None
    for k in range(len(x)):
        if not ok[k]:
            s = None
            continue
        s = x[k] if s is None else (1 - a) * s + a * x[k]
        out[k] = s
    return out


def rss(pv, w, sp, state, ok, d, integrating):
    k = np.arange(d + 8, len(pv))
    k = k[ok[k] & ok[k - d - 6] & ok[k - 3]]
    cols = [pv[k - 1] - pv[k - 2], pv[k - 2] - pv[k - 3], state[k - 1], sp[k] - sp[k - 1], sp[k - 1] - sp[k - 2]]
    cols += [w[k - d - i] - w[k - d - i - 1] for i in range(3)]
    cols.append(w[k - d] if integrating else pv[k - 1])
    if not integrating:
        cols.append(w[k - d])
    cols.append(np.ones(len(k)))
    a = np.array(cols).T
    t = pv[k] - pv[k - 1]
    c = np.linalg.lstsq(a, t, rcond=None)[0]
    return ((t - a @ c) ** 2).sum(), len(t)


def best(pv, w, sp, state, ok, integrating):
    return min(rss(pv, w, sp, state, ok, d, integrating) for d in range(1, 11))


def choudhury(u, s, j, first):
    """Choudhury, Thornhill & Shah (2005), stuck at u[0], first break-away `first`."""
    y = xp = xss = u[0]
    stuck, dst, dmv, lim0 = True, 0.0, 0.0, first
    out = np.empty(len(u))
    for k, x in enumerate(u):
        sg = np.sign(x - xp)
        if not stuck:
            if sg == 0 or (dmv != 0 and sg != dmv):
                stuck, xss, dst = True, xp, dmv
            else:
                dmv, y = sg, x - sg * (s - j) / 2
        if stuck:
            disp = x - xss
            sd = np.sign(disp)
            lim = lim0 if lim0 is not None else (j if dst != 0 and sd == dst else s)
            if sd != 0 and abs(disp) > lim:
                lim0, stuck, dmv, y = None, False, sd, x - sd * (s - j) / 2
        xp = x
        out[k] = y
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dir", help="directory written by stiction_bench --dump")
    ap.add_argument("--max-samples", type=int, default=3000, help="skip longer records (the replica is slow)")
    ap.add_argument("--proportional", action="store_true", help="also drive the model by op less the controller's proportional answer")
    args = ap.parse_args()
    alphas = (0.5, 1.0) if args.proportional else ()
    by_m = collections.defaultdict(lambda: [0, 0, 0, [], 0, [0] * len(alphas)])
    ids = sorted(int(f[4:-5]) for f in os.listdir(args.dir) if f.startswith("case") and f.endswith(".json"))
    for i in ids:
        case = json.load(open(os.path.join(args.dir, f"case{i}.json")))["case"]
        if case["valve"]["type"] != "stiction" or case["samples"] > args.max_samples:
            continue
        rows = list(csv.DictReader(open(os.path.join(args.dir, f"case{i}.csv"))))
        col = {c: np.array([float(r[c]) for r in rows]) for c in ("pv", "op", "sp", "mode", "valve")}
        ok = np.isfinite(col["pv"]) & np.isfinite(col["op"]) & (col["mode"] > 0.5)
        pv, op, valve, sp = (np.where(ok, col[c], 0.0) for c in ("pv", "op", "valve", "sp"))
        if len(pv) > 6000:
            q = len(pv) // 3000
            n = len(pv) // q * q
            pv, op, valve, sp = (x[:n].reshape(-1, q).mean(1) for x in (pv, op, valve, sp))
            ok = ok[:n].reshape(-1, q).all(1)
        state = ewma(pv, 0.2, ok) - pv
        integ = case["integrating"]
        lin = best(pv, op, sp, state, ok, integ)

        def lr(w):
            return lin[1] * np.log(lin[0] / best(pv, w, sp, state, ok, integ)[0])

        s, j = case["valve"]["s"], case["valve"]["j"]
        true = lr(valve)
        model, w = max(((lr(w), w) for w in (choudhury(op, s, j, f * s) for f in (0.25, 0.5, 1.0))), key=lambda t: t[0])
        if alphas:
            # The controller's gain from its own moves: Δop = Kc Δe + Kc/Ti e + c.
            e = sp - pv
            k = np.arange(1, len(pv))
            k = k[ok[k] & ok[k - 1]]
            kc = np.linalg.lstsq(np.c_[e[k] - e[k - 1], e[k], np.ones(len(k))], op[k] - op[k - 1], rcond=None)[0][0]
            prop = [max(lr(choudhury(op - a * kc * e, s, j, f * s)) for f in (0.25, 0.5, 1.0)) for a in alphas]
        dv, dw = np.diff(valve), np.diff(w)
        corr = float(np.corrcoef(dv, dw)[0, 1]) if dv.std() > 0 and dw.std() > 0 else 0.0
        extra = "".join(f"  op - {a:g} Kc e {x:8.1f}" for a, x in zip(alphas, prop)) if alphas else ""
        print(f"case {i:3d}  controller steps per sample {case['substeps']:2d}  LR true valve {true:8.1f}  model on logged op {model:8.1f}  increments' correlation {corr:5.2f}{extra}", flush=True)
        t = by_m[case["substeps"]]
        t[0] += 1
        t[1] += true >= YES
        t[2] += true >= YES and model >= YES
        t[3].append(corr)
        t[4] += model >= YES
        for n, x in enumerate(prop if alphas else ()):
            t[5][n] += x >= YES
    print(f"\ncontroller steps per sample: cases, true valve at LR >= {YES:g}, of those the model on logged op too, median correlation of the valves' increments")
    for m in sorted(by_m):
        t = by_m[m]
        print(f"  {m:2d}: {t[0]:3d} {t[1]:3d} {t[2]:3d} {np.median(t[3]):5.2f}")
    if alphas:
        print(f"\nmodel at LR >= {YES:g} (of all cases, true valve or not): on op, " + ", ".join(f"on op - {a:g} Kc e" for a in alphas))
        tot = [sum(by_m[m][4] for m in by_m)] + [sum(by_m[m][5][n] for m in by_m) for n in range(len(alphas))]
        print("  " + " ".join(f"{x:3d}" for x in tot))


if __name__ == "__main__":
    main()
