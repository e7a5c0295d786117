"""Self-contained meshcat replays of an encounter (one HTML file that opens offline).

Flow (docs/systems.md): a headless ``Meshcat()`` and a ``MeshcatVisualizer`` record the run
(``StartRecording(set_transforms_while_recording=False)``); afterwards :func:`finish_replay`
draws, for every UAV of the world, the planned trajectory (thin line) and the flown trail (thick
line, key-framed so it appears as the replay passes) in the UAV's colour, and the d_col circle
around UAV A (or the first UAV of the closest pair given) at the closest approach (red when
they collided, green otherwise), publishes the recording and writes
``meshcat.StaticHtml()`` to a temporary file that is then renamed into place. The page inlines
the viewer and embeds the data as ``data:`` URLs: no external script or stylesheet.
"""

from __future__ import annotations

import contextlib
import logging
import math
import re
from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat, MeshcatParams, Rgba

from drake_ca.core.atomic import write_text_atomic
from drake_ca.systems.world import uav_style


@contextlib.contextmanager
def replay_meshcat():
    """A Meshcat that serves on the loopback address only, quietly, closed on exit.

    Replays are static HTML, so nobody needs to connect: the server listens on
    ``localhost`` (never every interface), its "listening" INFO line is not printed, and the
    last reference is dropped on exit, which stops the server thread.
    """
    drake_log = logging.getLogger("drake")
    level = drake_log.level
    drake_log.setLevel(max(level, logging.WARNING))
    try:
        meshcat = Meshcat(MeshcatParams(host="localhost"))
    finally:
        drake_log.setLevel(level)
    try:
        yield meshcat
    finally:
        meshcat.Delete()
        del meshcat


COLORS = {"a": Rgba(0.1, 0.3, 0.9, 1.0), "b": Rgba(0.9, 0.15, 0.1, 1.0)}
EXTERNAL_URL = re.compile(r"<(?:script|link)[^>]+(?:src|href)\s*=\s*[\"']?(?:https?:)?//", re.I)


def _plan_points(trajectory, altitude_m: float, t0: float, t1: float) -> np.ndarray:
    times = np.linspace(t0, t1, 400)
    pts = np.array([trajectory.value(min(max(t, trajectory.start_time()), trajectory.end_time()))
                    [:, 0] for t in times]).T
    if pts.shape[0] == 2:
        pts = np.vstack([pts, np.full(pts.shape[1], altitude_m)])
    return pts


def _color(key: str, index: int) -> Rgba:
    """A's blue and B's red; another UAV's airframe colour (:func:`drake_ca.systems.world.uav_style`)."""
    return COLORS[key] if key in COLORS else Rgba(*uav_style(key, index).body_rgba)


def _first(handles, pair) -> str:
    """The UAV the d_col circle is drawn around: the pair's first, else A, else the first UAV."""
    if pair is not None:
        return pair[0]
    return "a" if "a" in handles.names else handles.names[0]


def draw_overlays(meshcat, handles, result, pair=None) -> None:
    """Planned paths, flown trails and the d_col circle (see the module docstring); ``pair``:
    the closest pair's names (None: A's circle)."""
    recording = handles.visualizer.get_mutable_recording()
    t = result.times_s
    for index, key in enumerate(handles.names):
        plan = result.plans[key]
        meshcat.SetLine(f"/plans/{key}", _plan_points(plan, handles.altitude_m,
                                                     plan.start_time(), plan.end_time()),
                        2.0, _color(key, index))
        pos = result.states[key][:, 0:3].T
        n_keys = min(len(t), 60)
        for j, i in enumerate(np.linspace(1, len(t) - 1, n_keys).astype(int)):
            path = f"/trails/{key}/{j:03d}"
            meshcat.SetLine(path, pos[:, max(0, i - len(t) // n_keys - 1):i + 1], 6.0, _color(key, index))
            for frame, visible in ((0, False), (int(t[i] * 30), True)):
                recording.SetProperty(frame, path, "visible", visible)
    i = int(np.argmin(np.abs(t - result.t_closest_s)))
    centre = result.states[_first(handles, pair)][i, 0:3]
    ang = np.linspace(0.0, 2.0 * math.pi, 73)
    circle = centre[:, None] + result.collision_distance_m * np.vstack(
        [np.cos(ang), np.sin(ang), np.zeros_like(ang)])
    color = Rgba(0.9, 0.0, 0.0, 1.0) if result.collided else Rgba(0.0, 0.7, 0.2, 1.0)
    meshcat.SetLine("/closest_approach/d_col", circle, 4.0, color)


def write_static_html(meshcat, path) -> Path:
    """Write ``meshcat.StaticHtml()`` to ``path`` atomically; refuse external URLs."""
    html = meshcat.StaticHtml()
    if EXTERNAL_URL.search(html):
        raise ValueError("the meshcat page references an external script or stylesheet")
    return write_text_atomic(path, html)


def camera_pose(result, altitude_m: float):
    """Camera looking at the closest approach (the mean of the UAVs then), far enough back to
    frame every maneuver."""
    i = int(np.argmin(np.abs(result.times_s - result.t_closest_s)))
    keys = list(result.states)
    target = result.states[keys[0]][i, 0:3].copy()
    for key in keys[1:]:
        target = target + result.states[key][i, 0:3]
    target = 0.5 * target if len(keys) == 2 else target / len(keys)
    extent = 10.0
    for key in keys:
        plan = result.plans[key]
        pts = _plan_points(plan, altitude_m, plan.start_time(), plan.end_time())
        extent = max(extent, float(np.max(np.linalg.norm(pts - target[:, None], axis=0))))
    return target + np.array([0.0, -0.8, 0.9]) * extent, target


def finish_replay(meshcat, handles, result, path, pair=None) -> Path:
    """Draw the overlays, publish the recording and write the HTML file (``pair``: the closest
    pair's names, :func:`draw_overlays`)."""
    draw_overlays(meshcat, handles, result, pair)
    handles.visualizer.PublishRecording()
    camera, target = camera_pose(result, handles.altitude_m)
    meshcat.SetCameraPose(camera, target)
    return write_static_html(meshcat, path)
