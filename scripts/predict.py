"""Grasps from your own RGBD images with a trained GraspNet checkpoint.

    python scripts/predict.py --checkpoint runs/quick/train/joint/checkpoint.pt --rgb colour.png --depth depth.png
    python scripts/predict.py --checkpoint ckpt.pt --rgb c.png --depth d.png --depth-scale 0.001 \\
        --intrinsics 615.0 615.0 320.0 240.0 --top-k 4 --out grasps.png

The depth image is 16-bit (``--depth-scale`` metres per unit, 0.001 for millimetres) or floating point, aligned
to the colour image (same size); 0 means no depth. ``--intrinsics fx fy cx cy`` are the colour image's, in pixels
(none: the env's ideal camera, 45 degrees vertically). Prints the top-k grasps: pixel, angle, jaw opening,
confidence and the grasp pose in the camera frame (OpenCV axes, metres); ``--out`` writes a picture with them
drawn. Images it cannot use are refused with an ``error:`` line and exit status 2.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from grasp_env.cli import run_script


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument(
        "--checkpoint", type=Path, required=True, help="a GraspNet checkpoint (learners.training.train)"
    )
    parser.add_argument("--rgb", type=Path, required=True, help="the colour image (PNG, JPEG)")
    parser.add_argument("--depth", type=Path, required=True, help="the depth image, aligned to the colour image")
    parser.add_argument("--depth-scale", type=float, default=0.001, help="metres per depth unit (default 0.001: mm)")
    parser.add_argument(
        "--intrinsics", type=float, nargs=4, metavar=("FX", "FY", "CX", "CY"), help="the image's camera, in pixels"
    )
    parser.add_argument("--top-k", type=int, default=4, help="grasps to print (default 4)")
    parser.add_argument("--symmetries", action="store_true", help="test-time symmetries (square network inputs)")
    parser.add_argument("--out", type=Path, help="write the colour image with the grasps drawn (PNG)")
    args = parser.parse_args()

    import cv2

    from learners.evaluation.predict import ImageError, draw_grasps, load_rgbd, predict_grasps
    from learners.model.checkpoint import load_model

    if args.out is not None and not args.out.parent.is_dir():
        raise ImageError(f"--out {args.out}: the folder {args.out.parent} does not exist")
    rgb, depth = load_rgbd(args.rgb, args.depth, args.depth_scale)
    model = load_model(args.checkpoint)
    intrinsics = (*args.intrinsics,) if args.intrinsics is not None else None
    grasps = predict_grasps(model, rgb, depth, intrinsics, args.top_k, args.symmetries)
    print(f"{len(grasps)} grasps on {args.rgb} ({rgb.shape[1]} x {rgb.shape[0]}), best first:")
    for rank, g in enumerate(grasps, start=1):
        x, y, z = g.pose[:3, 3]
        print(
            f"{rank}. pixel ({g.u:.1f}, {g.v:.1f})  angle {math.degrees(g.theta):+.1f} deg  opening {g.opening:.3f} m  "
            f"confidence {g.confidence:.3f}  position ({x:+.4f}, {y:+.4f}, {z:.4f}) m  "
            f"closing axis ({g.pose[0, 0]:+.3f}, {g.pose[1, 0]:+.3f}, {g.pose[2, 0]:+.3f})"
        )
    if args.out is not None:
        fx = intrinsics[0] if intrinsics is not None else None
        picture = draw_grasps(rgb, grasps, fx)
        if not cv2.imwrite(str(args.out), cv2.cvtColor(picture, cv2.COLOR_RGB2BGR)):
            raise ImageError(f"--out {args.out}: could not write the picture (use a .png name)")
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    run_script(main)
