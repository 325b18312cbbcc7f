"""The printed calibration chessboard: its pattern, shared by the calibration
(`softarm_control.vision.board_calibration`) and the emulated scene that renders it
(`softarm_sim.calibration_board`).

Board frame (OpenCV's object frame): origin at inner corner 0, x along the `cols` corners,
y along the `rows` corners, z into the board (the printed face looks along -z). The square
diagonally beyond corner 0 is black and the one beyond the last corner white, which fixes
the board's orientation in an image (so one corner count must be odd and the other even).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Board:
    cols: int = 9            # inner corners along x
    rows: int = 6            # inner corners along y
    square_m: float = 0.06   # side of a square

    def validate(self) -> None:
        if self.cols < 3 or self.rows < 3 or (self.cols + self.rows) % 2 == 0:
            raise ValueError(f'board {self.cols}x{self.rows}: need at least 3x3 inner corners, '
                             'one count odd and one even (else the board has no unique '
                             'orientation: both outer corner squares would be black)')
        if not self.square_m > 0:
            raise ValueError(f'board square {self.square_m} m must be > 0')

    @property
    def size_m(self) -> tuple[float, float]:
        """(width, height) of the squared area, m."""
        return (self.cols + 1) * self.square_m, (self.rows + 1) * self.square_m

    @property
    def centre(self) -> np.ndarray:
        """(3,) the board's centre in its frame."""
        return np.array([(self.cols - 1) * self.square_m / 2, (self.rows - 1) * self.square_m / 2, 0.0])

    def object_points(self) -> np.ndarray:
        """(cols * rows, 3) inner corners in the board frame, m, in OpenCV's order (row by row)."""
        j, i = np.mgrid[0:self.rows, 0:self.cols]
        return np.column_stack([i.ravel(), j.ravel(), np.zeros(i.size)]) * self.square_m
