#!/usr/bin/env python3
"""The scale scenarios' ground truth as a check of the verdicts.

    scripts/check-scale-truth.py [--bin target/release/forensics] [--out DIR]
                                 [--case scale-quarter-1min ...] [--window auto]

For each scenario (benches/data/<case>.scenario.toml) it simulates the log
once into DIR (default ../scale-out, as scripts/bench-scale.sh; reused when
present), runs

    forensics oscillation LOG --plant P --json [--window W]

with the default windows (the point: the answer must not depend on a
guessed window), and compares with <case>.truth.json:

- sticky valves: every truth stiction loop should be named a root cause of
  an oscillation, or be called sticky by its loop verdict;
- wrong root causes: a root cause that is not a truth sticky valve (the
  scale scenarios' other oscillations are feed-forward disturbances entering
  through an MPC, which have no loop to blame);
- sticky verdicts on loops whose valve does not stick.

Prints a Markdown table (one row per case) and the details, and exits 1 when
a check fails with --strict. The figures in docs/benchmarks.md come from it.
"""

import argparse
import json
import pathlib
import subprocess
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent


def run(cmd):
    t = time.time()
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode not in (0, 1):
        sys.exit(f"check-scale-truth: {' '.join(map(str, cmd))} failed ({p.returncode}): {p.stderr.strip()[-400:]}")
    return p.stdout, time.time() - t


def loop_verdict(loop):
    # The loop table's verdict: the thesis test's, with the stiction
    # assessment deciding where it could not judge, a "likely" making it
    # stiction and an "unlikely" demoting a thesis stiction (docs/stiction.md).
    return loop.get("verdict")


def check(case, args):
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    scenario = ROOT / "benches" / "data" / f"{case}.scenario.toml"
    log = out / f"{case}.parquet"
    if not log.exists():
        run([args.bin, "simulate", scenario, "-o", log, "-q"])
    truth = json.loads((out / f"{case}.truth.json").read_text())
    plant = out / f"{case}.plant.toml"
    cmd = [args.bin, "oscillation", log, "--plant", plant, "--json", "-q"]
    if args.window:
        cmd += ["--window", args.window]
    saved = out / f"{case}.oscillation.json"
    if args.reuse and saved.exists():
        text, secs = saved.read_text(), float("nan")
    else:
        text, secs = run(cmd)
        saved.write_text(text)
    r = json.loads(text)
    sticky = {s["loop"] for s in truth["stiction"]}
    fundamentals = [d for d in r["diagnosis"] if d.get("harmonic_of") is None]
    roots = {d["root_cause"] for d in fundamentals if d.get("root_cause")}
    called_sticky = {l.get("loop", l.get("name")) for l in r["loops"] if loop_verdict(l) == "stiction"}
    found = {s for s in sticky if s in roots or s in called_sticky}
    wrong_roots = sorted(roots - sticky)
    wrong_sticky = sorted(called_sticky - sticky)
    row = {
        "case": case,
        "windows": f"{r['windowing']['windows']} × {r['windowing']['length']} ({r['windowing']['mode']})",
        "seconds": round(secs, 1),
        "sticky": f"{len(found)}/{len(sticky)}",
        "roots": ", ".join(sorted(roots & sticky)) or "—",
        "missed": ", ".join(sorted(sticky - found)) or "—",
        "wrong_roots": ", ".join(wrong_roots) or "—",
        "wrong_sticky": ", ".join(wrong_sticky) or "—",
        "oscillations": [d["headline"] if "headline" in d else f"{d['period_s']:.0f} s root {d.get('root_cause')}" for d in fundamentals],
    }
    ok = not (sticky - found) and not wrong_roots and not wrong_sticky
    return row, ok


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bin", default=str(ROOT / "target" / "release" / "forensics"))
    ap.add_argument("--out", default=str(ROOT.parent / "scale-out"))
    ap.add_argument("--case", action="append", help="scenario name (default both scale scenarios)")
    ap.add_argument("--window", help="--window for oscillation (default: the command's own choice)")
    ap.add_argument("--strict", action="store_true", help="exit 1 when a check fails")
    ap.add_argument("--reuse", action="store_true", help="read DIR/<case>.oscillation.json from the last run instead of running again")
    args = ap.parse_args()
    cases = args.case or ["scale-quarter-1min", "scale-week-1s"]
    rows, all_ok = [], True
    for c in cases:
        row, ok = check(c, args)
        rows.append(row)
        all_ok &= ok
    print("| scenario | windows | time | sticky valves found | right root causes | missed | wrong root causes | wrongly sticky |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        print(f"| {r['case']} | {r['windows']} | {r['seconds']} s | {r['sticky']} | {r['roots']} | {r['missed']} | {r['wrong_roots']} | {r['wrong_sticky']} |")
    for r in rows:
        print(f"\n{r['case']}:")
        for o in r["oscillations"]:
            print(f"  - {o}")
    if args.strict and not all_ok:
        sys.exit(1)


if __name__ == "__main__":
    main()
