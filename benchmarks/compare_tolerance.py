"""Compare two runs of the tolerance benchmark row by row: every field but the time.

    python benchmarks/compare_tolerance.py BEFORE.json AFTER.json [--rtol 0]

A pure restructuring of the code must leave every error, estimate, cell count, step
count and attempt count of ``benchmarks/tolerance.py`` as it was; this prints each
field that differs (relative difference above ``--rtol``) and exits 1 if any does.
"""

import argparse
import json
import math
import sys

#: what may differ between two runs of the same code: the time
VOLATILE = {"wall"}


def differences(before, after, rtol=0.0):
    key = lambda r: (r["case"], r["tol"])  # noqa: E731
    a = {key(r): r for r in before}
    b = {key(r): r for r in after}
    out = []
    for k in sorted(set(a) | set(b)):
        if k not in a or k not in b:
            out.append((k, "row", a.get(k) is not None, b.get(k) is not None))
            continue
        for f in sorted(set(a[k]) | set(b[k])):
            if f in VOLATILE:
                continue
            x, y = a[k].get(f), b[k].get(f)
            if isinstance(x, float) and isinstance(y, float):
                if math.isnan(x) and math.isnan(y):
                    continue
                if x == y or abs(x - y) <= rtol * max(abs(x), abs(y)):
                    continue
            elif x == y:
                continue
            out.append((k, f, x, y))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("before")
    ap.add_argument("after")
    ap.add_argument("--rtol", type=float, default=0.0)
    args = ap.parse_args()
    with open(args.before) as f:
        before = json.load(f)
    with open(args.after) as f:
        after = json.load(f)
    diff = differences(before, after, args.rtol)
    fields = sorted({f for r in before for f in r} - VOLATILE)
    print(f"{len(before)} and {len(after)} rows; fields compared: {', '.join(fields)}")
    for k, f, x, y in diff:
        print(f"  {k[0]} tol {k[1]:g}: {f} {x!r} -> {y!r}")
    print(f"{len(diff)} differences" + (f" (rtol {args.rtol:g})" if args.rtol else ""))
    sys.exit(1 if diff else 0)


if __name__ == "__main__":
    main()
