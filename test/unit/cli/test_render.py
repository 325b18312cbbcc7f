"""`softarm render` writes one readable PNG per arm and camera."""

import cv2

from softarm_control.cli.main import main


def test_render_writes_a_png_per_camera(tmp_path, capsys):
    assert main(['render', '--out', str(tmp_path), '--arms', 'planar', 'limb3d']) == 0
    printed = capsys.readouterr().out.split()
    expected = [tmp_path / n for n in ('planar_overhead.png', 'limb3d_left.png', 'limb3d_right.png')]
    assert printed == [str(p) for p in expected]
    for path in expected:
        img = cv2.imread(str(path))
        assert img is not None and img.shape == (480, 640, 3)
    assert not list(tmp_path.glob('.*tmp*'))
