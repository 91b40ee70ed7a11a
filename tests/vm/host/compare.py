#!/usr/bin/env python3
"""compare.py TAKE_WEIGHTS.csv TRUTH.csv [--loop N] [--max-rmse 0.05]

Compares a take recorded in the VM from the looping synthetic footage with the synth truth.
The take's `frame` column is the camera's buffer sequence, and the feeder wrote file frame
k % N as its k-th frame, so take frame s shows truth frame (s + offset) % N for one unknown
offset (where the sequence started, frames the daemon missed). The offset with the lowest
RMSE over all blendshapes is taken. Passes (exit 0) when that RMSE < --max-rmse; prints the
offset, the RMSE, per-blendshape RMSE and the worst frames either way. Exit 1 = too far off
(or unusable input)."""
import argparse
import csv
import math
import sys


def read(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows or rows[0][:2] != ["frame", "time_s"]:
        sys.exit(f"compare.py: {path}: not a weights CSV (header {rows[0][:3] if rows else None})")
    # A take's CSV ends with its `timecode` column (hh:mm:ss:ff.mmm): not a weight.
    end = -1 if rows[0][-1] == "timecode" else len(rows[0])
    return rows[0][2:end], [(int(r[0]), [float(x) for x in r[2:end]]) for r in rows[1:] if r]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("take")
    ap.add_argument("truth")
    ap.add_argument("--loop", type=int, default=0, help="loop length (default: truth rows)")
    ap.add_argument("--max-rmse", type=float, default=0.05)
    a = ap.parse_args()

    names, take = read(a.take)
    tnames, truth = read(a.truth)
    # A take's weights.csv carries the eyes' channels and angles after the blendshapes; the
    # synth's truth_weights.csv has the blendshapes only: those are compared here.
    eye_cols = [i for i, x in enumerate(names)
                if x not in tnames and (x.startswith("eye") or x.endswith(("EyeYaw", "EyePitch")))]
    if eye_cols:
        print(f"compare: {len(eye_cols)} eye columns of the take not compared (not in the truth)")
        keep = [i for i in range(len(names)) if i not in eye_cols]
        names = [names[i] for i in keep]
        take = [(fr, [vals[i] for i in keep]) for fr, vals in take]
    n = a.loop or len(truth)
    if len(truth) < n:
        sys.exit(f"compare.py: truth has {len(truth)} rows, loop is {n}")
    missing = [x for x in names if x not in tnames]
    if missing:
        sys.exit(f"compare.py: blendshapes not in the truth: {missing}")
    col = [tnames.index(x) for x in names]
    tv = {fr: vals for fr, vals in truth}
    tv = [[tv[k][c] for c in col] for k in range(n)]
    if len(take) < n // 2:
        sys.exit(f"compare.py: take has only {len(take)} rows")

    def sq_errors(off):
        return [sum((w[i] - tv[(s + off) % n][i]) ** 2 for i in range(len(names))) for s, w in take]

    best = min(range(n), key=lambda off: sum(sq_errors(off)))
    errs = sq_errors(best)
    m = len(names)
    rmse = math.sqrt(sum(errs) / (len(take) * m))
    # The median over all offsets, to show that the alignment means something.
    all_rmse = sorted(math.sqrt(sum(sq_errors(o)) / (len(take) * m)) for o in range(n))
    median = all_rmse[n // 2]
    print(f"compare: {len(take)} take frames (sequence {take[0][0]}..{take[-1][0]}), loop {n}, "
          f"{m} blendshapes")
    print(f"compare: best offset {best}: weight RMSE {rmse:.4f} (median over all offsets {median:.4f})")
    per = []
    for i, name in enumerate(names):
        e = math.sqrt(sum((w[i] - tv[(s + best) % n][i]) ** 2 for s, w in take) / len(take))
        per.append((e, name))
    per.sort(reverse=True)
    print("compare: worst blendshapes: " + ", ".join(f"{nm} {e:.4f}" for e, nm in per[:5]))
    worst = sorted(zip(errs, (s for s, _ in take)), reverse=True)[:5]
    print("compare: worst frames (sequence: rms over blendshapes): " +
          ", ".join(f"{s}: {math.sqrt(e / m):.3f}" for e, s in worst))
    gaps = sum(1 for (a_, _), (b_, _) in zip(take, take[1:]) if b_ != a_ + 1)
    print(f"compare: {gaps} gaps in the sequence (frames the daemon did not solve)")
    if rmse < a.max_rmse:
        print(f"compare: PASS (RMSE {rmse:.4f} < {a.max_rmse})")
        return 0
    print(f"compare: FAIL (RMSE {rmse:.4f} >= {a.max_rmse})")
    return 1


if __name__ == "__main__":
    sys.exit(main())
