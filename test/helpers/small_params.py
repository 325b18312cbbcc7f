"""Small sizes of the graph for the 2-core test machine, as a parameter file's text.

Smaller frames (rendering and shipping them is the cost of the camera loop) and a bound on
the practice movements per target; `extra` adds node sections of the caller's own.
"""

from __future__ import annotations


def small_params(max_iterations: int, extra: str = '') -> str:
    return f"""
softarm_sim:
  ros__parameters:
    model:
      camera_width: 320
      camera_height: 240
cerebellar_corrector:
  ros__parameters:
    max_iterations: {max_iterations}
""" + extra
