#!/usr/bin/env python3
"""OpenCV's findTransformECC on dynservo's photo test set (issue 13, part 4).

Usage (not in CI; a throwaway venv):
    python3 -m venv /tmp/eccvenv
    /tmp/eccvenv/bin/pip install opencv-python-headless numpy
    cargo run --release -- photos --out /tmp/photos
    /tmp/eccvenv/bin/python benches/ecc_compare.py /tmp/photos/truth.json

For every pair of truth.json it runs ECC (template = frame 0, input =
frame 1, so that frame1(W(x)) = frame0(x) and W is the motion) with
MOTION_AFFINE, and MOTION_HOMOGRAPHY on the homography pairs, converts the
warp to a1..a6 of Eq. 11 (focal units per frame, centred on the principal
point; a homography's first-order part there), and prints the same
accuracy measures as `dynservo photos` with the time per call (median of 5).
"""
import json
import os
import sys
import time

import cv2
import numpy as np

CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-6)
GAUSS = 5  # findTransformECC's default pre-smoothing


def to_params(w, p):
    """ECC warp (OpenCV pixels, centres at integers) -> a1..a6."""
    h = np.eye(3)
    h[: w.shape[0], :] = w
    shift = np.array([[1, 0, 0.5], [0, 1, 0.5], [0, 0, 1.0]])
    h = shift @ h @ np.linalg.inv(shift)  # dynservo pixels (centres at i + 0.5)
    k = np.array([[p["fx"], 0, p["cx"]], [0, p["fy"], p["cy"]], [0, 0, 1.0]])
    hf = np.linalg.inv(k) @ h @ k
    hf /= hf[2, 2]
    t, a, g = hf[:2, 2], hf[:2, :2], hf[2, :2]
    lin = a - np.eye(2) - np.outer(t, g)
    return np.array([t[0], lin[0, 0], lin[0, 1], t[1], lin[1, 0], lin[1, 1]])


def foe(a):
    m = np.array([[a[1], a[2]], [a[4], a[5]]])
    if abs(np.linalg.det(m)) < 1e-15:
        return None
    return np.linalg.solve(m, -np.array([a[0], a[3]]))


def accuracy(est, truth):
    t_rel = max(abs(est[i] - truth[i]) / abs(truth[i]) for i in (0, 3))
    big = max(abs(truth[i]) for i in (1, 2, 4, 5))
    lin = max(abs(est[i] - truth[i]) for i in (1, 2, 4, 5)) / big
    fe, ft = foe(est), foe(truth)
    deg = None
    if fe is not None and ft is not None:
        d = np.degrees(np.arctan2(fe[1], fe[0]) - np.arctan2(ft[1], ft[0])) % 360
        deg = min(d, 360 - d)
    return t_rel, lin, deg


def outside(p, f):
    x0, x1 = -p["cx"] / p["fx"], (p["width"] - p["cx"]) / p["fx"]
    y0, y1 = -p["cy"] / p["fy"], (p["height"] - p["cy"]) / p["fy"]
    return f is not None and not (x0 <= f[0] <= x1 and y0 <= f[1] <= y1)


def main(path):
    root = os.path.dirname(os.path.abspath(path))
    doc = json.load(open(path))
    print("| image | pair | ECC motion | a1,a4 error % | a2,a3,a5,a6 error % of largest "
          "| FOE direction error ° | ms per pair | dynservo robust a1,a4 % | a2..a6 % |")
    print("|---|---|---|---:|---:|---:|---:|---:|---:|")
    worst = {}
    for p in doc["pairs"]:
        f0 = cv2.imread(os.path.join(root, p["frame0"]), cv2.IMREAD_GRAYSCALE).astype(np.float32)
        f1 = cv2.imread(os.path.join(root, p["frame1"]), cv2.IMREAD_GRAYSCALE).astype(np.float32)
        truth = np.array(p["truth"])
        ours = p["robust"]["params"]
        ours_acc = accuracy(np.array(ours), truth) if ours else None
        kinds = [("affine", cv2.MOTION_AFFINE)]
        if p["homography_motion"]:
            kinds.append(("homography", cv2.MOTION_HOMOGRAPHY))
        for name, kind in kinds:
            times, w = [], None
            for _ in range(5):
                w0 = np.eye(3 if kind == cv2.MOTION_HOMOGRAPHY else 2, 3, dtype=np.float32)
                s = time.perf_counter()
                try:
                    _, w = cv2.findTransformECC(f0, f1, w0, kind, CRITERIA, None, GAUSS)
                except cv2.error:
                    w = None
                times.append((time.perf_counter() - s) * 1e3)
            ms = sorted(times)[2]
            size = f'{p["width"]}×{p["height"]}'
            if w is None:
                print(f'| {size} | {p["name"]} | {name} | did not converge | | | {ms:.2f} | | |')
                continue
            t_rel, lin, deg = accuracy(to_params(w, p), truth)
            out = outside(p, foe(truth))
            ours_s = ("%.2f | %.2f" % (ours_acc[0] * 100, ours_acc[1] * 100)
                      if ours_acc else p["robust"]["degeneracy"] + " |")
            print(f'| {size} | {p["name"]} | {name} | {t_rel*100:.2f} | {lin*100:.2f} | '
                  f'{"-" if deg is None or not out else "%.1f" % deg} | {ms:.2f} | {ours_s} |')
            key = (size, "homography pairs" if p["homography_motion"] else "affine pairs", name)
            wk = worst.setdefault(key, [0, 0, 0, []])
            wk[0] = max(wk[0], t_rel)
            wk[1] = max(wk[1], lin)
            if out and deg is not None:
                wk[2] = max(wk[2], deg)
            wk[3].append(ms)
    print()
    print("| image | pairs | ECC motion | worst a1,a4 % | worst a2..a6 % | worst FOE ° (outside) | median ms |")
    print("|---|---|---|---:|---:|---:|---:|")
    for (size, pairs, name), (t, l, d, ms) in sorted(worst.items()):
        print(f"| {size} | {pairs} | {name} | {t*100:.2f} | {l*100:.2f} | {d:.1f} | {np.median(ms):.2f} |")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "/tmp/photos/truth.json")
