"""BVH reading and writing: the edge where capture files become :class:`Clip` arrays.

Reading accepts any joint hierarchy, 3- or 6-channel joints (6-channel joints take their
position channels as their local translation), and any rotation order. Units are converted
to metres once, here: by default they are guessed from the rest skeleton's height
(centimetres above 3 units tall, inches for a height of 30 to 100 units ... see
:func:`guess_units_to_metres`), or given explicitly. ``End Site`` offsets are not kept
as joints.

Writing produces a BVH that MotionBuilder and Blender read: a 6-channel root, 3-channel
joints (6 where a joint's translation is animated), in centimetres with ``ZYX`` rotation
order by default, and reads back to the same joint world positions within 0.01 mm.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from usdfight.errors import MalformedBvh, UnreadableFile
from usdfight.motion.rotations import quat_from_euler, quat_to_euler, quat_unroll
from usdfight.motion.skeleton import Clip, Skeleton, rest_positions

_ROTATION_CHANNELS = {"Xrotation": "X", "Yrotation": "Y", "Zrotation": "Z"}
_POSITION_CHANNELS = {"Xposition": 0, "Yposition": 1, "Zposition": 2}


class _Tokens:
    """Whitespace tokens of the hierarchy section, each with its line number."""

    def __init__(self, path: Path, lines: list[str]):
        self.path = path
        self.items: list[tuple[str, int]] = []
        self.pos = 0
        self.motion_line = -1
        for number, line in enumerate(lines, start=1):
            words = line.split()
            if words and words[0] == "MOTION":
                self.motion_line = number
                break
            self.items.extend((word, number) for word in words)

    def line(self) -> int:
        if self.pos < len(self.items):
            return self.items[self.pos][1]
        return self.items[-1][1] if self.items else 1

    def fail(self, what: str) -> MalformedBvh:
        return MalformedBvh(f"{self.path}:{self.line()}: {what}")

    def next(self, what: str) -> str:
        if self.pos >= len(self.items):
            raise self.fail(f"file ends inside the HIERARCHY where {what} was expected; "
                            "the file looks truncated")
        word = self.items[self.pos][0]
        self.pos += 1
        return word

    def expect(self, word: str) -> None:
        got = self.next(f"'{word}'")
        if got != word:
            self.pos -= 1
            raise self.fail(f"expected '{word}' but found '{got}'")

    def number(self, what: str) -> float:
        word = self.next(what)
        try:
            value = float(word)
        except ValueError:
            self.pos -= 1
            raise self.fail(f"expected a number for {what} but found '{word}'") from None
        if not math.isfinite(value):
            self.pos -= 1
            raise self.fail(f"{what} is {word}; offsets must be finite numbers")
        return value


def read_bvh(path: str | os.PathLike, units_to_metres: float | None = None) -> Clip:
    """Read a BVH file into a :class:`Clip` in metres.

    ``units_to_metres`` scales the file's units (0.01 for centimetres); ``None`` guesses
    from the rest skeleton's height. Raises :class:`MalformedBvh` naming the line at fault.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise UnreadableFile(f"{path}: cannot read the file ({exc.strerror or exc}); "
                             "check the path and permissions") from None
    if b"\x00" in raw[:4096]:
        raise MalformedBvh(f"{path}:1: binary data where BVH text was expected; "
                           "export the take as text BVH")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
    lines = text.splitlines()
    tokens = _Tokens(path, lines)
    if not tokens.items or tokens.items[0][0] != "HIERARCHY":
        raise MalformedBvh(f"{path}:1: a BVH file starts with 'HIERARCHY'; this one does not")
    tokens.pos = 1

    names: list[str] = []
    parents: list[int] = []
    offsets: list[list[float]] = []
    channels: list[list[str]] = []

    def read_joint(parent: int, keyword_line: int) -> None:
        name = tokens.next("a joint name")
        if name in names:
            raise tokens.fail(f"joint name '{name}' appears twice; joint names must be unique")
        index = len(names)
        names.append(name)
        parents.append(parent)
        tokens.expect("{")
        tokens.expect("OFFSET")
        offsets.append([tokens.number(f"the OFFSET of '{name}'") for _ in range(3)])
        tokens.expect("CHANNELS")
        count_word = tokens.next("a channel count")
        if not count_word.isdigit():
            tokens.pos -= 1
            raise tokens.fail(f"expected a channel count for '{name}' but found '{count_word}'")
        count = int(count_word)
        if count not in (3, 6):
            tokens.pos -= 1
            raise tokens.fail(f"joint '{name}' has {count} channels; expected 3 or 6")
        joint_channels = [tokens.next(f"channel names of '{name}'") for _ in range(count)]
        for channel in joint_channels:
            if channel not in _ROTATION_CHANNELS and channel not in _POSITION_CHANNELS:
                raise tokens.fail(f"unknown channel '{channel}' on joint '{name}'; expected "
                                  "Xposition, Yposition, Zposition, Xrotation, Yrotation, Zrotation")
        rotations = [c for c in joint_channels if c in _ROTATION_CHANNELS]
        if sorted(rotations) != sorted(_ROTATION_CHANNELS):
            raise tokens.fail(f"joint '{name}' needs one each of Xrotation, Yrotation and "
                              f"Zrotation, found {' '.join(rotations) or 'none'}")
        positions = [c for c in joint_channels if c in _POSITION_CHANNELS]
        if len(set(positions)) != len(positions):
            raise tokens.fail(f"joint '{name}' repeats a position channel")
        channels.append(joint_channels)
        while True:
            word = tokens.next("'JOINT', 'End Site' or '}'")
            if word == "}":
                return
            if word == "JOINT":
                read_joint(index, tokens.line())
            elif word == "End":
                tokens.expect("Site")
                tokens.expect("{")
                tokens.expect("OFFSET")
                for _ in range(3):
                    tokens.number("an End Site OFFSET")
                tokens.expect("}")
            else:
                tokens.pos -= 1
                raise tokens.fail(f"unexpected '{word}' inside joint '{name}'")

    word = tokens.next("'ROOT'")
    if word != "ROOT":
        tokens.pos -= 1
        raise tokens.fail(f"expected 'ROOT' but found '{word}'")
    read_joint(-1, tokens.line())
    if tokens.pos < len(tokens.items):
        raise tokens.fail(f"unexpected '{tokens.items[tokens.pos][0]}' after the root joint; "
                          "a BVH file has one ROOT")
    if tokens.motion_line < 0:
        raise MalformedBvh(f"{path}:{len(lines)}: no MOTION section; the file looks truncated")

    frames, frame_time, data = _read_motion(path, lines, tokens.motion_line,
                                            sum(len(c) for c in channels))
    fps = 1.0 / frame_time
    if abs(fps - round(fps)) < 0.01:
        fps = float(round(fps))  # exporters round the frame time (60 fps as 0.016667 s)

    joint_count = len(names)
    offsets_arr = np.asarray(offsets, dtype=float)
    skeleton_units = Skeleton(tuple(names), np.asarray(parents), offsets_arr)
    scale = units_to_metres if units_to_metres is not None else guess_units_to_metres(skeleton_units)

    lrot = np.empty((frames, joint_count, 4))
    lpos = np.broadcast_to(offsets_arr, (frames, joint_count, 3)).copy()
    column = 0
    for j, joint_channels in enumerate(channels):
        block = data[:, column:column + len(joint_channels)]
        column += len(joint_channels)
        order = "".join(_ROTATION_CHANNELS[c] for c in joint_channels if c in _ROTATION_CHANNELS)
        rot_cols = [i for i, c in enumerate(joint_channels) if c in _ROTATION_CHANNELS]
        lrot[:, j] = quat_from_euler(block[:, rot_cols], order)
        pos_cols = [(i, _POSITION_CHANNELS[c]) for i, c in enumerate(joint_channels)
                    if c in _POSITION_CHANNELS]
        if pos_cols:
            # Position channels give the joint's local translation (the OFFSET is its rest).
            lpos[:, j] = offsets_arr[j]
            for i, axis in pos_cols:
                lpos[:, j, axis] = block[:, i]
    lrot = quat_unroll(lrot, axis=0)
    skeleton = Skeleton(tuple(names), np.asarray(parents), offsets_arr * scale)
    return Clip(skeleton, lrot, lpos * scale, fps, name=path.stem,
                meta={"source": str(path), "units_to_metres": scale})


def _read_motion(path: Path, lines: list[str], motion_line: int,
                 channel_count: int) -> tuple[int, float, np.ndarray]:
    """Frame count, frame time and ``(F, C)`` channel values of the MOTION section."""
    index = motion_line  # lines[index] is the line after MOTION (1-based motion_line)
    def header(prefix: str) -> str:
        nonlocal index
        while index < len(lines) and not lines[index].strip():
            index += 1
        if index >= len(lines):
            raise MalformedBvh(f"{path}:{index}: file ends before '{prefix}'; it looks truncated")
        line = lines[index].strip()
        if not line.startswith(prefix):
            raise MalformedBvh(f"{path}:{index + 1}: expected '{prefix}' but found '{line[:40]}'")
        index += 1
        return line[len(prefix):].strip()

    frames_text = header("Frames:")
    try:
        frames = int(frames_text)
    except ValueError:
        raise MalformedBvh(f"{path}:{index}: 'Frames:' needs a whole number, "
                           f"found '{frames_text}'") from None
    if frames <= 0:
        raise MalformedBvh(f"{path}:{index}: the take has {frames} frames; "
                           "a BVH take needs at least one frame")
    time_text = header("Frame Time:")
    try:
        frame_time = float(time_text)
    except ValueError:
        raise MalformedBvh(f"{path}:{index}: 'Frame Time:' needs a number of seconds, "
                           f"found '{time_text}'") from None
    if not (math.isfinite(frame_time) and 1e-4 <= frame_time <= 10.0):
        raise MalformedBvh(f"{path}:{index}: Frame Time {time_text} s is not a usable "
                           "frame period (expected between 0.0001 and 10 s)")
    body = [(n, line) for n, line in enumerate(lines[index:], start=index + 1) if line.strip()]
    if len(body) < frames:
        last = body[-1][0] if body else index
        raise MalformedBvh(f"{path}:{last}: the header promises {frames} frames but only "
                           f"{len(body)} follow; the file looks truncated")
    data = np.empty((frames, channel_count))
    for row, (number, line) in enumerate(body[:frames]):
        values = line.split()
        if len(values) != channel_count:
            raise MalformedBvh(f"{path}:{number}: frame {row} has {len(values)} values; the "
                               f"hierarchy declares {channel_count} channels")
        try:
            data[row] = np.asarray(values, dtype=float)
        except ValueError:
            raise MalformedBvh(f"{path}:{number}: frame {row} holds a value that is not a "
                               "number") from None
        if not np.all(np.isfinite(data[row])):
            raise MalformedBvh(f"{path}:{number}: frame {row} holds NaN or infinite values; "
                               "clean the take in the capture software")
    if len(body) > frames:
        raise MalformedBvh(f"{path}:{body[frames][0]}: more frame lines than the {frames} "
                           "the header declares; fix 'Frames:'")
    if np.max(np.abs(data)) > 1e7:
        row = int(np.argmax(np.max(np.abs(data), axis=1)))
        raise MalformedBvh(f"{path}:{body[row][0]}: frame {row} holds a value above 1e7; "
                           "the take is corrupt or in the wrong units")
    return frames, frame_time, data


def guess_units_to_metres(skeleton: Skeleton) -> float:
    """Scale from a BVH's units to metres, guessed from the rest skeleton's height.

    A rest pose taller than 100 units is taken as centimetres, 30 to 100 as inches, 3 to 30
    as decimetres, otherwise metres: adult performers are 1.4 to 2.1 m tall.
    """
    rest = rest_positions(skeleton)
    height = float(np.ptp(rest[:, 1])) if len(rest) > 1 else 0.0
    height = max(height, float(np.max(np.linalg.norm(rest - rest[0], axis=-1), initial=0.0)))
    if height > 100.0:
        return 0.01
    if height > 30.0:
        return 0.0254
    if height > 3.0:
        return 0.1
    return 1.0


def write_bvh(path: str | os.PathLike, clip: Clip, order: str = "ZYX",
              metres_to_units: float = 100.0) -> None:
    """Write ``clip`` as BVH, centimetres by default, rotation channels in ``order``.

    The root and any joint whose translation moves get 6 channels, others 3. The file is
    written atomically (a temporary file renamed into place).
    """
    from usdfight.fileio import atomic_write_text

    skeleton = clip.skeleton
    joint_count = skeleton.joint_count
    animated = np.zeros(joint_count, dtype=bool)
    animated[skeleton.parents < 0] = True
    moving = np.max(np.abs(clip.lpos - skeleton.offsets), axis=0).max(axis=-1) > 1e-9
    animated |= moving
    children = [skeleton.children(j) for j in range(joint_count)]
    rot_channels = " ".join(f"{axis}rotation" for axis in order)
    out: list[str] = ["HIERARCHY"]

    def emit(j: int, depth: int) -> None:
        pad = "\t" * depth
        keyword = "ROOT" if skeleton.parents[j] < 0 else "JOINT"
        out.append(f"{pad}{keyword} {skeleton.names[j]}")
        out.append(f"{pad}{{")
        ox, oy, oz = skeleton.offsets[j] * metres_to_units
        out.append(f"{pad}\tOFFSET {ox:.6f} {oy:.6f} {oz:.6f}")
        if animated[j]:
            out.append(f"{pad}\tCHANNELS 6 Xposition Yposition Zposition {rot_channels}")
        else:
            out.append(f"{pad}\tCHANNELS 3 {rot_channels}")
        for child in children[j]:
            emit(child, depth + 1)
        if not children[j]:
            out.append(f"{pad}\tEnd Site")
            out.append(f"{pad}\t{{")
            out.append(f"{pad}\t\tOFFSET 0.000000 0.000000 0.000000")
            out.append(f"{pad}\t}}")
        out.append(f"{pad}}}")

    for root in np.flatnonzero(skeleton.parents < 0)[:1]:
        emit(int(root), 0)
    # Channel values in hierarchy order as written (depth-first, which is index order
    # when parents precede children and siblings are contiguous).
    written_order: list[int] = []

    def walk(j: int) -> None:
        written_order.append(j)
        for child in children[j]:
            walk(child)

    walk(int(np.flatnonzero(skeleton.parents < 0)[0]))
    euler = quat_to_euler(clip.lrot, order)  # (F, J, 3) degrees
    columns = []
    for j in written_order:
        if animated[j]:
            columns.append(clip.lpos[:, j] * metres_to_units)
        columns.append(euler[:, j])
    table = np.concatenate(columns, axis=1)
    out.append("MOTION")
    out.append(f"Frames: {clip.frame_count}")
    out.append(f"Frame Time: {1.0 / clip.fps:.8f}")
    out.extend(" ".join(f"{v:.6f}" for v in row) for row in table)
    atomic_write_text(Path(path), "\n".join(out) + "\n")
