"""The interactive preview window (``usdfight preview --show``): play, pause and scrub.

Space plays and pauses, the slider scrubs, ``c`` toggles between the shot's camera (the
automatic one or ``--camera``) and a free camera you orbit with the mouse. It needs a display;
:func:`require_display` says so in one line where there is none (a farm node renders frames
off-screen instead).
"""

from __future__ import annotations

import os
import sys

from usdfight.errors import BadUsage
from usdfight.records import SolvedShot


def has_display() -> bool:
    """True where a window can open: Windows and macOS, or an X11/Wayland display on Linux."""
    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def require_display() -> None:
    """Raise :class:`BadUsage` (one line) when no window can open."""
    if not has_display():
        raise BadUsage("--show needs a display (neither DISPLAY nor WAYLAND_DISPLAY is set); "
                       "run it on a workstation, or drop --show to render frames off-screen")


def show(shot: SolvedShot, size: tuple[int, int] = (1280, 720), loop: bool = True) -> int:
    """Open the interactive window on ``shot``; returns the number of frames played.

    With ``loop`` playback wraps around until the window is closed; without it the window
    closes itself after playing the shot once (a quick look, or a smoke test on a virtual
    display).
    """
    require_display()
    from usdfight.preview.render import FrameRenderer

    renderer = FrameRenderer(shot, size, off_screen=False)
    plotter = renderer.plotter
    last = shot.frame_count - 1
    state = {"frame": 0, "playing": True, "follow": True, "played": 0}

    def go_to(value: float) -> None:
        state["frame"] = round(min(max(value, 0), last))
        renderer.pose(state["frame"], move_camera=state["follow"])
        plotter.render()

    slider = plotter.add_slider_widget(go_to, rng=(0, last), value=0, fmt="%.0f",
                                       title="frame   [space] play/pause   [c] camera",
                                       pointa=(0.3, 0.08), pointb=(0.95, 0.08),
                                       interaction_event="always")

    def toggle_play() -> None:
        state["playing"] = not state["playing"]

    def toggle_camera() -> None:
        state["follow"] = not state["follow"]
        go_to(state["frame"])

    def tick(_step: int) -> None:
        if not state["playing"]:
            return
        if not loop and state["frame"] == last:
            plotter.close()
            return
        frame = (state["frame"] + 1) % (last + 1)
        slider.GetRepresentation().SetValue(frame)
        go_to(frame)
        state["played"] += 1

    plotter.add_key_event("space", toggle_play)
    plotter.add_key_event("c", toggle_camera)
    plotter.add_timer_event(max_steps=2**31 - 1, duration=max(1, int(1000 / shot.fps)),
                            callback=tick)
    go_to(0)
    try:
        plotter.show(title=f"usdfight preview: {shot.name}")
    finally:
        renderer.close()
    return state["played"] + 1
