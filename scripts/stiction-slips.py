#!/usr/bin/env python3
"""A valve whose slip times are fitted to pv, on the simulated stiction benchmark.

A research aid for docs/stiction.md (tenth session), not part of the product
or the tests. The Hammerstein fit's valve is Choudhury's model driven by the
logged op, and where the controller runs faster than the historian logs, its
slips come at other times than the true valve's (`stiction-true-valve.py`). This
script measures the lead that followed: let the data place the slips.

The valve holds between slips and, at a slip at sample t, jumps to op(t).
The slip times minimise the one-step criterion of `stiction-true-valve.py` (pv's
increments from pv's own past, the set point's moves and the valve's last
three increments and level at delay d) plus a penalty of `--penalty`
residual variances per slip. Two limits hold: op has travelled at least
0.5 % of its range since the last slip, and slips are at least 3 samples
apart. With the criterion's coefficients held, that is a shortest path over
the slip times (exact, O(N²) per pass, prefix sums for the rows inside a
segment). The coefficients are then refitted by least squares and the pass
repeated: at a penalty of 0, 0, 1 and 4 (those below the given one), then
four times at the given one. It starts from three points (Choudhury's model
at S = J = 0.5, 1 and 4 % of travel), at op's best delay and one more. The
statistic is N ln(RSS_op / RSS_slips) less the penalty per slip.

With `--band`, a slip needs op to have travelled 0.5 S to 1.2 S since the
last one, and must come before 1.2 S, for S on a grid of 0.5 % × 1.4ᵏ up to
0.9 of op's travel; each S starts from Choudhury's model at S = J = S, and
the best S and delay give the statistic.

For each case it prints a JSON line: the statistic (`lr`), the same without
the penalty (`raw`), the number of slips and, for sticky cases, `lr_true_slips`:
the LR against op of the same kind of valve (holding, jumping to op) at the
*true* valve's slip times, which tells whether the representation or the
search loses the valve. With `--bench FILE` (`stiction_bench --jsonl FILE`)
it ends with the AUCs and, per threshold and least number of slips, the
sticky and free valves the statistic flags that the combined verdict does not.

    mkdir -p DIR
    cargo run --release --example stiction_bench -- --dump 0..600 DIR
    cargo run --release --example stiction_bench -- --jsonl BENCH.jsonl
    python3 scripts/stiction-slips.py DIR --bench BENCH.jsonl [--max-samples 1500]
    python3 scripts/stiction-slips.py DIR --bench BENCH.jsonl --band --penalty 2

Needs NumPy. About 1.5 s per case of 1 500 samples.
"""

import argparse
import csv
import importlib.util
import json
import os

import numpy as np

_spec = importlib.util.spec_from_file_location("oracle", os.path.join(os.path.dirname(os.path.abspath(__file__)), "stiction-true-valve.py"))
oracle = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(oracle)

MIN_GAP = 3  # samples between slips: a row's window then spans at most one slip
MIN_TRAVEL = 0.5  # op's travel between slips, % of range (the benchmark's smallest S)
BAND = (0.5, 1.2)  # --band: op's travel at a slip, in S


def design(pv, w, sp, state, ok, d, integrating):
    """The criterion's rows: pv's own columns, the input's columns, the target."""
    k = np.arange(d + 8, len(pv))
    k = k[ok[k] & ok[k - d - 6] & ok[k - 3]]
    own = [pv[k - 1] - pv[k - 2], pv[k - 2] - pv[k - 3], state[k - 1], sp[k] - sp[k - 1], sp[k - 1] - sp[k - 2]]
    if not integrating:
        own.append(pv[k - 1])
    own.append(np.ones(len(k)))
    inp = [w[k - d - i] - w[k - d - i - 1] for i in range(3)] + [w[k - d]]
    return k, np.array(own).T, np.array(inp).T, pv[k] - pv[k - 1]


def ols(a, t):
    c = np.linalg.lstsq(a, t, rcond=None)[0]
    r = t - a @ c
    return c, (r * r).sum()


def held(op, slips, start):
    """The valve: op(start) until the first slip, then op at each slip, held."""
    x = np.full(len(op), op[start])
    for s in slips:
        x[s:] = op[s]
    return x


def slip_times(k, d, a, g, h, op, penalty, band=None):
    """Slip times minimising Σ residual² + penalty per slip, coefficients held.

    Rows are indexed by m = k − d, the valve sample they read. A row whose
    window (m − 2 … m) holds no slip reads the segment's level only; the three
    rows from a slip read its jump through g. With `band` (lo, hi,
    horizon): a slip needs op's travel in [lo, hi] and must come by the
    horizon (the first sample where op has travelled hi); the first slip
    only needs lo. None when no slip sequence meets that.
    """
    n = len(op)
    row = np.zeros(n, dtype=bool)
    row[k - d] = True
    at = np.zeros(n)
    at[k - d] = a
    c0 = np.concatenate([[0], np.cumsum(row)])
    c1 = np.concatenate([[0], np.cumsum(at)])
    c2 = np.concatenate([[0], np.cumsum(at * at)])

    def inside(lo, hi, v):  # rows m in [lo, hi) at valve level v
        hi = np.maximum(hi, lo)
        return (c2[hi] - c2[lo]) - 2 * h * v * (c1[hi] - c1[lo]) + h * h * v * v * (c0[hi] - c0[lo])

    m0, m1 = (k - d).min(), (k - d).max() + 1
    cost = np.full(n + 1, np.inf)
    back = np.full(n + 1, -1)
    cost[m0] = 0.0  # the record starts stuck at op(m0)
    for t in range(m0 + MIN_GAP, m1):
        tp = np.arange(m0, t - MIN_GAP + 1)
        tp = tp[np.isfinite(cost[tp])]
        jump = op[t] - op[tp]
        if band is None:
            keep = np.abs(jump) >= MIN_TRAVEL
        else:
            lo, hi, horizon = band
            keep = (np.abs(jump) >= lo) & (np.abs(jump) <= hi) & ((horizon[tp] >= t) | (tp == m0))
            keep |= (tp == m0) & (np.abs(jump) >= lo)
        if not keep.any():
            continue
        tp, jump = tp[keep], jump[keep]
        # The previous segment's own rows start after its three jump rows.
        c = cost[tp] + inside(np.where(tp == m0, tp, tp + MIN_GAP), np.full(len(tp), t), op[tp])
        for i in range(3):
            if t + i < n and row[t + i]:
                c = c + (at[t + i] - g[i] * jump - h * op[t]) ** 2
        j = np.argmin(c + penalty)
        cost[t], back[t] = c[j] + penalty, tp[j]
    last = np.arange(m0, m1)
    last = last[np.isfinite(cost[last])]
    if band is not None:
        last = last[(band[2][last] >= m1) | (last == m0)]
        if len(last) == 0:
            return None, 0
    end = cost[last] + inside(np.where(last == m0, last, np.minimum(last + MIN_GAP, m1)), np.full(len(last), m1), op[last])
    t = last[np.argmin(end)]
    slips = []
    while t > m0:
        slips.append(t)
        t = back[t]
    return held(op, slips[::-1], m0), len(slips)


def fit(pv, op, sp, state, ok, integrating, d, penalty):
    """(statistic, slips, rows) at delay d."""
    k, z, x_op, t = design(pv, op, sp, state, ok, d, integrating)
    _, rss_op = ols(np.hstack([z, x_op]), t)
    n = len(t)
    var = rss_op / n
    nz = z.shape[1]
    best = None
    for s in (0.5, 1.0, 4.0):
        _, z0, x0, t0 = design(pv, oracle.choudhury(op, s, s, 0.5 * s), sp, state, ok, d, integrating)
        c, _ = ols(np.hstack([z0, x0]), t0)
        for p in [0, 0] + [q for q in (1, 4) if q < penalty] + [penalty] * 4:
            x, m = slip_times(k, d, t - z @ c[:nz], c[nz:nz + 3], c[-1], op, p * var)
            _, z1, x1, t1 = design(pv, x, sp, state, ok, d, integrating)
            c, rss = ols(np.hstack([z1, x1]), t1)
            if p == penalty and (best is None or rss + penalty * var * m < best[0] + penalty * var * best[1]):
                best = (rss, m)
    return n * np.log(rss_op / best[0]) - penalty * best[1], best[1], n


def horizon(op, travel):
    """First sample after each t where op has travelled `travel` from op(t) (len(op) if never)."""
    n = len(op)
    out = np.full(n, n)
    for t in range(n - 1):
        far = np.abs(op[t + 1:] - op[t]) >= travel
        j = np.argmax(far)
        if far[j]:
            out[t] = t + 1 + j
    return out


def fit_band(pv, op, sp, state, ok, integrating, d, s, penalty):
    """(statistic, slips, rows) at delay d, slips at op travels of 0.5 S to 1.2 S.

    Starts from Choudhury's model at S = J = s, which also stands as a
    candidate of no slips.
    """
    k, z, x_op, t = design(pv, op, sp, state, ok, d, integrating)
    _, rss_op = ols(np.hstack([z, x_op]), t)
    n = len(t)
    var = rss_op / n
    nz = z.shape[1]
    band = (BAND[0] * s, BAND[1] * s, horizon(op, BAND[1] * s))
    _, z0, x0, t0 = design(pv, oracle.choudhury(op, s, s, 0.5 * s), sp, state, ok, d, integrating)
    c, rss = ols(np.hstack([z0, x0]), t0)
    best = (rss, 0)
    for p in [0, 0] + [penalty] * 3:
        x, m = slip_times(k, d, t - z @ c[:nz], c[nz:nz + 3], c[-1], op, p * var, band)
        if x is None:
            break
        _, z1, x1, t1 = design(pv, x, sp, state, ok, d, integrating)
        c, rss = ols(np.hstack([z1, x1]), t1)
        if p == penalty and rss + penalty * var * m < best[0] + penalty * var * best[1]:
            best = (rss, m)
    return n * np.log(rss_op / best[0]) - penalty * best[1], best[1], n


def load(directory, i):
    case = json.load(open(os.path.join(directory, f"case{i}.json")))["case"]
    rows = list(csv.DictReader(open(os.path.join(directory, f"case{i}.csv"))))
    col = {c: np.array([float(r[c]) for r in rows]) for c in ("pv", "op", "sp", "mode", "valve")}
    ok = np.isfinite(col["pv"]) & np.isfinite(col["op"]) & (col["mode"] > 0.5)
    pv, op, valve, sp = (np.where(ok, col[c], 0.0) for c in ("pv", "op", "valve", "sp"))
    return case, pv, op, valve, sp, ok


def auc(pos, neg):
    pos, neg = np.array(pos)[:, None], np.array(neg)[None, :]
    return float(((pos > neg).sum() + 0.5 * (pos == neg).sum()) / pos.size / neg.size)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dir", help="directory written by stiction_bench --dump")
    ap.add_argument("--penalty", type=float, default=6.0, help="cost of a slip, in residual variances")
    ap.add_argument("--max-samples", type=int, default=1500, help="skip longer records (the replica is slow)")
    ap.add_argument("--band", action="store_true", help="slips only at op travels of 0.5 S to 1.2 S, S on a grid (with --penalty 2 in docs/stiction.md)")
    ap.add_argument("--bench", help="stiction_bench --jsonl output, for the summary against the combined verdict")
    args = ap.parse_args()
    ids = sorted(int(f[4:-5]) for f in os.listdir(args.dir) if f.startswith("case") and f.endswith(".json"))
    out = []
    for i in ids:
        case, pv, op, valve, sp, ok = load(args.dir, i)
        if case["samples"] > args.max_samples:
            continue
        state = oracle.ewma(pv, 0.2, ok) - pv
        integ = case["integrating"]
        d = min((oracle.rss(pv, op, sp, state, ok, d, integ)[0], d) for d in range(1, 11))[1]
        delays = sorted({d, min(d + 1, 10)})
        if args.band:
            lo, hi = np.percentile(op[ok], [1, 99])
            grid = [s for s in 0.5 * 1.4 ** np.arange(12) if s <= 0.9 * (hi - lo)] or [0.5]
            lr, slips, n = max(fit_band(pv, op, sp, state, ok, integ, dd, s, args.penalty) for dd in delays for s in grid)
        else:
            lr, slips, n = max(fit(pv, op, sp, state, ok, integ, dd, args.penalty) for dd in delays)
        r = {"case": i, "sticky": case["sticky"], "substeps": case["substeps"], "lr": lr, "raw": lr + args.penalty * slips, "slips": slips, "rows": n}
        if case["sticky"]:
            lin = oracle.best(pv, op, sp, state, ok, integ)
            moves = np.flatnonzero(np.abs(np.diff(valve)) > 1e-9) + 1
            starts = moves[np.concatenate([[True], np.diff(moves) > 1])] if len(moves) else moves
            x = held(op, list(starts), 0)
            r["lr_true_slips"] = lin[1] * np.log(lin[0] / oracle.best(pv, x, sp, state, ok, integ)[0])
        print(json.dumps(r), flush=True)
        out.append(r)
    if not args.bench:
        return
    flagged = {}
    for line in open(args.bench):
        b = json.loads(line)
        flagged[b["case"]["id"]] = b["assessment"]["verdict"] in ("likely", "possible")
    st = [r for r in out if r["sticky"]]
    fr = [r for r in out if not r["sticky"]]
    print(f"\n{len(st)} sticky, {len(fr)} free; AUC {auc([r['lr'] for r in st], [r['lr'] for r in fr]):.3f}, without the penalty {auc([r['raw'] for r in st], [r['raw'] for r in fr]):.3f}")
    print("least slips, threshold: sticky flagged, free flagged; of them not flagged by the combined verdict: sticky, free")
    for least in (1, 2, 4, 8):
        for thr in (16, 40, 80):
            hit = [r for r in out if r["lr"] >= thr and r["slips"] >= least]
            new = [r for r in hit if not flagged[r["case"]]]
            print(f"  {least} {thr:3d}: {sum(r['sticky'] for r in hit):3d} {sum(not r['sticky'] for r in hit):3d}; {sum(r['sticky'] for r in new):3d} {sum(not r['sticky'] for r in new):3d}")


if __name__ == "__main__":
    main()
