#!/usr/bin/env python3
"""Sweep the geometric term of `gazepick eval identify --localize --json` offline.

Each outcome's `localized.candidates` holds every robot object's appearance distance and its
gaze-to-visible-part distance, so the fusion rule can be tuned on one run (tuning seeds) and then
applied unchanged to another (the test protocol). Prints top-1 per (weight, cap, scale).

    python3 scripts/sweep_localize.py TUNE.json [--apply W CAP SCALE TEST.json]
"""
import json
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
    if "--apply" in sys.argv:
        i = sys.argv.index("--apply")
        w, cap, scale = map(float, sys.argv[i + 1:i + 4])
        test = json.load(open(sys.argv[i + 4]))["outcomes"]
        print(f"applied to {sys.argv[i + 4]} ({len(test)} trials): {top1(test, w, cap, scale):.4f}"
              f" (appearance only {top1(test, 0, cap, scale):.4f})")


if __name__ == "__main__":
    main()
