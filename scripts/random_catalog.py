#!/usr/bin/env python3
"""Write a training catalog: scenes/catalog.toml plus procedurally drawn objects in look-alike pairs.

    python3 scripts/random_catalog.py --pairs 8 --seed 1 > /tmp/catalog-train.toml
    gazepick dataset --catalog /tmp/catalog-train.toml --out DIR

The matching network learns "the same object" better from many identities than from the catalog's
15 training objects alone; each drawn object has a sibling that differs in one detail (a band, a
panel, the stripe count, the lid, the glyph rows), as the catalog's own look-alike families do.
The drawn objects are not `table1`, so occlusion200 and the unseen spec never draw them. Standard
library only; the same seed writes the same file.
"""

import argparse
import colorsys
import copy
import random
import sys
from pathlib import Path

KINDS = ("box", "can", "jar", "bottle")


def colour(rng, s=(0.2, 0.95), v=(0.25, 0.95)):
    r, g, b = colorsys.hsv_to_rgb(rng.random(), rng.uniform(*s), rng.uniform(*v))
    return "#%02x%02x%02x" % (round(r * 255), round(g * 255), round(b * 255))


def span(rng, lo=0.0, hi=1.0, min_len=0.08, max_len=0.5):
    length = rng.uniform(min_len, min(max_len, hi - lo))
    a = rng.uniform(lo, hi - length)
    return [round(a, 3), round(a + length, 3)]


def draw(rng, name, family):
    kind = rng.choice(KINDS)
    if kind == "box":
        size = [rng.uniform(0.03, 0.09), rng.uniform(0.02, 0.05), rng.uniform(0.04, 0.15)]
        shape = [0.1, 0.1]
    elif kind == "can":
        r = rng.uniform(0.025, 0.05)
        size, shape = [r, r, rng.uniform(0.035, 0.11)], [0.1, 1.0]
    elif kind == "jar":
        r = rng.uniform(0.028, 0.045)
        size, shape = [r, r * rng.uniform(0.9, 1.0), rng.uniform(0.04, 0.075)], [0.3, 1.0]
    else:
        r = rng.uniform(0.018, 0.035)
        size, shape = [r, r * rng.uniform(0.75, 1.0), rng.uniform(0.09, 0.15)], [rng.uniform(0.2, 0.4), rng.uniform(0.35, 1.0)]
    a = {"base": colour(rng), "lid": colour(rng), "gloss": round(rng.uniform(0.1, 0.7), 2)}
    if kind == "box" and rng.random() < 0.6:
        a["back"] = colour(rng, s=(0.0, 0.4), v=(0.6, 0.95))
    a["band"] = [{"v": span(rng, max_len=0.3), "color": colour(rng)} for _ in range(rng.randint(0, 2))]
    a["stripes"] = [
        {"u": span(rng, 0.2, 0.8, 0.2), "v": span(rng, max_len=0.3), "count": rng.randint(2, 12),
         "width": round(rng.uniform(0.2, 0.6), 2), "color": colour(rng)}
        for _ in range(rng.randint(0, 1))
    ]
    a["panel"] = [
        {"u": span(rng, 0.2, 0.8, 0.15), "v": span(rng, 0.1, 0.9, 0.15), "color": colour(rng),
         "shape": rng.choice(["rect", "ellipse"])}
        for _ in range(rng.randint(0, 2))
    ]
    a["glyphs"] = [
        {"u": span(rng, 0.2, 0.8, 0.3), "v": span(rng, 0.1, 0.9, 0.1, 0.4), "rows": rng.randint(1, 8),
         "color": colour(rng, v=(0.05, 0.5)), "seed": rng.randint(1, 10_000)}
        for _ in range(rng.randint(1, 2))
    ]
    return {"name": name, "family": family, "size_m": [round(x, 3) for x in size], "shape": [round(x, 2) for x in shape],
            "mass_kg": round(rng.uniform(0.2, 1.0), 2), "appearance": a}


def sibling(rng, obj, name):
    """The same object with one detail changed."""
    s = copy.deepcopy(obj)
    s["name"] = name
    a = s["appearance"]
    change = rng.choice(["band", "panel", "stripes", "lid", "glyphs"])
    if change == "band":
        a["band"].append({"v": span(rng, max_len=0.15), "color": colour(rng)})
    elif change == "panel":
        if a["panel"] and rng.random() < 0.5:
            a["panel"][0]["color"] = colour(rng)
        else:
            a["panel"].append({"u": span(rng, 0.3, 0.7, 0.15), "v": span(rng, 0.3, 0.7, 0.15), "color": colour(rng),
                               "shape": rng.choice(["rect", "ellipse"])})
    elif change == "stripes":
        if a["stripes"]:
            a["stripes"][0]["count"] = max(1, a["stripes"][0]["count"] + rng.choice([-3, -2, 2, 3]))
        else:
            a["stripes"].append({"u": span(rng, 0.2, 0.8, 0.2), "v": span(rng, max_len=0.25), "count": rng.randint(3, 10),
                                 "width": 0.4, "color": colour(rng)})
    elif change == "lid":
        a["lid"] = colour(rng)
    else:
        a["glyphs"][0]["rows"] = a["glyphs"][0]["rows"] % 8 + 1
        a["glyphs"][0]["seed"] = rng.randint(1, 10_000)
    return s


def value(v):
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, list):
        return "[" + ", ".join(value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + " }"
    return repr(v)


def toml(obj):
    lines = ["[[object]]"]
    for k in ("name", "family", "size_m", "shape", "mass_kg"):
        lines.append(f"{k} = {value(obj[k])}")
    lines.append("[object.appearance]")
    for k, v in obj["appearance"].items():
        if v != []:
            lines.append(f"{k} = {value(v)}")
    return "\n".join(lines)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--pairs", type=int, default=8, help="look-alike pairs to draw")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--base", type=Path, default=Path(__file__).resolve().parent.parent / "scenes" / "catalog.toml")
    args = p.parse_args()
    rng = random.Random(args.seed)
    out = [args.base.read_text().rstrip("\n"), "",
           f"# ---------------------------------------------------------------- drawn by scripts/random_catalog.py "
           f"--pairs {args.pairs} --seed {args.seed}"]
    for i in range(args.pairs):
        a = draw(rng, f"drawn{i:02d}a", f"drawn{i:02d}")
        out += ["", toml(a), "", toml(sibling(rng, a, f"drawn{i:02d}b"))]
    sys.stdout.write("\n".join(out) + "\n")


if __name__ == "__main__":
    main()
