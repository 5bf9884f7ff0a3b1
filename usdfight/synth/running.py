"""The runner performer: running around a space with curves, cuts, stops, turns and side steps.

The take alternates standing holds (both feet planted) with runs, standing turns and side
steps. A run accelerates from standing, follows a curving path (smoothly varying curvature
with occasional sudden cuts of 50-90 degrees), and decelerates to a stop. Running has flight
phases: each foot's contact lasts ``0.6 m / speed`` (0.16-0.285 s) at a cadence of 2.9 steps
per second, so the feet are never planted together while running (Novacheck 1998, "The
biomechanics of running", Gait & Posture 7: contact about 0.2 s and double float at jogging
speeds of 3-4 m/s). In late stance the heel rises about the planted toe, so the toe never
slides. Labels: ``run`` (start to the first stance after braking begins), ``stop`` (braking to the
centre of the next standing hold), ``turnLeft``/``turnRight``, ``stepLeft``/``stepRight``,
all ``transition`` with height and direction ``none``; effector the foot that moves first.
Every boundary lies at the centre of a standing hold except inside runs: a run has no double
support, so it is cut at the centre of every support phase (one action per step, the paper's
rule for running), ``run`` up to mid-stance of the first contact after braking begins and
``stop`` after it.
"""

from __future__ import annotations

import itertools

import numpy as np

from usdfight.synth.body import TOE_HEIGHT, Performance, yaw_matrix
from usdfight.synth.profiles import min_jerk, swing_height

CADENCE = 2.9
"""Steps per second while running."""
STANCE_TRAVEL = 0.6
"""Distance the hips travel over one running contact, metres."""
HALF_WIDTH = 0.10
"""Half the distance between the feet (toe joints) while standing, metres."""
RUN_HALF_WIDTH = 0.07
STAND_HIPS = 0.94
RUN_HIPS = 0.90


def _rot(heading: float, local: np.ndarray) -> np.ndarray:
    """Heading-frame (x, z) vector to world (x, z)."""
    c, s = np.cos(heading), np.sin(heading)
    return np.array([local[0] * c + local[1] * s, -local[0] * s + local[1] * c])


class _Schedule:
    """Contacts of each foot, the hips floor track, heading and speed, built phase by phase."""

    def __init__(self, times: np.ndarray, rng: np.random.Generator):
        self.times = times
        self.rng = rng
        self.contacts: list[list[list]] = [[], []]  # per foot: [t_on, t_off, xz, yaw, running]
        frames = times.shape[0]
        self.centre = np.zeros((frames, 2))
        self.heading = np.zeros(frames)
        self.speed = np.zeros(frames)
        self.stride_phase = np.zeros(frames)
        self.filled = 0
        self.position = np.zeros(2)
        self.facing = 0.0
        self.labels: list[tuple[float, float, str, str]] = []  # (start, end, label, effector)
        self.holds: list[tuple[float, float]] = []

    def frame(self, t: float) -> int:
        return int(min(np.searchsorted(self.times, t, side="left"), self.times.shape[0]))

    def fill(self, until: float, centre_fn, heading_fn, speed_fn=None, phase_fn=None) -> None:
        first, last = self.filled, self.frame(until)
        t = self.times[first:last]
        if last > first:
            self.centre[first:last] = centre_fn(t)
            self.heading[first:last] = heading_fn(t)
            if speed_fn is not None:
                self.speed[first:last] = speed_fn(t)
            if phase_fn is not None:
                self.stride_phase[first:last] = phase_fn(t)
        self.filled = last

    def stand_contacts(self, start: float, end: float) -> None:
        for foot, side in ((0, 1.0), (1, -1.0)):
            xz = self.position + _rot(self.facing, np.array([side * HALF_WIDTH, 0.08]))
            self.place(foot, start, end, xz, self.facing, False)

    def place(self, foot: int, t_on: float, t_off: float, xz: np.ndarray, yaw: float,
              running: bool, lift_at: float | None = None) -> None:
        """Add a contact; ``lift_at`` keeps the previous contact planted until then."""
        mine = self.contacts[foot]
        if mine and lift_at is not None:
            mine[-1][1] = max(mine[-1][1], lift_at)
        if mine and mine[-1][1] <= t_on + 1e-9 and np.allclose(mine[-1][2], xz) \
                and abs(mine[-1][3] - yaw) < 1e-9 and not running and not mine[-1][4]:
            mine[-1][1] = max(mine[-1][1], t_off)  # the foot stays planted
        else:
            mine.append([t_on, t_off, np.array(xz, dtype=float), float(yaw), running])

    def hold(self, start: float, duration: float) -> float:
        end = start + duration
        self.stand_contacts(start, end)
        position, facing = self.position.copy(), self.facing
        self.fill(end, lambda t: np.tile(position, (t.shape[0], 1)),
                  lambda t: np.full(t.shape[0], facing))
        self.holds.append((start, end))
        return end

    def run(self, start: float, duration: float) -> float:
        """Accelerate, run a curving path with cuts, brake to a stop; returns the end time."""
        rng = self.rng
        top = rng.uniform(2.8, 4.0)
        accel, brake = rng.uniform(0.8, 1.2), rng.uniform(0.7, 1.0)
        dt = 1.0 / 240.0
        n = int(duration / dt) + 1
        local = np.arange(n) * dt
        speed = top * (min_jerk(local / accel) - min_jerk((local - (duration - brake)) / brake))
        # Curvature: a few smooth bends plus sudden cuts, radians per metre.
        curvature = np.zeros(n)
        for _ in range(int(rng.integers(2, 5))):
            centre, width = rng.uniform(0, duration), rng.uniform(0.6, 1.6)
            curvature += rng.uniform(-0.5, 0.5) * np.exp(-0.5 * ((local - centre) / width) ** 2)
        turn_rate = curvature * speed
        for _ in range(int(rng.integers(0, 3))):
            at = rng.uniform(accel, max(accel + 0.1, duration - brake - 0.4))
            angle = rng.uniform(0.9, 1.5) * rng.choice([-1.0, 1.0])
            width = 0.3
            s = (local - at) / width
            turn_rate += angle * np.where((s > 0) & (s < 1), 30 * s ** 2 * (1 - s) ** 2, 0.0) / width
        # Steer back toward the middle of the space when far from it.
        heading = np.empty(n)
        path = np.empty((n, 2))
        h, p = self.facing, self.position.copy()
        for i in range(n):
            away = np.linalg.norm(p)
            if away > 4.0:
                home = np.arctan2(-p[0], -p[1])
                error = (home - h + np.pi) % (2 * np.pi) - np.pi
                h += 0.8 * error * dt * (away - 4.0)
            h += turn_rate[i] * dt
            p = p + speed[i] * dt * np.array([np.sin(h), np.cos(h)])
            heading[i], path[i] = h, p
        # Footfalls from the cadence phase.
        phase = np.cumsum(np.full(n, CADENCE * dt))
        touchdowns = np.flatnonzero(np.diff(np.floor(phase)) > 0) + 1
        foot = int(rng.integers(0, 2))
        first_foot = foot
        stop_time = start + duration - brake
        stop_at = None
        last_td = None
        first_touchdown = None
        for index in touchdowns:
            t_on = local[index]
            if t_on > duration - 0.2:
                break
            v = max(speed[index], 0.3)
            contact = float(np.clip(STANCE_TRAVEL / v, 0.16, 0.285))
            mid = min(index + int(0.5 * contact / dt), n - 1)
            side = 1.0 if foot == 0 else -1.0
            xz = path[mid] + _rot(heading[mid], np.array([side * RUN_HALF_WIDTH, 0.08]))
            if first_touchdown is None:
                first_touchdown = start + t_on
                lift_at = start
            elif len(self.contacts[foot]) and not self.contacts[foot][-1][4]:
                lift_at = first_touchdown
            else:
                lift_at = None
            self.place(foot, start + t_on, start + t_on + contact, xz, heading[mid], True,
                       lift_at)
            if stop_at is None and start + t_on >= stop_time:
                stop_at = start + t_on + 0.5 * contact
            last_td = (foot, start + t_on + contact)
            foot = 1 - foot
        end = start + duration
        settle = end + 0.3
        # The last contact stays planted (flat) and the stance forms around it.
        last_foot = last_td[0]
        final = self.contacts[last_foot][-1]
        final[4] = False
        final[1] = settle
        self.facing = float(final[3])
        side = 1.0 if last_foot == 0 else -1.0
        self.position = final[2] - _rot(self.facing, np.array([side * HALF_WIDTH, 0.08]))
        other = 1 - last_foot
        other_side = -side
        self.place(other, settle, settle, self.position + _rot(
            self.facing, np.array([other_side * HALF_WIDTH, 0.08])), self.facing, False)
        correction = self.position - path[-1]
        brake_start = start + duration - brake

        def centre(t: np.ndarray) -> np.ndarray:
            blend = min_jerk((t - brake_start) / (settle - brake_start))[:, None]
            return _interp(start + local, path, t) + blend * correction

        final_heading = self.facing
        heading_correction = final_heading - float(heading[-1])

        def facing(t: np.ndarray) -> np.ndarray:
            blend = min_jerk((t - brake_start) / (settle - brake_start))
            return np.interp(t, start + local, heading) + blend * heading_correction

        self.fill(settle, centre, facing,
                  lambda t: np.interp(t, start + local, speed),
                  lambda t: np.interp(t, start + local, phase))
        self.labels.append((start, stop_at if stop_at else stop_time, "run",
                            "LeftFoot" if first_foot == 0 else "RightFoot"))
        self.labels.append((stop_at if stop_at else stop_time, settle, "stop",
                            "LeftFoot" if last_td and last_td[0] == 0 else "RightFoot"))
        return settle

    def turn(self, start: float) -> float:
        angle = self.rng.uniform(1.4, 3.0) * self.rng.choice([-1.0, 1.0])
        swing = self.rng.uniform(0.28, 0.38)
        old_position, old_facing = self.position.copy(), self.facing
        new_facing = old_facing + angle
        first = 1 if angle > 0 else 0  # turning left: the right foot swings around first
        t = start
        for foot in (first, 1 - first):
            side = 1.0 if foot == 0 else -1.0
            xz = old_position + _rot(new_facing, np.array([side * HALF_WIDTH, 0.08]))
            self.place(foot, t + swing, t + swing, xz, new_facing, False, lift_at=t)
            t += swing + 0.03
        end = t
        self.position, self.facing = old_position, new_facing
        self.stand_contacts(end, end)
        self.fill(end, lambda tt: np.tile(old_position, (tt.shape[0], 1)),
                  lambda tt: old_facing + angle * min_jerk((tt - start) / (end - start)))
        self.labels.append((start, end, "turnLeft" if angle > 0 else "turnRight",
                            "LeftFoot" if first == 0 else "RightFoot"))
        return end

    def side_step(self, start: float) -> float:
        direction = self.rng.choice([-1.0, 1.0])  # +1: to the performer's left
        steps = int(self.rng.integers(2, 4))
        swing = self.rng.uniform(0.22, 0.3)
        length = self.rng.uniform(0.3, 0.45)
        lead = 0 if direction > 0 else 1
        t = start
        old = self.position.copy()
        for k in range(steps):
            self.position = self.position + _rot(self.facing, np.array([direction * length, 0.0]))
            for foot in (lead, 1 - lead):
                side = 1.0 if foot == 0 else -1.0
                xz = self.position + _rot(self.facing, np.array([side * HALF_WIDTH, 0.08]))
                self.place(foot, t + swing, t + swing, xz, self.facing, False, lift_at=t)
                t += swing * (0.9 if foot == lead else 1.0)
        end = t
        new, facing = self.position.copy(), self.facing
        self.stand_contacts(end, end)
        self.fill(end, lambda tt: old + (new - old) * min_jerk((tt - start) / (end - start))[:, None],
                  lambda tt: np.full(tt.shape[0], facing))
        self.labels.append((start, end, "stepLeft" if direction > 0 else "stepRight",
                            "LeftFoot" if lead == 0 else "RightFoot"))
        return end


def _interp(sample_times: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.stack([np.interp(t, sample_times, values[:, k]) for k in range(values.shape[1])], 1)


def _foot_tracks(schedule: _Schedule, frames: int) -> tuple[np.ndarray, ...]:
    """Toe positions, yaw, heel lift and contact flags of both feet from the contact lists."""
    times = schedule.times
    toes = np.zeros((frames, 2, 3))
    yaw = np.zeros((frames, 2))
    pitch = np.zeros((frames, 2))
    contacts = np.zeros((frames, 2), dtype=bool)
    for foot in (0, 1):
        mine = sorted(schedule.contacts[foot], key=lambda c: c[0])
        for i, (t_on, t_off, xz, heading, running) in enumerate(mine):
            first, last = schedule.frame(t_on), schedule.frame(t_off + 1e-9)
            if i == len(mine) - 1:
                last = frames
            toes[first:last, foot] = [xz[0], TOE_HEIGHT, xz[1]]
            yaw[first:last, foot] = heading
            contacts[first:last, foot] = True
            lift_end = 0.0
            if running:
                mid = 0.5 * (t_on + t_off)
                s = (times[first:last] - mid) / (t_off - mid)
                pitch[first:last, foot] = 0.55 * min_jerk(s)
                lift_end = 0.55
            if i + 1 < len(mine):
                nxt = mine[i + 1]
                a, b = schedule.frame(t_off + 1e-9), schedule.frame(nxt[0])
                s = (times[a:b] - t_off) / max(nxt[0] - t_off, 1e-6)
                progress = min_jerk(s)[:, None]
                distance = float(np.linalg.norm(nxt[2] - xz))
                apex = 0.05 + 0.12 * min(distance / 1.2, 1.0)
                toes[a:b, foot, 0] = xz[0] + (nxt[2][0] - xz[0]) * progress[:, 0]
                toes[a:b, foot, 2] = xz[1] + (nxt[2][1] - xz[1]) * progress[:, 0]
                toes[a:b, foot, 1] = TOE_HEIGHT + swing_height(s, apex)
                turn = (nxt[3] - heading + np.pi) % (2 * np.pi) - np.pi
                yaw[a:b, foot] = heading + turn * progress[:, 0]
                pitch[a:b, foot] = lift_end * (1.0 - progress[:, 0])
    return toes, yaw, pitch, contacts


def perform(seconds: float, fps: float, rng: np.random.Generator,
            only: str | None = None) -> tuple[Performance, list[dict]]:
    """Author a running take: per-frame targets and label segments (frames, inclusive).

    ``only`` (``"run"``, ``"turn"`` or ``"side"``) makes a short clip of that one movement
    between two standing holds instead of the varied take.
    """
    frames = max(2, round(seconds * fps))
    times = np.arange(frames) / fps
    total = times[-1]
    schedule = _Schedule(times, rng)
    t = schedule.hold(0.0, rng.uniform(0.4, 0.8))
    order = [only] if only else ["run", "turn", "run", "side", "run"]
    while t < total:
        if only and not order:
            break
        kind = order.pop(0) if order else str(rng.choice(["run", "run", "run", "turn", "side"]))
        need = {"run": 3.5, "turn": 1.0, "side": 1.6}[kind]
        if only:  # a short clip: the one movement fills what the holds leave
            need = min(need, max(total - t - 0.5 - 1e-6, 0.8))
        if t + need + 0.5 > total:
            break
        if kind == "run":
            t = schedule.run(t, min(rng.uniform(2.5, 6.0), total - t - 0.5) if not only
                             else max(total - t - 0.9, 0.8))
        elif kind == "turn":
            t = schedule.turn(t)
        else:
            t = schedule.side_step(t)
        t = schedule.hold(t, min(rng.uniform(0.4, 1.2), max(total - t, 0.0)))
    schedule.hold(t, max(total - t, 0.0) + 1.0)
    schedule.filled = min(schedule.filled, frames)

    toes, foot_yaw, foot_pitch, contacts = _foot_tracks(schedule, frames)
    heading = schedule.heading
    speed = schedule.speed
    rot = yaw_matrix(heading)
    vigour = np.clip(speed / 4.0, 0.0, 1.0)
    stride = 2.0 * np.pi * (schedule.stride_phase * 0.5)  # one stride = two steps
    hips = np.zeros((frames, 3))
    hips[:, 0] = schedule.centre[:, 0]
    hips[:, 2] = schedule.centre[:, 1]
    # Lowest at mid-stance (phase integers), highest in flight.
    hips[:, 1] = STAND_HIPS - (STAND_HIPS - RUN_HIPS) * vigour \
        - 0.025 * vigour * np.cos(2.0 * np.pi * schedule.stride_phase)
    pelvis = np.stack([heading + 0.12 * vigour * np.sin(stride), 0.05 + 0.12 * vigour,
                       np.zeros(frames)], axis=1)
    chest = np.stack([-0.2 * vigour * np.sin(stride), 0.08 + 0.05 * vigour, np.zeros(frames)], 1)
    head = np.stack([-(pelvis[:, 0] - heading) - chest[:, 0], -(pelvis[:, 1] + chest[:, 1]) * 0.8],
                    axis=1)
    swing = np.sin(stride)
    hand_local = np.zeros((frames, 2, 3))
    for k, side in ((0, 1.0), (1, -1.0)):
        phase = swing * (-side)  # the left arm swings forward with the right leg
        hand_local[:, k] = np.stack([np.full(frames, side * 0.20) - side * 0.04 * vigour,
                                     0.08 + 0.12 * vigour + 0.06 * vigour * np.abs(phase),
                                     0.04 + vigour * (0.10 + 0.22 * phase)], axis=1)
    hands = hips[:, None, :] + np.einsum("fij,fkj->fki", rot, hand_local)
    elbow_local = np.stack([np.array([0.35, -0.35])[None].repeat(frames, 0),
                            -np.ones((frames, 2)), np.full((frames, 2), -0.6)], axis=-1)
    elbow_poles = np.einsum("fij,fkj->fki", rot, elbow_local)
    knee_poles = np.stack([np.sin(foot_yaw), np.full_like(foot_yaw, 0.15), np.cos(foot_yaw)], -1)
    performance = Performance(hips, pelvis, chest, head, hands, elbow_poles, toes, foot_yaw,
                              foot_pitch, knee_poles, contacts)
    return performance, _stride_segments(_segments(schedule, fps, frames), contacts)


def _stride_segments(segments: list[dict], contacts: np.ndarray) -> list[dict]:
    """Cut every run and stop at the centre of each of its single-support phases.

    A run has no double support, so the paper's rule (cut at the centre of double support)
    gives way to the centre of each support phase (one foot planted, ``contacts`` ``(F, 2)``
    the authored schedule): a run is one action per step, about three a second. The pieces
    up to the braking touchdown are ``run``, the rest (slowing to a halt) ``stop``.
    """
    single = contacts.any(axis=1) & ~contacts.all(axis=1)
    edges = np.diff(np.concatenate([[0], single.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    centres = (starts + ends) // 2
    out: list[dict] = []
    for segment in segments:
        if segment["label"] not in ("run", "stop"):
            out.append(segment)
            continue
        inner = [int(c) for c in centres if segment["start"] + 1 < c < segment["end"] - 1]
        bounds = [segment["start"], *inner, segment["end"] + 1]
        for first, after in itertools.pairwise(bounds):
            out.append({**segment, "start": first, "end": after - 1})
    return out


def _segments(schedule: _Schedule, fps: float, frames: int) -> list[dict]:
    """Label segments cut at the centres of standing holds (and at the braking touchdown)."""
    hold_centres = [0.5 * (a + b) for a, b in schedule.holds]
    segments: list[dict] = []
    for start, end, label, effector in schedule.labels:
        before = max([c for c in hold_centres if c <= start + 1e-9], default=0.0)
        after = min([c for c in hold_centres if c >= end - 1e-9], default=schedule.times[-1])
        first = round((before if label != "stop" else start) * fps)
        last = round((after if label != "run" else end) * fps) - 1
        segments.append({"start": first, "end": last, "kind": "transition", "label": label,
                         "height": "none", "direction": "none", "effector": effector,
                         "hit_frame": None})
    for i, segment in enumerate(segments):
        segment["start"] = 0 if i == 0 else segments[i - 1]["end"] + 1
    if segments:
        segments[-1]["end"] = frames - 1
    return [s for s in segments if s["end"] >= s["start"]]
