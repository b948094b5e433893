"""Make the reference foreground masks of Pose2Sim's demo footage.

Writes ``benchmarks/data/pose2sim_demo_masks/camNN/FFFFFF.png``: 0/255
single-channel PNGs at each camera's full frame size, foreground = the
subject only (the bystander of cam01/cam02 is background), for twelve frames
of each of the four videos of ``/work/shared/data/real/pose2sim-demo``.

How a mask is made (all at full resolution):

1. Seed: MediaPipe Pose 0.10.14 (``static_image_mode=True``,
   ``model_complexity=1`` -- the only landmark model inside the wheel, the
   "heavy" one would have to be downloaded -- ``enable_segmentation=True``)
   on the whole frame gives a foreground probability ``p``.
2. Trimap for ``cv2.grabCut``: definite foreground = ``p > 0.9`` eroded by
   an ellipse of ``erode_px``; probable foreground = ``p > 0.5``; probable
   background = a ring of ``ring_px`` around it; definite background = the
   rest, plus each camera's ``bg_polygons`` (the bystander, ...) and the
   per-frame ``bg_strokes``; per-frame ``fg_strokes`` are definite
   foreground.  GrabCut (``GC_INIT_WITH_MASK``, ``iterations``, OpenCV RNG
   seeded with 0 before each call, one thread) runs on the bounding box of
   the non-definite-background pixels plus a margin.
3. Clean-up: keep only the connected components that hold definite
   foreground; fill holes smaller than ``fill_holes_px``.
4. Corrections, recorded per frame in the corrections file and applied last:
   ``add`` polygons are set to foreground, then ``remove`` polygons to
   background (both after the clean-up, so they are exact).

The corrections file (``tools/reference_mask_corrections.json``) holds the
parameters, the per-camera and per-frame polygons and strokes, and the rules
used for ambiguous pixels; every correction was found by looking at overlays
(``--review DIR``) of the mask outline on the full-resolution frame.

Setup (a scratch virtualenv outside the repository; it runs offline)::

    python3 -m venv /tmp/refmask-venv
    /tmp/refmask-venv/bin/pip install mediapipe==0.10.14 opencv-contrib-python

Tested with mediapipe 0.10.14, opencv-contrib-python 5.1.0.95 (the one
``cv2`` mediapipe then imports), numpy 2.4.6, Python 3.11.7.

Usage (from the repository root)::

    /tmp/refmask-venv/bin/python tools/make_reference_masks.py            # masks
    /tmp/refmask-venv/bin/python tools/make_reference_masks.py --review /tmp/refmask/review
    /tmp/refmask-venv/bin/python tools/make_reference_masks.py --evaluate  # IoU table

``--cache DIR`` (default ``/tmp/refmask/cache``) keeps the decoded frames'
MediaPipe output so that re-runs after editing corrections are quick;
``--only cam01/000045`` restricts a run to some frames.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parents[1]
VIDEOS = Path("/work/shared/data/real/pose2sim-demo/videos")
OUT = REPO / "benchmarks" / "data" / "pose2sim_demo_masks"
CORRECTIONS = REPO / "tools" / "reference_mask_corrections.json"
CAMERAS = ["cam01", "cam02", "cam03", "cam04"]

# MediaPipe Pose landmark indices used for review crops.
LM_CROPS = {
    "head": [0],
    "l_hand": [15, 17, 19, 21],
    "r_hand": [16, 18, 20, 22],
    "l_foot": [27, 29, 31],
    "r_foot": [28, 30, 32],
    "crotch": [23, 24, 25, 26],
}


# --------------------------------------------------------------------------- io
def read_frames(cam: str, frames: list[int]) -> dict[int, np.ndarray]:
    cap = cv2.VideoCapture(str(VIDEOS / f"{cam}.mp4"))
    want, out, i = set(frames), {}, 0
    while len(out) < len(want):
        ok, img = cap.read()
        if not ok:
            break
        if i in want:
            out[i] = img
        i += 1
    cap.release()
    missing = want - set(out)
    if missing:
        raise RuntimeError(f"{cam}: frames {sorted(missing)} not decoded")
    return out


def all_frames(cam: str) -> np.ndarray:
    cap = cv2.VideoCapture(str(VIDEOS / f"{cam}.mp4"))
    imgs = []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        imgs.append(img)
    cap.release()
    return np.stack(imgs)


def mediapipe_seed(img: np.ndarray, cache: Path, key: str):
    """Return (probability map float32 HxW, landmarks Nx3 pixel x, y, vis)."""
    pf, lf = cache / f"{key}_p.npy", cache / f"{key}_lm.npy"
    if pf.exists() and lf.exists():
        return np.load(pf).astype(np.float32), np.load(lf)
    import mediapipe as mp

    global _POSE
    if "_POSE" not in globals():
        _POSE = mp.solutions.pose.Pose(
            static_image_mode=True, model_complexity=1, enable_segmentation=True,
            min_detection_confidence=0.5)
    res = _POSE.process(cv2.cvtColor(img, cv2.COLOR_BGR2RGB))
    h, w = img.shape[:2]
    if res.segmentation_mask is None:
        raise RuntimeError(f"{key}: MediaPipe found no person")
    p = res.segmentation_mask.astype(np.float32)
    lm = np.array([[l.x * w, l.y * h, l.visibility] for l in res.pose_landmarks.landmark])
    cache.mkdir(parents=True, exist_ok=True)
    np.save(pf, p.astype(np.float16))
    np.save(lf, lm)
    return p, lm


# -------------------------------------------------------------------- drawing
def _poly(shape, polys, value=1):
    m = np.zeros(shape, np.uint8)
    for poly in polys:
        cv2.fillPoly(m, [np.asarray(poly, np.int32).reshape(-1, 1, 2)], value)
    return m.astype(bool)


def _strokes(shape, strokes):
    m = np.zeros(shape, np.uint8)
    for s in strokes:
        pts = np.asarray(s["pts"], np.int32).reshape(-1, 1, 2)
        w = int(s.get("width", 7))
        if len(pts) == 1:
            cv2.circle(m, tuple(int(v) for v in pts[0, 0]), max(1, w // 2), 1, -1)
        else:
            cv2.polylines(m, [pts], False, 1, w)
    return m.astype(bool)


def _disk(r):
    r = int(r)
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))


# ---------------------------------------------------------------------- masks
def make_mask(img, p, cfg, cam_cfg, fr_cfg):
    h, w = img.shape[:2]
    prm = dict(cfg["params"])
    prm.update(cam_cfg.get("params", {}))
    prm.update(fr_cfg.get("params", {}))
    shape = (h, w)

    prob = p > prm["prob_thresh"]
    core = cv2.erode((p > prm["core_thresh"]).astype(np.uint8), _disk(prm["erode_px"])) > 0
    ring = cv2.dilate(prob.astype(np.uint8), _disk(prm["ring_px"])) > 0

    gc = np.full(shape, cv2.GC_BGD, np.uint8)
    gc[ring] = cv2.GC_PR_BGD
    gc[prob] = cv2.GC_PR_FGD
    gc[core] = cv2.GC_FGD
    for key, val in (("pr_fg_polygons", cv2.GC_PR_FGD), ("pr_bg_polygons", cv2.GC_PR_BGD)):
        polys = cam_cfg.get(key, []) + fr_cfg.get(key, [])
        if polys:
            gc[_poly(shape, polys)] = val
    bg = _poly(shape, cam_cfg.get("bg_polygons", []) + fr_cfg.get("bg_polygons", []))
    bg |= _strokes(shape, fr_cfg.get("bg_strokes", []))
    gc[bg] = cv2.GC_BGD
    fg = _strokes(shape, fr_cfg.get("fg_strokes", [])) | _poly(shape, fr_cfg.get("fg_polygons", []))
    gc[fg] = cv2.GC_FGD

    ys, xs = np.nonzero(gc != cv2.GC_BGD)
    mgn = prm["crop_margin_px"]
    y0, y1 = max(0, ys.min() - mgn), min(h, ys.max() + mgn + 1)
    x0, x1 = max(0, xs.min() - mgn), min(w, xs.max() + mgn + 1)
    sub = np.ascontiguousarray(gc[y0:y1, x0:x1])
    bgd, fgd = np.zeros((1, 65), np.float64), np.zeros((1, 65), np.float64)
    cv2.setRNGSeed(0)
    cv2.grabCut(np.ascontiguousarray(img[y0:y1, x0:x1]), sub, None, bgd, fgd,
                int(prm["iterations"]), cv2.GC_INIT_WITH_MASK)
    gc[y0:y1, x0:x1] = sub
    mask = (gc == cv2.GC_FGD) | (gc == cv2.GC_PR_FGD)

    # keep the components that hold definite foreground
    n, lab = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)
    keep = np.unique(lab[(core | fg) & mask])
    keep = keep[keep > 0]
    mask = np.isin(lab, keep)
    # fill small holes (background components not touching the border)
    if prm["fill_holes_px"] > 0:
        inv = (~mask).astype(np.uint8)
        n, lab, stats, _ = cv2.connectedComponentsWithStats(inv, connectivity=4)
        for i in range(1, n):
            x, y, ww, hh, area = stats[i]
            if area < prm["fill_holes_px"] and x > 0 and y > 0 and x + ww < w and y + hh < h:
                mask[lab == i] = True

    # explicit corrections, applied last
    if fr_cfg.get("add"):
        mask |= _poly(shape, fr_cfg["add"])
    rm = cam_cfg.get("remove_all_frames", []) + fr_cfg.get("remove", [])
    if rm:
        mask &= ~_poly(shape, rm)
    return mask


def load_cfg(path: Path):
    with open(path) as fh:
        return json.load(fh)


def run_masks(args, cfg):
    frames = cfg["frames"]
    for cam in CAMERAS:
        todo = [f for f in frames if _wanted(args, cam, f)]
        if not todo:
            continue
        imgs = read_frames(cam, todo)
        cam_cfg = cfg["cameras"].get(cam, {})
        (OUT / cam).mkdir(parents=True, exist_ok=True)
        for f in todo:
            key = f"{cam}/{f:06d}"
            p, _ = mediapipe_seed(imgs[f], Path(args.cache), f"{cam}_{f:06d}")
            mask = make_mask(imgs[f], p, cfg, cam_cfg, cfg["corrections"].get(key, {}))
            cv2.imwrite(str(OUT / cam / f"{f:06d}.png"), mask.astype(np.uint8) * 255,
                        [cv2.IMWRITE_PNG_COMPRESSION, 9, cv2.IMWRITE_PNG_BILEVEL, 1])
            print(f"{key}: {int(mask.sum())} px", flush=True)


def _wanted(args, cam, f):
    if not args.only:
        return True
    return any(o in (cam, f"{cam}/{f:06d}") for o in args.only)


# --------------------------------------------------------------------- review
def _grid(img, x0, y0, step, scale=1.0):
    """Draw a labelled grid of full-resolution coordinates on a crop."""
    h, w = img.shape[:2]
    gx = (int(np.ceil(x0 / step)) * step)
    while (gx - x0) * scale < w:
        u = int(round((gx - x0) * scale))
        cv2.line(img, (u, 0), (u, h - 1), (0, 255, 255), 1)
        cv2.putText(img, str(gx), (u + 2, 12), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 255, 255), 1)
        gx += step
    gy = (int(np.ceil(y0 / step)) * step)
    while (gy - y0) * scale < h:
        v = int(round((gy - y0) * scale))
        cv2.line(img, (0, v), (w - 1, v), (0, 255, 255), 1)
        cv2.putText(img, str(gy), (2, v - 2), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 255, 255), 1)
        gy += step


def _outline(img, mask, color, thick=1):
    cs, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
    cv2.drawContours(img, cs, -1, color, thick)


def run_review(args, cfg):
    out = Path(args.review)
    out.mkdir(parents=True, exist_ok=True)
    half = args.crop // 2
    for cam in CAMERAS:
        todo = [f for f in cfg["frames"] if _wanted(args, cam, f)]
        if not todo:
            continue
        imgs = read_frames(cam, todo)
        for f in todo:
            img = imgs[f]
            h, w = img.shape[:2]
            mask = cv2.imread(str(OUT / cam / f"{f:06d}.png"), 0) > 127
            p, lm = mediapipe_seed(img, Path(args.cache), f"{cam}_{f:06d}")
            # body view
            ys, xs = np.nonzero(mask)
            m = 60
            y0, y1 = max(0, ys.min() - m), min(h, ys.max() + m)
            x0, x1 = max(0, xs.min() - m), min(w, xs.max() + m)
            body = img[y0:y1, x0:x1].copy()
            _outline(body, p[y0:y1, x0:x1] > 0.5, (255, 128, 0), 1)
            mb = mask[y0:y1, x0:x1]
            body[~mb] = (0.45 * body[~mb]).astype(np.uint8)
            _outline(body, mb, (0, 255, 0), 1)
            s = args.body_height / body.shape[0]
            body = cv2.resize(body, None, fx=s, fy=s, interpolation=cv2.INTER_AREA)
            _grid(body, x0, y0, 100, s)
            cv2.imwrite(str(out / f"{cam}_{f:06d}_body.png"), body)
            # full-resolution crops
            tiles = []
            for name, idx in LM_CROPS.items():
                cx, cy = np.mean(lm[idx, 0]), np.mean(lm[idx, 1])
                cx = int(np.clip(cx, half, w - half))
                cy = int(np.clip(cy, half, h - half))
                t = img[cy - half:cy + half, cx - half:cx + half].copy()
                mt = mask[cy - half:cy + half, cx - half:cx + half]
                t = cv2.resize(t, None, fx=args.zoom, fy=args.zoom, interpolation=cv2.INTER_NEAREST)
                mt = cv2.resize(mt.astype(np.uint8), None, fx=args.zoom, fy=args.zoom,
                                interpolation=cv2.INTER_NEAREST)
                t[mt == 0] = (0.45 * t[mt == 0]).astype(np.uint8)
                _outline(t, mt, (0, 255, 0), 1)
                _grid(t, cx - half, cy - half, 50, args.zoom)
                cv2.putText(t, name, (4, t.shape[0] - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 0, 255), 2)
                tiles.append(t)
            sheet = np.vstack([np.hstack(tiles[:3]), np.hstack(tiles[3:])])
            cv2.imwrite(str(out / f"{cam}_{f:06d}_crops.png"), sheet)
            print(out / f"{cam}_{f:06d}", flush=True)


# ------------------------------------------------------------------- evaluate
def iou(a, b):
    u = np.logical_or(a, b).sum()
    return float(np.logical_and(a, b).sum() / u) if u else 1.0


def median_background(stack: np.ndarray) -> np.ndarray:
    med = np.empty(stack.shape[1:], np.uint8)
    for y in range(0, stack.shape[1], 64):  # in row bands, to keep memory low
        med[y:y + 64] = np.median(stack[:, y:y + 64], axis=0).astype(np.uint8)
    return med


def run_evaluate(args, cfg):
    rows = []
    for cam in CAMERAS:
        stack = all_frames(cam)
        med = median_background(stack)
        k_open, k_close = _disk(2), _disk(5)
        r_mp, r_bg, areas = [], [], []
        for f in cfg["frames"]:
            ref = cv2.imread(str(OUT / cam / f"{f:06d}.png"), 0) > 127
            p, _ = mediapipe_seed(stack[f], Path(args.cache), f"{cam}_{f:06d}")
            r_mp.append(iou(p > 0.5, ref))
            d = (np.abs(stack[f].astype(np.int16) - med.astype(np.int16)) > 25).any(axis=2)
            d = cv2.morphologyEx(d.astype(np.uint8), cv2.MORPH_OPEN, k_open)
            d = cv2.morphologyEx(d, cv2.MORPH_CLOSE, k_close) > 0
            r_bg.append(iou(d, ref))
            areas.append(int(ref.sum()))
        rows.append((cam, np.mean(r_mp), min(r_mp), np.mean(r_bg), min(r_bg),
                     int(np.mean(areas)), min(areas), max(areas)))
        del stack
    print("| camera | MediaPipe p>0.5 IoU mean (min) | median-BG IoU mean (min) "
          "| mask area px mean (min–max) |")
    print("|---|---|---|---|")
    for cam, a, am, b, bm, ar, amin, amax in rows:
        print(f"| {cam} | {a:.3f} ({am:.3f}) | {b:.3f} ({bm:.3f}) | {ar} ({amin}–{amax}) |")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--corrections", default=str(CORRECTIONS))
    ap.add_argument("--cache", default="/tmp/refmask/cache")
    ap.add_argument("--only", nargs="*", help="camNN or camNN/FFFFFF")
    ap.add_argument("--review", help="write overlay PNGs of the written masks here")
    ap.add_argument("--crop", type=int, default=200, help="review crop size (px)")
    ap.add_argument("--body-height", type=int, default=900)
    ap.add_argument("--zoom", type=float, default=2.0, help="review crop zoom")
    ap.add_argument("--evaluate", action="store_true")
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)
    cfg = load_cfg(Path(args.corrections))
    if args.review:
        run_review(args, cfg)
    elif args.evaluate:
        run_evaluate(args, cfg)
    else:
        run_masks(args, cfg)


if __name__ == "__main__":
    sys.exit(main())
