"""Off-screen pyvista rendering of a :class:`~usdfight.records.SolvedShot`, frame by frame.

The scene is built once: one capsule mesh per fighter (coloured by team), a floor with a
one-metre grid, blob contact shadows, optional text labels and pools of event bursts (a warm
sphere where a hit lands, a cold one where a block stops a strike, a green ring where a strike
passes a dodge, grey speed lines trailing the fist of a strike that reached nothing).
Each frame only swaps point and normal arrays, moves actors and sets colours, then reads the
pixels back, so a 640x360 frame costs a few milliseconds of numpy plus one llvmpipe render.

Head-less nodes render through VTK's EGL window: when no ``DISPLAY``/``WAYLAND_DISPLAY`` is set
this module selects ``vtkEGLRenderWindow`` before VTK is imported (the libraries a farm node
needs are listed in the README: Debian ``libegl1 libegl-mesa0 libgl1-mesa-dri``). On llvmpipe
(Mesa's CPU rasteriser) every fragment costs, so: MSAA is off (a factor four), FXAA is optional
(``anti_aliasing=True`` doubles the render time), two lights replace VTK's five-light kit, and
the floor is drawn unlit.
"""

from __future__ import annotations

import logging
import os
import sys
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from usdfight.physics.capsules import capsule_template, pose_capsules
from usdfight.preview.camera import auto_camera, project
from usdfight.preview.capsules import capsule_faces
from usdfight.records import SolvedCamera, SolvedShot

if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY")
                                             or os.environ.get("WAYLAND_DISPLAY")):
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")

import pyvista as pv
from typing_extensions import Self
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkCommonCore import vtkUnsignedCharArray
from vtkmodules.vtkRenderingCore import vtkTextActor

log = logging.getLogger(__name__)

TEAM_PALETTE = (
    (0.86, 0.16, 0.14),  # red
    (0.14, 0.36, 0.92),  # blue
    (0.96, 0.70, 0.08),  # gold
    (0.14, 0.68, 0.28),  # green
    (0.58, 0.22, 0.82),  # purple
    (0.06, 0.74, 0.80),  # cyan
    (0.95, 0.42, 0.06),  # orange
    (0.90, 0.20, 0.62),  # magenta
)
"""Saturated team colours (linear-ish RGB in [0, 1]), given to teams in order of appearance."""

FLASH_SECONDS = 0.25
"""How long a hit flash (and a block, dodge or miss burst) lasts, seconds."""
_FLASH_COLOUR = np.array([1.0, 0.97, 0.85])
_FLASH_MIX = 0.35
"""Largest share of the flash colour mixed into a struck fighter (keeps its team hue)."""


class BurstStyle(NamedTuple):
    """How the burst of one event kind is drawn at the event's point."""

    colour: tuple[float, float, float]
    """Unlit RGB in [0, 1]; pale tints, so none reads as a team colour."""
    shape: str
    """``sphere``, ``ring`` (a flat annulus turned to face the camera) or ``streak`` (speed
    lines in the camera's plane trailing the point against the strike's velocity)."""
    radius_m: tuple[float, float]
    """Radius (a streak's length) at the event frame and how much it grows as the burst
    fades, metres."""


BURST_STYLES = {
    "hit": BurstStyle((1.0, 0.95, 0.6), "sphere", (0.05, 0.12)),
    "block": BurstStyle((0.5, 0.82, 1.0), "sphere", (0.09, 0.06)),
    "dodge": BurstStyle((0.6, 1.0, 0.45), "ring", (0.10, 0.14)),
    "miss": BurstStyle((0.92, 0.93, 0.95), "streak", (0.34, 0.14)),
}
"""The event kinds that burst, and how: a hit lands (warm), a block stops the strike (cold),
a dodge lets it pass (a ring around the point the strike went through), a miss swings
through air (grey-white speed lines behind the fist, unsaturated so they read as no
contact rather than as a team or a hit)."""
_RING_INNER = 0.72
"""Inner radius of the dodge ring as a share of its outer radius."""
_STREAK_LINES = ((0.0, 0.1, 1.0), (0.2, 0.25, 0.8), (-0.2, 0.25, 0.8))
"""The miss streak's speed lines: offset across the strike, where the line starts behind
the point and where it ends, shares of the streak's length (the middle line longest and
nearest the fist)."""
_STREAK_WIDTH = 0.08
"""Half width of a speed line where it starts (it tapers to a point), share of its length."""
_STREAK_TOWARD_CAMERA_M = 0.2
"""How far in front of the point, toward the camera, the streak is drawn, metres: its lines
trail back along the attacker's own arm, which would otherwise hide them."""
_STREAK_SIDEWAYS = 0.2
"""Below this share of the strike velocity in the camera's plane (a strike straight at or
away from the camera, or no velocity) the streak lies along the screen's horizontal."""


class Burst(NamedTuple):
    """One burst shown on one frame."""

    kind: str
    """A key of :data:`BURST_STYLES`."""
    point: np.ndarray
    """``(3,)`` the event's impact point, metres."""
    weight: float
    """1 on the event frame, falling to 0 after :data:`FLASH_SECONDS`."""
    velocity: np.ndarray
    """``(3,)`` the event's effector velocity, metres per second (orients a streak)."""


_LABEL_LIFT_M = 0.45
"""Headroom the automatic camera keeps above each head for the three-line label, metres."""
_KEY_LIGHT_DIRECTION = (0.45, 1.0, 0.6)
"""Where the key light shines from (any length): high, front left of the default view."""
_FLOOR_COLOUR = (0.46, 0.46, 0.44)
"""The floor is drawn unlit (a flat floor under directional lights is one colour anyway)."""
_GRID_COLOUR = (0.38, 0.38, 0.37)
_BACKGROUND_BOTTOM = (0.16, 0.17, 0.20)
_BACKGROUND_TOP = (0.36, 0.40, 0.46)
_SHADOW_SPACING_M = 0.05
"""Texel size of the floor texture that carries the blob shadows, metres."""
_FLOOR_BEYOND_M = 20.0
"""How far the plain floor and its grid reach beyond the shadow texture, metres."""
_SHADOW_MAX_TEXELS = 1024
"""Largest shadow texture side, texels (a wide crowd gets coarser texels)."""
_SHADOW_MARGIN_M = 2.0
"""How far the shadow-carrying floor reaches beyond the fighters' range, metres."""
_SHADOW_DARKNESS = 0.6
"""Share of the light a shadow's centre takes away from the floor."""


TEAM_COLOUR_NAMES = ("red", "blue", "gold", "green", "purple", "cyan", "orange", "magenta")
"""The name of each :data:`TEAM_PALETTE` colour; a team so named (any case) gets it."""
_COLOUR_SYNONYMS = {"yellow": "gold", "violet": "purple", "pink": "magenta", "teal": "cyan"}


def team_colours(teams: list[str]) -> dict[str, tuple[float, float, float]]:
    """Colour of each team: its own when the team is named for a palette colour (``Red``,
    ``blue``, ``yellow``), else the next unused one of :data:`TEAM_PALETTE` in order of first
    appearance (cycling once every colour is taken).

    >>> team_colours(["blue", "red", "wolves"])["blue"] == TEAM_PALETTE[1]
    True
    """
    colours: dict[str, tuple[float, float, float]] = {}
    taken: set[int] = set()
    for team in teams:
        name = _COLOUR_SYNONYMS.get(team.lower(), team.lower())
        if name in TEAM_COLOUR_NAMES:
            index = TEAM_COLOUR_NAMES.index(name)
            colours[team] = TEAM_PALETTE[index]
            taken.add(index)
    free = [i for i in range(len(TEAM_PALETTE)) if i not in taken] or list(range(len(TEAM_PALETTE)))
    others = [team for team in teams if team not in colours]
    for k, team in enumerate(others):
        colours[team] = TEAM_PALETTE[free[k % len(free)]]
    return {team: colours[team] for team in teams}


@dataclass(frozen=True)
class FrameAnnotations:
    """What the overlay and the flashes show per frame, computed from the events up front."""

    actions: list[list[str]]
    """``[fighter][frame]`` label (else name) of the last action the fighter launched ("" before
    any)."""
    damage_taken: np.ndarray
    """``(fighters, F)`` damage received so far."""
    flash: np.ndarray
    """``(fighters, F)`` flash weight in [0, 1] of a fighter struck recently."""
    bursts: list[list[Burst]]
    """``[frame]`` the hit, block, dodge and miss bursts showing."""
    labelled: np.ndarray
    """``(fighters, F)`` bool, whether a fighter's label is drawn: always for up to
    :data:`CROWD_LABELS` fighters; in bigger crowds only around its hits, given or taken."""


CROWD_LABELS = 6
"""Up to this many fighters every one is labelled; beyond, labels come and go with hits."""
_CROWD_LABEL_SECONDS = (0.3, 1.2)
"""How long before and after a hit a crowd fighter's label shows, seconds."""


def annotate(shot: SolvedShot) -> FrameAnnotations:
    """Per-frame labels, damage and flashes from the shot's events."""
    frames, fighter_count = shot.frame_count, len(shot.fighters)
    index = {fighter.path: i for i, fighter in enumerate(shot.fighters)}
    seconds = shot.frame_seconds()
    launch_frames: list[list[tuple[int, str]]] = [[] for _ in range(fighter_count)]
    damage_taken = np.zeros((fighter_count, frames))
    flash = np.zeros((fighter_count, frames))
    bursts: list[list[Burst]] = [[] for _ in range(frames)]
    crowd = fighter_count > CROWD_LABELS
    labelled = np.full((fighter_count, frames), not crowd)
    for event in sorted(shot.events, key=lambda e: e.time):
        if crowd and event.kind == "hit":
            around = ((seconds >= event.time - _CROWD_LABEL_SECONDS[0])
                      & (seconds <= event.time + _CROWD_LABEL_SECONDS[1]))
            for path in (event.actor, event.target):
                if path in index:
                    labelled[index[path]] |= around
        first = int(np.searchsorted(seconds, event.time - 1e-9))
        if event.kind == "launch" and event.actor in index:
            actor = index[event.actor]
            label = shot.fighters[actor].action_labels.get(event.action, event.action)
            launch_frames[actor].append((first, label))
        if (event.kind == "knockdown" or event.kind in BURST_STYLES) and first < frames:
            age = seconds[first:] - event.time
            weight = np.clip(1.0 - age / FLASH_SECONDS, 0.0, 1.0)
            if event.kind in ("hit", "knockdown") and event.target in index:
                target = index[event.target]
                if event.kind == "hit":
                    damage_taken[target, first:] += event.damage
                flash[target, first:] = np.maximum(flash[target, first:], weight)
            if event.kind in BURST_STYLES:
                point = np.asarray(event.point, dtype=float)
                velocity = np.asarray(event.velocity, dtype=float)
                for offset in np.flatnonzero(weight > 0):
                    bursts[first + offset].append(Burst(event.kind, point, float(weight[offset]),
                                                        velocity))
    actions = []
    for launches in launch_frames:
        labels = [""] * frames
        for (start, action), (stop, _) in zip(launches, launches[1:] + [(frames, "")]):
            labels[start:stop] = [action] * max(0, min(stop, frames) - start)
        actions.append(labels)
    return FrameAnnotations(actions, damage_taken, flash, bursts, labelled)


def _unit_burst_shape(shape: str) -> pv.PolyData:
    """The unit-sized mesh of a :attr:`BurstStyle.shape`, in its own frame: a sphere of
    radius 1; a ring of outer radius 1 in the xy plane; a streak of speed lines reaching to 1
    along -x behind the origin (x is the strike's direction), in the xy plane."""
    if shape == "sphere":
        return pv.Icosphere(radius=1.0, nsub=1)
    if shape == "ring":
        return pv.Disc(inner=_RING_INNER, outer=1.0, normal=(0.0, 0.0, 1.0), c_res=32)
    points, faces = [], []
    for across, begin, end in _STREAK_LINES:
        base = len(points)
        points += [(-begin, across + _STREAK_WIDTH, 0.0), (-begin, across - _STREAK_WIDTH, 0.0),
                   (-end, across, 0.0)]
        faces += [3, base, base + 1, base + 2]
    return pv.PolyData(np.array(points), faces=np.array(faces))


def _streak_facing(velocity: np.ndarray, towards: np.ndarray, right: np.ndarray) -> np.ndarray:
    """``(3, 3)`` columns x, y, z of a streak's frame: x along ``velocity`` projected on the
    camera's plane (``towards`` is the unit vector to the camera, ``right`` the screen's
    horizontal), y across it in that plane, z to the camera."""
    sideways = velocity - np.dot(velocity, towards) * towards
    speed = float(np.linalg.norm(velocity))
    along = sideways / float(np.linalg.norm(sideways)) \
        if speed > 0 and np.linalg.norm(sideways) >= _STREAK_SIDEWAYS * speed else right
    return np.stack([along, np.cross(towards, along), towards], axis=1)


class FrameRenderer:
    """Renders frames of one shot; build once, then call :meth:`render` per frame index."""

    def __init__(self, shot: SolvedShot, size: tuple[int, int] = (640, 360),
                 camera: SolvedCamera | None = None, overlay: bool = True,
                 off_screen: bool = True, anti_aliasing: bool = False,
                 segments: int = 12, rings: int = 3) -> None:
        """``size`` is (width, height) pixels; ``camera`` defaults to the shot's, else automatic."""
        if not shot.fighters:
            raise ValueError("a preview needs at least one fighter")
        self.shot = shot
        self.width, self.height = int(size[0]), int(size[1])
        self.overlay = overlay
        all_points = np.concatenate([f.gpos for f in shot.fighters], axis=1)
        self.camera = camera or shot.camera or auto_camera(
            np.concatenate([all_points, self._label_anchors()], axis=1) if overlay else all_points,
            shot.fps, self.width / self.height)
        if self.camera.position.shape[0] != shot.frame_count:
            raise ValueError(f"camera has {self.camera.position.shape[0]} frames, shot "
                             f"{shot.frame_count}")
        self.colours = team_colours(shot.teams())
        self.annotations = annotate(shot)
        self._template = capsule_template(segments, rings)
        self._plotter = pv.Plotter(off_screen=off_screen, window_size=(self.width, self.height),
                                   lighting="none")
        self._add_lights()
        self._plotter.ren_win.SetMultiSamples(0)
        self._plotter.set_background(_BACKGROUND_BOTTOM, top=_BACKGROUND_TOP)
        if anti_aliasing:
            self._plotter.renderer.SetUseFXAA(True)
        self._add_floor(all_points)
        self._add_fighters()
        self._add_bursts()
        self._labels: list[vtkTextActor] = []
        self._title: vtkTextActor | None = None
        if overlay:
            self._anchors = self._label_anchors() - [0.0, _LABEL_LIFT_M - 0.25, 0.0]
            self._add_overlay()
        self._pixels = vtkUnsignedCharArray()
        self._shown = False

    def _label_anchors(self) -> np.ndarray:
        """``(F, fighters, 3)`` points the overlay labels start from, above each head."""
        anchors = []
        for fighter in self.shot.fighters:
            if fighter.head >= 0:
                head = fighter.gpos[:, fighter.head]
            else:
                head = fighter.gpos[np.arange(self.shot.frame_count),
                                    np.argmax(fighter.gpos[..., 1], axis=1)]
            anchors.append(head + [0.0, _LABEL_LIFT_M, 0.0])
        return np.stack(anchors, axis=1)

    # --- scene building ------------------------------------------------------------------

    def _add_lights(self) -> None:
        """A key light from above and a weak camera headlight: two lights, not VTK's five-light
        kit, because llvmpipe shades every fragment once per light."""
        key = pv.Light(light_type="scene light", intensity=0.85)
        key.positional = False
        key.position = _KEY_LIGHT_DIRECTION
        key.focal_point = (0.0, 0.0, 0.0)
        self._plotter.add_light(key)
        self._plotter.add_light(pv.Light(light_type="headlight", intensity=0.4))

    def _add_floor(self, all_points: np.ndarray) -> None:
        """A textured quad under the fight (its texture carries the shadows), a plain plane
        beyond it, and a one-metre grid of lines on top. A texture rather than a fine
        vertex-coloured mesh: two triangles cost llvmpipe far less than thousands."""
        floor_xz = all_points[..., [0, 2]].reshape(-1, 2)
        low = np.floor(floor_xz.min(axis=0) - _SHADOW_MARGIN_M)
        high = np.ceil(floor_xz.max(axis=0) + _SHADOW_MARGIN_M)
        texels = np.minimum(np.ceil((high - low) / _SHADOW_SPACING_M).astype(int),
                            _SHADOW_MAX_TEXELS)
        # Texel centres, x fastest then z (the image's point order).
        self._shadow_xs = low[0] + (np.arange(texels[0]) + 0.5) * (high[0] - low[0]) / texels[0]
        self._shadow_zs = low[1] + (np.arange(texels[1]) + 0.5) * (high[1] - low[1]) / texels[1]
        self._floor_rgb = np.tile(np.round(np.array(_FLOOR_COLOUR) * 255.0),
                                  (texels[0] * texels[1], 1))
        image = pv.ImageData(dimensions=(int(texels[0]), int(texels[1]), 1))
        image.point_data["rgb"] = self._floor_rgb.astype(np.uint8)
        texture = pv.Texture(image)
        texture.interpolate = True
        self._shadow_image = pv.wrap(texture.GetInput())
        quad = pv.PolyData(np.array([(low[0], 0.0, low[1]), (high[0], 0.0, low[1]),
                                     (high[0], 0.0, high[1]), (low[0], 0.0, high[1])]),
                           faces=np.array([4, 0, 1, 2, 3]))
        quad.active_texture_coordinates = np.array([(0.0, 0.0), (1.0, 0.0), (1.0, 1.0),
                                                    (0.0, 1.0)])
        self._plotter.add_mesh(quad, texture=texture, lighting=False)
        line_low, line_high = low - _FLOOR_BEYOND_M, high + _FLOOR_BEYOND_M
        # The plain floor is a frame of four quads around the textured one (no overdraw).
        xs = (line_low[0], low[0], high[0], line_high[0])
        zs = (line_low[1], low[1], high[1], line_high[1])
        corners = np.array([(x, 0.0, z) for z in zs for x in xs])
        cells = [(0, 0, 3, 1), (0, 2, 3, 3), (0, 1, 1, 2), (2, 1, 3, 2)]  # x0, z0, x1, z1
        faces = np.array([[4, z0 * 4 + x0, z0 * 4 + x1, z1 * 4 + x1, z1 * 4 + x0]
                          for x0, z0, x1, z1 in cells]).ravel()
        self._plotter.add_mesh(pv.PolyData(corners, faces=faces), color=_FLOOR_COLOUR,
                               lighting=False)
        height = 0.003
        segments = [((x, height, line_low[1]), (x, height, line_high[1]))
                    for x in np.arange(line_low[0], line_high[0] + 0.5)]
        segments += [((line_low[0], height, z), (line_high[0], height, z))
                     for z in np.arange(line_low[1], line_high[1] + 0.5)]
        points = np.array(segments, dtype=float).reshape(-1, 3)
        lines = np.hstack([np.full((len(segments), 1), 2),
                           np.arange(2 * len(segments)).reshape(-1, 2)]).ravel()
        self._plotter.add_mesh(pv.PolyData(points, lines=lines), color=_GRID_COLOUR,
                               line_width=1, lighting=False)

    def _add_fighters(self) -> None:
        self._fighter_meshes = []
        self._fighter_actors = []
        vertex_count = self._template.directions.shape[0]
        for fighter in self.shot.fighters:
            capsules = fighter.capsule_joints.shape[0]
            points = np.zeros((capsules * vertex_count, 3))
            mesh = pv.PolyData(points, faces=capsule_faces(self._template, capsules))
            mesh.point_data["Normals"] = np.zeros_like(points)
            mesh.point_data.active_normals_name = "Normals"
            actor = self._plotter.add_mesh(mesh, color=self.colours[fighter.team],
                                           smooth_shading=False, ambient=0.25, diffuse=0.75,
                                           specular=0.15, specular_power=20.0)
            actor.mapper.SetInterpolateScalarsBeforeMapping(False)
            actor.GetProperty().SetInterpolationToGouraud()
            self._fighter_meshes.append(mesh)
            self._fighter_actors.append(actor)

    def _add_bursts(self) -> None:
        """A pool of unit-sized burst actors per kind, as many as that kind shows at once."""
        self._burst_actors: dict[str, list[pv.Actor]] = {}
        for kind, style in BURST_STYLES.items():
            pool = max((sum(b.kind == kind for b in bursts) for bursts in self.annotations.bursts),
                       default=0)
            shape = _unit_burst_shape(style.shape)
            self._burst_actors[kind] = []
            for _ in range(pool):
                actor = self._plotter.add_mesh(shape, color=style.colour, lighting=False,
                                               opacity=0.85)
                actor.SetVisibility(False)
                self._burst_actors[kind].append(actor)

    def _add_overlay(self) -> None:
        renderer = self._plotter.renderer
        font = max(10, self.height // 36)
        for fighter in self.shot.fighters:
            label = vtkTextActor()
            prop = label.GetTextProperty()
            prop.SetFontSize(font)
            prop.SetColor(*[0.5 + 0.5 * c for c in self.colours[fighter.team]])
            prop.SetJustificationToCentered()
            prop.SetVerticalJustificationToBottom()
            prop.SetShadow(True)
            renderer.AddActor(label)
            self._labels.append(label)
        title = vtkTextActor()
        title.GetTextProperty().SetFontSize(font)
        title.GetTextProperty().SetColor(0.92, 0.92, 0.92)
        title.SetPosition(8, 6)
        renderer.AddActor(title)
        self._title = title

    # --- per frame -----------------------------------------------------------------------

    def pose(self, frame: int, move_camera: bool = True) -> None:
        """Move every actor (and, with ``move_camera``, the camera) to frame index ``frame``
        (0-based) without rendering."""
        shot, annotations = self.shot, self.annotations
        for i, fighter in enumerate(shot.fighters):
            start, end = fighter.capsule_ends(frame)
            points, normals = pose_capsules(self._template, start, end, fighter.capsule_radii)
            mesh = self._fighter_meshes[i]
            mesh.points[:] = points
            mesh.point_data["Normals"][:] = normals
            mesh.Modified()
            weight = _FLASH_MIX * annotations.flash[i, frame]
            colour = (1.0 - weight) * np.asarray(self.colours[fighter.team]) + weight * _FLASH_COLOUR
            self._fighter_actors[i].GetProperty().SetColor(*colour)
        self._pose_shadows(frame)
        if move_camera:
            self._pose_camera(frame)
        self._pose_bursts(frame)  # after the camera: rings turn to face it
        if self.overlay:
            self._pose_overlay(frame)
            for label in self._labels:  # labels follow the shot camera only
                label.SetVisibility(label.GetVisibility() and move_camera)

    def _pose_camera(self, frame: int) -> None:
        camera = self.camera
        vtk_camera = self._plotter.camera
        vtk_camera.SetPosition(*camera.position[frame])
        vtk_camera.SetFocalPoint(*camera.target[frame])
        vtk_camera.SetViewUp(*camera.up[frame])
        vtk_camera.SetViewAngle(float(camera.fov_deg[frame]))
        distance = float(np.linalg.norm(camera.target[frame] - camera.position[frame]))
        vtk_camera.SetClippingRange(max(0.05, distance / 100.0), distance * 20.0 + 50.0)

    def _pose_shadows(self, frame: int) -> None:
        """Darken the floor under each fighter: a soft blob, fainter when the body is higher.

        Overlapping blobs multiply, so two fighters in a clinch share one darker shadow.
        """
        xs, zs = self._shadow_xs, self._shadow_zs
        light = np.ones((zs.size, xs.size))
        for fighter in self.shot.fighters:
            gpos = fighter.gpos[frame]
            centre = gpos[:, [0, 2]].mean(axis=0)
            reach = float(np.linalg.norm(gpos[:, [0, 2]] - centre, axis=-1).max())
            radius = 0.3 + 0.8 * reach
            lowest = max(0.0, float(gpos[:, 1].min()))
            strength = _SHADOW_DARKNESS * float(np.clip(1.0 - lowest / 0.8, 0.2, 1.0))
            i0, i1 = np.searchsorted(xs, [centre[0] - radius, centre[0] + radius])
            k0, k1 = np.searchsorted(zs, [centre[1] - radius, centre[1] + radius])
            dx = (xs[i0:i1] - centre[0]) / radius
            dz = (zs[k0:k1] - centre[1]) / radius
            falloff = np.clip(1.0 - (dz[:, None] ** 2 + dx[None, :] ** 2), 0.0, 1.0) ** 2
            light[k0:k1, i0:i1] *= 1.0 - strength * falloff
        rgb = self._floor_rgb * light.reshape(-1, 1)
        self._shadow_image.point_data["rgb"][:] = rgb.astype(np.uint8)
        self._shadow_image.Modified()

    def _pose_bursts(self, frame: int) -> None:
        """Place, size and fade each burst of ``frame``; unit shapes are turned to face the
        current camera (what a ring needs; a sphere does not mind), then scaled and moved."""
        vtk_camera = self._plotter.camera
        towards = np.subtract(vtk_camera.GetPosition(), vtk_camera.GetFocalPoint())
        towards /= max(float(np.linalg.norm(towards)), 1e-9)
        right = np.cross(vtk_camera.GetViewUp(), towards)
        right /= max(float(np.linalg.norm(right)), 1e-9)
        facing = np.stack([right, np.cross(towards, right), towards], axis=1)
        used = dict.fromkeys(self._burst_actors, 0)
        for burst in self.annotations.bursts[frame]:
            actor = self._burst_actors[burst.kind][used[burst.kind]]
            used[burst.kind] += 1
            style = BURST_STYLES[burst.kind]
            start, growth = style.radius_m
            turned = _streak_facing(burst.velocity, towards, right) \
                if style.shape == "streak" else facing
            matrix = np.eye(4)
            matrix[:3, :3] = turned * (start + growth * (1.0 - burst.weight))
            matrix[:3, 3] = burst.point
            if style.shape == "streak":
                matrix[:3, 3] += _STREAK_TOWARD_CAMERA_M * towards
            actor.user_matrix = matrix
            actor.GetProperty().SetOpacity(0.3 + 0.6 * burst.weight)
            actor.SetVisibility(True)
        for kind, actors in self._burst_actors.items():
            for actor in actors[used[kind]:]:
                actor.SetVisibility(False)

    def _pose_overlay(self, frame: int) -> None:
        annotations = self.annotations
        anchors = self._anchors[frame]
        pixels, depths = project(self.camera, frame, anchors, self.width, self.height)
        for i, fighter in enumerate(self.shot.fighters):
            pixel, depth = pixels[i:i + 1], depths[i:i + 1]
            label = self._labels[i]
            if depth[0] <= 0 or not annotations.labelled[i, frame]:
                label.SetVisibility(False)
                continue
            label.SetVisibility(True)
            lines = [fighter.name]
            if annotations.actions[i][frame]:
                lines.append(annotations.actions[i][frame])
            if annotations.damage_taken[i, frame] > 0:
                lines.append(f"dmg {annotations.damage_taken[i, frame]:.1f}")
            label.SetInput("\n".join(lines))
            label.SetPosition(float(pixel[0, 0]), float(self.height - pixel[0, 1]))
        if self._title is not None:
            time_code = self.shot.time_codes[frame]
            kinds = dict.fromkeys(burst.kind for burst in annotations.bursts[frame])
            self._title.SetInput("  ".join([self.shot.name, f"{time_code:g}", *kinds]))

    def render(self, frame: int) -> np.ndarray:
        """The image of frame index ``frame``: ``(height, width, 3)`` uint8 sRGB, top row first."""
        self.pose(frame)
        if not self._shown:
            self._plotter.show(auto_close=False, interactive=False)
            self._shown = True
        window = self._plotter.ren_win
        window.Render()
        window.GetPixelData(0, 0, self.width - 1, self.height - 1, 0, self._pixels, 0)
        image = vtk_to_numpy(self._pixels).reshape(self.height, self.width, 3)
        return np.ascontiguousarray(image[::-1])

    @property
    def plotter(self) -> pv.Plotter:
        """The pyvista plotter (for the interactive viewer)."""
        return self._plotter

    def close(self) -> None:
        """Release the render window."""
        self._plotter.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
