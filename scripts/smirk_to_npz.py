"""Runs SMIRK's published encoder over a video and saves its per-frame outputs in the
`smirk` tracker format of `ethead import --from smirk` (docs/real-data.md):

  pose_params (N, 3), cam (N, 3), shape_params (N, 300), expression_params (N, 50),
  jaw_params (N, 3), eyelid_params (N, 2), all float32; fps (scalar, the video's);
  valid (N,) bool: false where MediaPipe found no face (those rows are zeros).

It follows SMIRK's demo_video.py (georgeretsi/smirk): MediaPipe landmarks, the same
similarity crop (scale 1.4, 224 x 224), RGB in [0, 1], SmirkEncoder on the checkpoint's
`smirk_encoder.*` weights. Run it from a checkout of that repository with its requirements
and its trained_models/SMIRK_em1.pt (not shipped here; this repository's tests do not run
it, since the weights and the data are licensed and not on these machines):

  cd smirk && python /path/to/ethead/scripts/smirk_to_npz.py --video Actor_01/01-01-...mp4 \
      --output smirk/Actor_01/01-01-...npz [--checkpoint trained_models/SMIRK_em1.pt]
"""
import argparse
import os

import cv2
import numpy as np
import torch
from skimage.transform import estimate_transform, warp

from src.smirk_encoder import SmirkEncoder
from utils.mediapipe_utils import run_mediapipe

KEYS = {"pose_params": 3, "cam": 3, "shape_params": 300, "expression_params": 50,
        "jaw_params": 3, "eyelid_params": 2}


def crop_transform(landmarks, scale=1.4, size=224):
    """demo_video.py's crop_face: a square around the landmarks, `scale` times their extent."""
    left, right = landmarks[:, 0].min(), landmarks[:, 0].max()
    top, bottom = landmarks[:, 1].min(), landmarks[:, 1].max()
    half = int((right - left + bottom - top) / 2 * scale) / 2
    cx, cy = right - (right - left) / 2.0, bottom - (bottom - top) / 2.0
    src = np.array([[cx - half, cy - half], [cx - half, cy + half], [cx + half, cy - half]])
    dst = np.array([[0, 0], [0, size - 1], [size - 1, 0]])
    return estimate_transform("similarity", src, dst)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--video", required=True)
    ap.add_argument("--output", required=True, help="the .npz to write")
    ap.add_argument("--checkpoint", default="trained_models/SMIRK_em1.pt")
    ap.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    args = ap.parse_args()

    encoder = SmirkEncoder().to(args.device)
    state = torch.load(args.checkpoint, map_location=args.device)
    encoder.load_state_dict({k.replace("smirk_encoder.", ""): v for k, v in state.items()
                             if "smirk_encoder" in k})
    encoder.eval()

    cap = cv2.VideoCapture(args.video)
    if not cap.isOpened():
        raise SystemExit(f"cannot open video '{args.video}'")
    fps = cap.get(cv2.CAP_PROP_FPS)
    rows = {k: [] for k in KEYS}
    valid = []
    with torch.no_grad():
        while True:
            ok, frame = cap.read()
            if not ok:
                break
            kpt = run_mediapipe(frame)
            if kpt is None:  # no face: a lost frame
                valid.append(False)
                for k, n in KEYS.items():
                    rows[k].append(np.zeros(n, np.float32))
                continue
            tform = crop_transform(kpt[..., :2])
            crop = warp(frame, tform.inverse, output_shape=(224, 224),
                        preserve_range=True).astype(np.uint8)
            crop = cv2.cvtColor(crop, cv2.COLOR_BGR2RGB)
            img = torch.tensor(crop).permute(2, 0, 1).unsqueeze(0).float().to(args.device) / 255.0
            out = encoder(img)
            valid.append(True)
            for k in KEYS:
                rows[k].append(out[k][0].float().cpu().numpy())
    cap.release()
    if not valid:
        raise SystemExit(f"no frames in '{args.video}'")
    arrays = {k: np.stack(v).astype(np.float32) for k, v in rows.items()}
    os.makedirs(os.path.dirname(os.path.abspath(args.output)), exist_ok=True)
    tmp = args.output + ".tmp.npz"
    np.savez(tmp, **arrays, fps=np.float64(fps), valid=np.array(valid, bool))
    os.replace(tmp, args.output)
    print(f"{args.output}: {len(valid)} frames at {fps:g} fps, {len(valid) - sum(valid)} lost")


if __name__ == "__main__":
    main()
