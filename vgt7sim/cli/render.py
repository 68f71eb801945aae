"""``vgt7sim render``: an offscreen video (or still) of a recorded run."""

from __future__ import annotations

import argparse

from vgt7sim.errors import status


def run(args: argparse.Namespace) -> int:
    from vgt7sim.output.render import RenderSettings, parse_size, render_run

    width, height = parse_size(args.size)
    settings = RenderSettings(camera=args.camera, fps=args.fps, width=width, height=height, speed=args.speed,
                              magnify=args.magnify)
    path = render_run(args.run_dir, out=args.out, still=args.still, settings=settings, progress=status)
    print(f"wrote {path}")
    return 0


def register(sub) -> None:
    p = sub.add_parser("render", help="render a recorded run to MP4 (or a PNG still), headless")
    p.add_argument("run_dir", help="a run directory written by `vgt7sim run`")
    p.add_argument("--camera", default="front", help="camera preset: front, side, top, follow (default front)")
    p.add_argument("--fps", type=float, default=30.0, help="frames per second of the video (default 30)")
    p.add_argument("--size", default="640x480", help="WIDTHxHEIGHT (default 640x480)")
    p.add_argument("--speed", type=float, default=1.0, help="playback speed (default 1: real time)")
    p.add_argument("--magnify", type=float, default=1.0, help="draw the trace with the error magnified")
    p.add_argument("--out", default=None,
                   help="output file: .mp4 for a video, .png for a still (default: RUN_DIR/video_CAMERA.mp4, "
                        "RUN_DIR/still_CAMERA_Ts.png)")
    p.add_argument("--still", type=float, default=None, metavar="T", help="write a PNG at time T [s] instead")
    p.set_defaults(func=run)
