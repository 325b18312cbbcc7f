"""A Foxglove layout for the live view: import it in Foxglove (Layouts -> Import from file)
and the channels of `FoxgloveView` are laid out: one Image panel per camera with the
detections and the map's lattice, a 3D panel with the arm (fixed frame `world`), and a Plot
of the reach error."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import foxglove.layouts as fl

from softarm_core import atomic_write


def layout_json(cameras: Sequence[str]) -> str:
    """The layout (JSON text) for a graph with `cameras`."""
    images = [fl.SplitItem(content=fl.ImagePanel(title=f'camera {cam}', config=fl.ImageConfig(
        image_mode=fl.ImageModeConfig(
            image_topic=f'/camera/{cam}/image',
            annotations={f'/camera/{cam}/{kind}': fl.ImageAnnotationSettings(visible=True)
                         for kind in ('detections', 'lattice')}))))
        for cam in cameras]
    scene = fl.ThreeDeePanel(title='arm (URDF)', config=fl.ThreeDeeConfig(
        follow_tf='world',
        topics={topic: fl.BaseRendererSceneUpdateTopicSettings(visible=True)
                for topic in ('/robot', '/ground_truth')}))
    plot = fl.PlotPanel(title='reach error', config=fl.PlotConfig(paths=[
        fl.PlotSeries(value='/reach.error_mm', label='|hand - target|, mm')]))
    top = fl.SplitContainer(direction='row', items=images + [fl.SplitItem(content=scene)])
    return fl.Layout(content=fl.SplitContainer(direction='column', items=[
        fl.SplitItem(proportion=2, content=top), fl.SplitItem(proportion=1, content=plot)])).to_json()


def write_layout(cameras: Sequence[str], path: str | Path) -> Path:
    return atomic_write.write_text(path, layout_json(cameras) + '\n')
