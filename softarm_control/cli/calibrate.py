"""`softarm calibrate`: each camera's intrinsics and its pose in the arm's frame, from images
of a printed chessboard; writes the files the camera nodes load (config/hardware.yaml's
`calibration_file` and `extrinsics_file` of each `camera_<name>`).

A real rig, one camera at a time:

    softarm calibrate --camera left --images calib/left/*.png \\
        --reference calib/left_ref0.png board_pose0.yaml --reference ... --out-dir config

`--images`: 5 or more views of the board held at varied distances and tilts, covering the
image. `--reference IMAGE POSE`: the board lying at a pose you measured in the arm's frame
(`world`), POSE a YAML file in the extrinsics format (`softarm_control.vision.calibration`:
`position` of the board's origin, its inner corner 0, and `rotation` or `orientation` of
the board axes: x along the `cols` corners, y along the `rows` corners, z into the board);
place the board two or three times, spread over the workspace. The board (`--board 9x6
--square 0.06`): inner corners cols x rows, one count odd and one even, the square beyond
corner 0 black. Writes `<out-dir>/<camera>_calibration.yaml` (ROS camera_calibration) and
`<camera>_extrinsics.yaml`.

The emulated cameras of `launch/hardware.sh --emulate`, through the same workflow:

    softarm calibrate --emulate [--cameras left right] [--views 20] [--out-dir config/emulated]

renders the views and the reference placements of a board in the arm's MuJoCo scene
(`softarm_sim.calibration_board`), writes them as PNG with their pose files (to
`--image-dir`, or a temporary directory), and calibrates from those files exactly as above;
the model's own camera matrices are never read.
"""

from __future__ import annotations

import argparse
import glob
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np

from softarm_control.vision.board_calibration import (
    BoardCalibrationError,
    calibrate_intrinsics,
    camera_pose,
    extrinsics_to_yaml,
)
from softarm_control.vision.calibration import (
    CalibrationError,
    calibration_to_yaml,
    load_extrinsics,
)
from softarm_core.atomic_write import write_text
from softarm_core.board import Board
from softarm_core.paths import config_dir

# Where the emulated reference boards lie (centre in world, m; the point they face): two
# upright beside the arm, facing the cameras, one flat on the floor in front of the pedestal.
EMULATED_REFERENCES = (((-0.55, 0.3, 0.6), (0.0, 2.5, 1.6)),
                       ((0.55, 0.3, 0.6), (0.0, 2.5, 1.6)),
                       ((0.0, 0.3, 0.005), (0.0, 0.3, 1.0)))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--camera', help='camera name (real rig; topics camera/<name>/...)')
    parser.add_argument('--images', nargs='+', default=[],
                        help='views of the board for the intrinsics (files or glob patterns)')
    parser.add_argument('--reference', nargs=2, action='append', default=[],
                        metavar=('IMAGE', 'POSE'),
                        help='an image of the board at a measured pose in world (repeatable)')
    parser.add_argument('--board', default='9x6', help='inner corners COLSxROWS (default 9x6)')
    parser.add_argument('--square', type=float, default=0.06, help='square side, m (0.06)')
    parser.add_argument('--out-dir', type=Path,
                        help='where the YAML files go (default: config/, or config/emulated)')
    parser.add_argument('--emulate', action='store_true',
                        help="calibrate the emulated cameras from their own renderings")
    parser.add_argument('--arm', default='softarm', help='emulated: the MuJoCo arm (softarm)')
    parser.add_argument('--cameras', nargs='+', default=['left', 'right'],
                        help='emulated: cameras to calibrate')
    parser.add_argument('--views', type=int, default=20, help='emulated: views per camera')
    parser.add_argument('--width', type=int, default=640, help='emulated: image width')
    parser.add_argument('--height', type=int, default=480, help='emulated: image height')
    parser.add_argument('--seed', type=int, default=0, help='emulated: board placements')
    parser.add_argument('--image-dir', type=Path,
                        help='emulated: keep the rendered images and pose files here')


def parse_board(text: str, square: float) -> Board:
    try:
        cols, rows = (int(x) for x in text.lower().split('x'))
    except ValueError:
        raise ValueError(f'--board {text!r}: expected COLSxROWS, e.g. 9x6') from None
    board = Board(cols, rows, square)
    board.validate()
    return board


def _read_image(path: Path) -> np.ndarray:
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise ValueError(f'{path}: not a readable image')
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def _expand(patterns: list[str]) -> list[Path]:
    out: list[Path] = []
    for p in patterns:
        hits = sorted(glob.glob(p)) if any(c in p for c in '*?[') else [p]
        if not hits:
            raise ValueError(f'--images {p!r}: no file matches')
        out.extend(Path(h) for h in hits)
    return out


def calibrate_camera(camera: str, images: list[Path], references: list[tuple[Path, Path]],
                     board: Board, out_dir: Path) -> dict:
    """Calibrate one camera from image files; write its two YAML files; a summary dict."""
    if not references:
        raise ValueError('at least one --reference IMAGE POSE is needed for the camera pose')
    result = calibrate_intrinsics([_read_image(p) for p in images], board, camera)
    views = []
    for image, pose_file in references:
        pose = load_extrinsics(pose_file)
        views.append((_read_image(image), pose.rotation, pose.position))
    ext, ref_rms = camera_pose(views, board, result.calibration, camera)
    out_dir.mkdir(parents=True, exist_ok=True)
    cal_path = write_text(out_dir / f'{camera}_calibration.yaml',
                          calibration_to_yaml(result.calibration))
    ext_path = write_text(out_dir / f'{camera}_extrinsics.yaml', extrinsics_to_yaml(
        ext, f'softarm calibrate: camera {camera}, {len(references)} reference placement(s) '
             f'of a {board.cols}x{board.rows} board, reprojection RMS {ref_rms:.3f} px'))
    k = result.calibration.k
    print(f'calibrate: {camera}: {result.views_used} of {len(images)} views, RMS '
          f'{result.rms_px:.3f} px, fx {k[0, 0]:.2f} fy {k[1, 1]:.2f} cx {k[0, 2]:.2f} '
          f'cy {k[1, 2]:.2f}; pose from {len(references)} placement(s), RMS {ref_rms:.3f} px, '
          f'position {np.round(ext.position, 4).tolist()} m -> {cal_path}, {ext_path}')
    return {'camera': camera, 'rms_px': result.rms_px, 'views_used': result.views_used,
            'reference_rms_px': ref_rms, 'calibration_file': cal_path, 'extrinsics_file': ext_path}


def render_emulated(args: argparse.Namespace, board: Board, image_dir: Path) -> dict[str, tuple]:
    """Render each camera's views and the reference placements to files; per camera
    (view paths, [(reference image, pose file)])."""
    from softarm_control.vision.calibration import Extrinsics
    from softarm_sim.calibration_board import BoardScene
    scene = BoardScene(args.arm, board, args.width, args.height)
    rng = np.random.default_rng(args.seed)
    out: dict[str, tuple] = {}
    try:
        unknown = sorted(set(args.cameras) - set(scene.camera_names))
        if unknown:
            raise ValueError(f'--cameras: arm {args.arm!r} has no camera {unknown} '
                             f'(cameras: {list(scene.camera_names)})')
        for cam in args.cameras:
            d = image_dir / cam
            d.mkdir(parents=True, exist_ok=True)
            views = []
            for i, rgb in enumerate(scene.intrinsic_views(cam, args.views, rng)):
                views.append(d / f'view_{i:02d}.png')
                cv2.imwrite(str(views[-1]), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
            out[cam] = (views, [])
        for i, (centre, towards) in enumerate(EMULATED_REFERENCES):
            rotation, origin = scene.reference_pose(np.array(centre), np.array(towards))
            pose = image_dir / f'board_pose_{i}.yaml'
            write_text(pose, extrinsics_to_yaml(Extrinsics(origin, rotation),
                                                f'board placement {i}: its frame in world'))
            scene.place(rotation, origin)
            for cam in args.cameras:
                ref = image_dir / cam / f'reference_{i}.png'
                cv2.imwrite(str(ref), cv2.cvtColor(scene.render(cam), cv2.COLOR_RGB2BGR))
                out[cam][1].append((ref, pose))
    finally:
        scene.close()
    return out


def run(args: argparse.Namespace) -> int:
    try:
        board = parse_board(args.board, args.square)
        if args.emulate:
            out_dir = args.out_dir or config_dir() / 'emulated'
            with tempfile.TemporaryDirectory() as tmp:
                image_dir = args.image_dir or Path(tmp)
                sets = render_emulated(args, board, image_dir)
                for cam, (views, refs) in sets.items():
                    calibrate_camera(cam, views, refs, board, out_dir)
            return 0
        if not args.camera:
            raise ValueError('--camera NAME is required (or --emulate)')
        calibrate_camera(args.camera, _expand(args.images),
                         [(Path(i), Path(p)) for i, p in args.reference], board,
                         args.out_dir or config_dir())
        return 0
    except (ValueError, CalibrationError, BoardCalibrationError) as exc:
        print(f'calibrate: error: {exc}', file=sys.stderr)
        return 2
