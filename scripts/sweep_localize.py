#!/usr/bin/env python3
"""Sweep the geometric term of `gazepick eval identify --localize --json` offline.

Each outcome's `localized.candidates` holds every robot object's appearance distance, its
gaze-to-visible-part distance (`gaze_px`) and, from 2026-12-16, the gaze's distance to the visible
part's centroid (`centre_px`) and that part's size (`spread_px`). So a fusion rule can be tuned on
one run (tuning seeds) and then applied unchanged to another (the test protocol). Prints top-1 per
(weight, cap, scale) of the shipped rule, and with `--centre` the best of a Gaussian rule on the
centroid distance, `w * min(d^2 / 2S + ln(S / sigma^2), cap)` with `S = sigma^2 + k spread^2`.

    python3 scripts/sweep_localize.py TUNE.json [--apply W CAP SCALE TEST.json] [--centre]
"""
import itertools
import json
import math
import sys


def top1(outcomes, w, cap, scale, key="masked"):
    right = 0
    for o in outcomes:
        loc = o.get("localized")
        if loc is None:
            continue
        cands = loc["candidates"]
        if not cands:
            continue
        def score(c):
            d = cap if c["gaze_px"] is None else min(c["gaze_px"], cap)
            return c[key] + (w * (d / scale) ** 2 if loc["pose"] is not None else 0.0)
        best = min(cands, key=score)["id"]
        right += o["target_estimate"] is not None and best == o["target_estimate"]
    return right / max(1, len(outcomes))


def top1_centre(outcomes, w, sigma, k, cap):
    right = 0
    for o in outcomes:
        loc = o.get("localized")
        if loc is None or not loc["candidates"]:
            continue
        def score(c):
            if loc["pose"] is None:
                return c["masked"]
            if c.get("centre_px") is None:
                return c["masked"] + w * cap
            s = sigma ** 2 + k * c["spread_px"] ** 2
            return c["masked"] + w * min(c["centre_px"] ** 2 / (2 * s) + math.log(s / sigma ** 2), cap)
        best = min(loc["candidates"], key=score)["id"]
        right += o["target_estimate"] is not None and best == o["target_estimate"]
    return right / max(1, len(outcomes))


def main():
    tune = json.load(open(sys.argv[1]))["outcomes"]
    rows = []
    for w in [0, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 1.0, 2.0]:
        for cap in [30, 60, 100, 150, 300]:
            rows.append((top1(tune, w, cap, 100.0), w, cap))
    rows.sort(reverse=True)
    print(f"{len(tune)} trials; appearance only: {top1(tune, 0, 100, 100):.4f}")
    for r in rows[:12]:
        print(f"top1 {r[0]:.4f}  weight {r[1]}  cap {r[2]} px  (scale 100 px)")
    if "--centre" in sys.argv:
        grid = itertools.product([0.2, 0.5, 1.0, 2.0], [10, 15, 20, 30], [0, 0.5, 1, 2], [2, 4, 8])
        best = sorted(((top1_centre(tune, *g), g) for g in grid), reverse=True)[:8]
        for t, (w, sigma, k, cap) in best:
            print(f"centre rule: top1 {t:.4f}  weight {w}  sigma {sigma} px  k {k}  cap {cap}")
    if "--apply" in sys.argv:
        i = sys.argv.index("--apply")
        w, cap, scale = map(float, sys.argv[i + 1:i + 4])
        test = json.load(open(sys.argv[i + 4]))["outcomes"]
        print(f"applied to {sys.argv[i + 4]} ({len(test)} trials): {top1(test, w, cap, scale):.4f}"
              f" (appearance only {top1(test, 0, cap, scale):.4f})")


if __name__ == "__main__":
    main()
