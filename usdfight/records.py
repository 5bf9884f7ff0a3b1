"""The nouns of usdfight as small dataclasses over numpy arrays.

These records are what the core (analysis, plan, physics, crowd) works on and what
:mod:`usdfight.usd` reads from and writes to stages. They never hold a ``pxr`` object, so
they pickle to worker processes. Vocabulary strings follow ``DESIGN.md``. The module is
longer than the others on purpose: it is a catalogue of small records, every field with its
docstring and unit, read by name rather than from top to bottom.

Body frame: origin on the floor under the hips at the action's first frame, x to the
performer's left, y up, z forward (the facing direction, horizontal).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np

from usdfight.motion.skeleton import Clip, Skeleton

ACTION_KINDS = ("attack", "defense", "transition", "reaction", "idle", "unknown")
ATTACK_LABELS = ("jab", "straight", "hook", "uppercut", "frontKick", "roundKick")
DEFENSE_LABELS = ("parry", "block", "duck", "swayBack", "slipLeft", "slipRight")
TRANSITION_LABELS = ("guard", "stepForward", "stepBack", "stepLeft", "stepRight", "turnLeft",
                     "turnRight", "run", "stop", "blend")
REACTION_LABELS = ("headSnap", "bodyHit", "stagger", "knockdown", "getUp")
LABELS_BY_KIND = {
    "attack": ATTACK_LABELS,
    "defense": DEFENSE_LABELS,
    "transition": TRANSITION_LABELS,
    "reaction": REACTION_LABELS,
    "idle": ("idle",),
    "unknown": ("unknown",),
}
ALL_LABELS = tuple(label for labels in LABELS_BY_KIND.values() for label in labels)
HEIGHTS = ("high", "middle", "low", "none")
DIRECTIONS = ("left", "right", "middle", "upwards", "none")
RANGES = ("short", "long", "none")
EVENT_KINDS = ("launch", "hit", "block", "dodge", "miss", "knockdown", "caught", "beat")
BEAT_EVENTS = ("hit", "block", "dodge", "miss", "knockdown", "launch")
"""The event kinds a director's beat (:class:`Beat`) may ask for."""
COUNTER_SOURCES = ("automatic", "expert")


@dataclass(frozen=True)
class JointMap:
    """Which joints of a skeleton play the roles the analysis and solver need (indices)."""

    hips: int
    head: int
    left_foot: int
    right_foot: int
    left_toe: int
    right_toe: int
    left_hand: int
    right_hand: int
    left_shoulder: int
    right_shoulder: int
    left_hip: int
    right_hip: int

    def feet(self) -> tuple[int, int, int, int]:
        """(left foot, left toe, right foot, right toe) indices."""
        return (self.left_foot, self.left_toe, self.right_foot, self.right_toe)


@dataclass(frozen=True)
class Action:
    """One segment of a take: an edge of the action-level motion graph."""

    name: str
    """Identifier, valid as a USD prim name (``a0042``)."""
    take: int
    """Index into :attr:`MotionLibrary.takes`."""
    start: int
    """First frame in the take (inclusive)."""
    end: int
    """Last frame in the take (inclusive); ``end > start``."""
    kind: str
    """One of :data:`ACTION_KINDS`."""
    label: str
    """One of :data:`ALL_LABELS`, matching ``kind``."""
    height: str = "none"
    """Where an attack arrives or a defense protects, :data:`HEIGHTS`."""
    direction: str = "none"
    """Arrival side in the defender's frame, :data:`DIRECTIONS`."""
    range: str = "none"
    """Attack range, :data:`RANGES`."""
    effector: str = ""
    """Joint name of the striking (or main moving) segment, ``""`` when none."""
    hit_frame: int = -1
    """Frame of impact relative to ``start`` (attacks), ``-1`` when none."""
    reach_m: float = 0.0
    """Horizontal distance from the start hips to the effector at impact, metres."""
    impact_speed: float = 0.0
    """Effector speed at impact, metres per second."""
    root_delta: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Hips floor displacement over the action in the start body frame, metres."""
    turn: float = 0.0
    """Change of heading over the action, radians, positive toward the performer's left."""
    confidence: float = 1.0
    """Confidence of the label in [0, 1]."""
    start_node: int = -1
    """Index of the start pose node."""
    end_node: int = -1
    """Index of the end pose node."""
    protect: tuple[float, float] = (0.0, 0.0)
    """Defenses: the interval (seconds from launch) during which the defense protects."""
    blend_sources: tuple[str, str] = ("", "")
    """Blended transitions (label ``blend``): names of the captured action whose end it
    leaves and of the one whose start it enters; ``("", "")`` for captured actions."""
    blend_seconds: float = 0.0
    """Blended transitions: length of the blend, seconds; 0 for captured actions."""

    @property
    def frame_count(self) -> int:
        """Frames spanned, ``end - start + 1``."""
        return self.end - self.start + 1


@dataclass(frozen=True)
class PoseNode:
    """A node of the action-level motion graph: a cluster of similar boundary poses."""

    name: str
    """Identifier, valid as a USD prim name (``n007``)."""
    centre: np.ndarray
    """``(J, 3)`` mean member pose, joint positions in the body frame, metres."""
    members: int
    """Number of action boundaries (starts and ends) in the cluster."""
    rms_radius: float
    """Largest RMS distance of a member pose from the centre, metres."""


@dataclass(frozen=True)
class Counter:
    """One row of the offense/defense table."""

    name: str
    """Identifier, valid as a USD prim name."""
    attacks: tuple[str, ...]
    """Names of the attack actions the row covers."""
    defenses: tuple[str, ...]
    """Names of the defense actions that counter them."""
    window: tuple[float, float]
    """Defense launch time minus attack launch time for which the defense works, seconds."""
    effectiveness: float
    """Share of the damage removed, in [0, 1]; 1 makes the attack miss."""
    source: str = "automatic"
    """``automatic`` (matched by height and direction) or ``expert`` (authored)."""


@dataclass
class MotionLibrary:
    """One performer's analysed capture: takes, actions, pose graph and counters."""

    name: str
    """Library name (prim name of the FightMotionLibrary)."""
    performer: str
    """Who performed the takes."""
    skeleton: Skeleton
    """The performer's skeleton."""
    joints: JointMap
    """Role joints of :attr:`skeleton`."""
    takes: list[Clip]
    """The captured motions, metres, Y up."""
    actions: list[Action]
    """Every segment."""
    nodes: list[PoseNode] = field(default_factory=list)
    """Pose nodes of the action-level motion graph."""
    counters: list[Counter] = field(default_factory=list)
    """The composed offense/defense table."""
    style_tags: tuple[str, ...] = ()
    """Free tags such as ``energetic``."""
    fps: float = 60.0
    """Frame rate of every take."""
    source: str = ""
    """Where the takes came from."""
    body_scale: float = 1.0
    """Size of the body the takes move relative to the performer's: the leg-length ratio of
    the production character they were retargeted onto (:mod:`usdfight.motion.retarget`),
    1.0 for a capture's own skeleton, unitless."""

    def action_index(self) -> dict[str, int]:
        """Map from action name to its index in :attr:`actions`."""
        return {action.name: i for i, action in enumerate(self.actions)}


@dataclass(frozen=True)
class Style:
    """An avatar's objective (paper Eq. 1-3, Table 1) and search settings."""

    name: str
    """Style name."""
    w_theta: float = 10.0
    """Weight of the squared facing angle to the opponent, per radian squared."""
    w_r: float = 10.0
    """Weight of the squared distance error to the opponent, per metre squared."""
    r_d: float = 0.8
    """Preferred distance to the opponent, metres."""
    w_orient: float = 0.0
    """Weight of the squared global heading error, per radian squared."""
    theta_d: float = 0.0
    """Desired global heading, radians."""
    w_l: float = 0.0
    """Weight of the squared distance to the next path checkpoint, per metre squared."""
    wd_plus_short: float = 1e5
    """Weight of damage given with short-range attacks."""
    wd_plus_long: float = 1e5
    """Weight of damage given with long-range attacks."""
    wd_minus: float = 1e5
    """Weight of damage received."""
    w_dur: float = 1.0
    """Control cost per second of action duration."""
    w_rep: float = 1.0
    """Control cost per use of the same action in the last 10 seconds."""
    depth: int = 3
    """Search depth in plies (the avatar's intelligence)."""
    temperature: float = 0.0
    """Selection temperature; 0 is deterministic min-max."""
    reaction_time: float = 0.2
    """Seconds before the avatar perceives what an opponent's newly launched action is (an
    attack coming, a defense up); 0 is the paper's perfect information. Trained boxers
    react in about 0.15 to 0.25 s (the range issue 14 gives; see the README for a study)."""


@dataclass(frozen=True)
class Fighter:
    """One avatar of a shot, as the solver sees it."""

    path: str
    """Prim path of the fighter's SkelRoot."""
    library: str
    """Key of its motion library (the library prim path)."""
    style: Style
    """Its objective and search settings."""
    team: str
    """Team name; fighters of one team never fight each other."""
    position: tuple[float, float]
    """Start position on the floor (x, z), metres."""
    heading: float
    """Start heading, radians (0 faces +Z)."""
    reaction_library: str = ""
    """Key of a library to take hit reactions from, ``""`` for its own."""
    opponents: tuple[str, ...] = ()
    """Prim paths of explicit opponents, empty for automatic."""
    path_points: np.ndarray | None = None
    """``(K, 2)`` checkpoints (x, z) in metres to follow, or ``None``."""
    body_radii: tuple[tuple[str, float], ...] = ()
    """Per body part capsule radius overrides ``(part, metres)`` (``fight:bodyParts`` and
    ``fight:bodyRadii``); parts not named keep the computed radius."""
    character: str = ""
    """Prim path of the production character (``fight:character``) the fighter is retargeted
    onto, ``""`` for none; its :attr:`library` and :attr:`reaction_library` are then the
    keys of the libraries retargeted onto it."""


@dataclass(frozen=True)
class Event:
    """Something that happened in a solved shot.

    For a ``block`` or a ``dodge`` the actor is the defender, the target the attacker and
    the action the defense; for a ``miss`` (an attack that reached nothing) the actor is the
    attacker, the target the fighter it aimed at, the action the attack, the damage 0 and
    the point where the striking segment was at the attack's hit time.
    """

    time: float
    """Seconds from the start of the shot."""
    kind: str
    """One of :data:`EVENT_KINDS`."""
    actor: str
    """Prim path of the fighter acting."""
    target: str = ""
    """Prim path of the fighter acted upon, ``""`` when none."""
    action: str = ""
    """Name of the action concerned."""
    damage: float = 0.0
    """Damage dealt (impact speed, m/s, scaled by counters)."""
    point: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Impact point in world space, metres (for a miss, where the effector was at the hit
    time)."""
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Effector velocity at impact, metres per second."""
    attack: str = ""
    """For a ``block`` or a ``dodge``: name of the attack it stopped (the attacker's action)."""
    effectiveness: float = 0.0
    """For a ``block`` or a ``dodge``: share of the strike's damage taken off (by the
    defense's counter row, the guard, or covering up in a hit reaction)."""


@dataclass(frozen=True)
class Beat:
    """A director's beat (a ``FightBeat`` prim): ``actor`` makes an ``event`` happen on
    ``target`` within ``frame ± tolerance``, or by ``by_frame``.

    Frames are shot frame indices (0 is the first solved frame), so the planner needs no
    time codes; :func:`usdfight.usd.shot.read_shot` converts. For a block or a dodge the
    actor is the defender (as in :class:`Event`). A ``launch`` beat with a label is a pin:
    that action starts on ``frame``.
    """

    path: str
    """Prim path of the FightBeat."""
    actor: str
    """Prim path of the fighter who makes the event happen."""
    target: str
    """Prim path of the fighter it happens to."""
    event: str
    """One of :data:`BEAT_EVENTS`."""
    label: str = ""
    """Label of the actor's action, ``""`` for any action of the kind."""
    frame: float = 0.0
    """Frame index the event should happen on."""
    tolerance: float = 12.0
    """Frames either side of :attr:`frame` that still meet the beat."""
    by_frame: float | None = None
    """When set, the beat is met by the event happening on frame 0 to this one (inclusive)."""
    required: bool = False
    """An unmet required beat makes ``solve`` exit with code 4 (its output written)."""

    @property
    def window(self) -> tuple[float, float]:
        """The frames (first, last, inclusive) in which the event meets the beat."""
        if self.by_frame is not None:
            return (0.0, float(self.by_frame))
        return (self.frame - self.tolerance, self.frame + self.tolerance)

    @property
    def pin(self) -> bool:
        """Whether the beat forces its action to start on :attr:`frame`."""
        return self.event == "launch" and bool(self.label) and self.by_frame is None


@dataclass(frozen=True)
class BeatOutcome:
    """Whether a beat was met in a solved bout, and when."""

    beat: Beat
    met: bool
    frame: float | None
    """Frame index of the event that met it, or of the nearest matching event outside the
    window (the nearest miss), ``None`` when nothing of the kind happened at all."""
    action: str = ""
    """Name of the action of that event."""

    @property
    def off_by(self) -> float | None:
        """Frames between :attr:`frame` and the beat's window (0 when met)."""
        if self.frame is None:
            return None
        first, last = self.beat.window
        return float(max(first - self.frame, self.frame - last, 0.0))

    def as_dict(self, start: float = 0.0) -> dict:
        """The ``--json`` line of the beat (frames as time codes from ``start``)."""
        beat = self.beat
        return {"beat": beat.path, "actor": beat.actor, "target": beat.target,
                "event": beat.event, "label": beat.label,
                "frame": None if beat.by_frame is not None else start + beat.frame,
                "tolerance": None if beat.by_frame is not None else beat.tolerance,
                "by_frame": None if beat.by_frame is None else start + beat.by_frame,
                "required": beat.required, "met": self.met,
                "happened": None if self.frame is None or not self.met else start + self.frame,
                "nearest_miss": None if self.frame is None or self.met else start + self.frame,
                "off_by_frames": self.off_by, "action": self.action}


@dataclass(frozen=True)
class Launch:
    """One action a fighter launched in a solved bout."""

    frame: int
    """Shot frame index (0 is the first frame of the solved range) at which it starts."""
    action: str
    """Name of the action."""
    library: str
    """Key of the library the action comes from."""
    forced: bool = False
    """True for a hit reaction the fighter did not choose."""


@dataclass(frozen=True)
class FighterSummary:
    """One fighter's figures over a solve: what ``usdfight solve --json`` prints per fighter
    and ``solve.usda`` records (:meth:`as_dict`).

    Strikes are counted from the events: a ``block`` or ``dodge`` event's actor is the
    defender, so the attacker's :attr:`attacks_blocked` and the defender's
    :attr:`blocks_made` count the same event. Damage is in the events' unit (impact speed,
    metres per second, scaled by counters).
    """

    actions_by_kind: dict[str, int]
    """Actions launched per kind (:data:`ACTION_KINDS`), chosen and forced, sorted by kind."""
    short_range_attacks: int
    """Attacks launched whose range is ``short``."""
    long_range_attacks: int
    """Attacks launched whose range is ``long``."""
    attacks_thrown: int
    """Attacks launched."""
    attacks_landed: int
    """The fighter's strikes that were hits."""
    attacks_blocked: int
    """The fighter's strikes an opponent blocked (by a defense, its guard or covering up)."""
    attacks_dodged: int
    """The fighter's strikes an opponent dodged."""
    attacks_missed: int
    """The fighter's strikes that reached nothing."""
    blocks_made: int
    """Strikes the fighter blocked."""
    dodges_made: int
    """Strikes the fighter dodged."""
    defenses_made: int
    """Defenses launched."""
    knockdowns: int
    """Knockdowns the fighter's hits caused."""
    damage_given: float
    """Damage of the fighter's hits plus what went through the guard of its blocked strikes
    (as the objective counts it)."""
    damage_taken: float
    """Damage of the hits it took plus what went through its own blocks."""
    median_distance_m: float
    """Median over the frames of the floor distance from its hips to the nearest
    opponent's, metres."""
    checkpoints_passed: int
    """Path checkpoints passed."""
    caught_at: float | None
    """Seconds from the start of the solve at which a chase it took part in ended with the
    catch, None when none did."""

    def as_dict(self) -> dict:
        """The figures as a plain dict, one key per field in field order (the ``--json`` form)."""
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        values["actions_by_kind"] = dict(self.actions_by_kind)
        return values

    @classmethod
    def from_dict(cls, values: dict) -> FighterSummary:
        """The summary :meth:`as_dict` gave (crowd work files store it as JSON)."""
        return cls(**{f.name: values[f.name] for f in fields(cls)})


@dataclass(frozen=True)
class EndState:
    """Where the planner left one fighter at the last frame of a bout, to continue from there.

    ``BoutResult.stats["end_states"]`` maps every fighter's prim path to one (a crowd solve
    produces one per planning window). Passed as ``initial_states`` of the next window's
    :func:`usdfight.plan.solve_bout`, which starts ON that last frame, it continues the action
    in progress, counts the recent launches against repetition and emits the pending events.
    Crowd work files and ``solve.usda`` store it as :meth:`to_json`. Times are seconds from
    the last frame.
    """

    action: str
    """Name of the action in progress."""
    library: str
    """Key of the library the action comes from."""
    elapsed: float
    """Seconds of the action played at the last frame."""
    frames_elapsed: float
    """The same in frames (not rounded)."""
    remaining: float
    """Seconds of the action left after the last frame (cut short when a hit interrupts
    it), zero or more."""
    position: tuple[float, float]
    """Hips floor position (x, z) at the last frame, metres."""
    heading: float
    """Heading at the last frame, radians (0 faces +Z)."""
    pending_hit: float | None = None
    """Seconds from the last frame to the impact of the fighter's attack, still unresolved;
    None when there is none."""
    target: str = ""
    """Prim path of the fighter that attack aims at, ``""`` when there is none."""
    forced: tuple[str, str] | None = None
    """(action name, library key) of the next action when it is forced (a hit reaction or
    a get-up), None when the fighter chooses it."""
    reacting: bool = False
    """Whether the action in progress is a forced reaction or get-up (no strike lands until
    it ends)."""
    covered: float | None = None
    """Seconds from the last frame during which the fighter still covers up after a hit
    reaction, None when it does not."""
    knocked_down: bool = False
    """Whether the action in progress is a knockdown."""
    checkpoint: int = 0
    """Index of the next path checkpoint."""
    damage_given: float = 0.0
    """Damage given so far, this bout plus the state it continued (as :attr:`Event.damage`)."""
    damage_taken: float = 0.0
    """Damage taken so far, likewise."""
    launches: tuple[tuple[str, str, float], ...] = ()
    """Launches of the last 10 s (the repetition window): (action name, library key,
    seconds from the last frame, zero or less), in time order."""
    pending_events: tuple[Event, ...] = ()
    """Events resolved in the bout that fall after its last frame, in time order, their
    :attr:`Event.time` in seconds from the last frame; the fighter is their actor."""

    def to_json(self) -> dict:
        """The state as plain JSON values (lists for tuples; pending events without their
        actor, the fighter the state belongs to)."""
        return {
            "action": self.action,
            "library": self.library,
            "elapsed": self.elapsed,
            "frames_elapsed": self.frames_elapsed,
            "remaining": self.remaining,
            "position": list(self.position),
            "heading": self.heading,
            "pending_hit": self.pending_hit,
            "target": self.target,
            "forced": None if self.forced is None else list(self.forced),
            "reacting": self.reacting,
            "covered": self.covered,
            "knocked_down": self.knocked_down,
            "checkpoint": self.checkpoint,
            "damage_given": self.damage_given,
            "damage_taken": self.damage_taken,
            "launches": [list(launch) for launch in self.launches],
            "pending_events": [{"time": e.time, "kind": e.kind, "target": e.target,
                                "action": e.action, "damage": e.damage,
                                "point": list(e.point), "velocity": list(e.velocity),
                                "attack": e.attack, "effectiveness": e.effectiveness}
                               for e in self.pending_events],
        }

    @classmethod
    def from_json(cls, values: dict, fighter: str) -> EndState:
        """The state :meth:`to_json` wrote for the fighter at prim path ``fighter``; the
        fields after :attr:`heading` may be absent (their defaults)."""
        forced = values.get("forced")
        pending = values.get("pending_hit")
        covered = values.get("covered")
        return cls(
            action=values["action"],
            library=values["library"],
            elapsed=float(values["elapsed"]),
            frames_elapsed=float(values["frames_elapsed"]),
            remaining=float(values["remaining"]),
            position=(float(values["position"][0]), float(values["position"][1])),
            heading=float(values["heading"]),
            pending_hit=None if pending is None else float(pending),
            target=values.get("target") or "",
            forced=None if not forced else (forced[0], forced[1]),
            reacting=bool(values.get("reacting", False)),
            covered=None if covered is None else float(covered),
            knocked_down=bool(values.get("knocked_down", False)),
            checkpoint=int(values.get("checkpoint", 0)),
            damage_given=float(values.get("damage_given", 0.0)),
            damage_taken=float(values.get("damage_taken", 0.0)),
            launches=tuple((name, library, float(time))
                           for name, library, time in values.get("launches", ())),
            pending_events=tuple(
                Event(time=float(e["time"]), kind=e["kind"], actor=fighter, target=e["target"],
                      action=e["action"], damage=float(e["damage"]), point=tuple(e["point"]),
                      velocity=tuple(e["velocity"]), attack=e.get("attack", ""),
                      effectiveness=float(e.get("effectiveness", 0.0)))
                for e in values.get("pending_events", ())),
        )


@dataclass(eq=False)
class FighterMotion:
    """The solved motion of one fighter: what the output writers and physics consume."""

    fighter: str
    """Prim path of the fighter's SkelRoot."""
    skeleton: Skeleton
    """The skeleton the arrays index (the fighter's library skeleton)."""
    joints: JointMap
    """Role joints of :attr:`skeleton`."""
    lrot: np.ndarray
    """``(F, J, 4)`` local joint rotations per shot frame, unit quaternions (x, y, z, w)."""
    lpos: np.ndarray
    """``(F, J, 3)`` local joint translations per shot frame, metres, Y up; the root's is its
    world position."""
    team: str = ""
    """The fighter's team."""
    launches: list[Launch] = field(default_factory=list)
    """Every action launched, in time order."""
    summary: FighterSummary | None = None
    """The planner's figures for the fighter; None for motion the planner did not make (a
    crowd fighter with no one to fight for the whole shot)."""

    def summary_dict(self) -> dict:
        """:meth:`FighterSummary.as_dict` of :attr:`summary`, ``{}`` without one."""
        return {} if self.summary is None else self.summary.as_dict()


@dataclass(eq=False)
class BoutResult:
    """Everything a solve produces before it is written: motions, events and statistics."""

    motions: list[FighterMotion]
    """One per fighter, in the shot's fighter order."""
    events: list[Event]
    """Every event, sorted by time then actor."""
    fps: float
    """Frames per second of the motions."""
    stats: dict = field(default_factory=dict)
    """Search statistics (decisions, nodes, leaves, share pruned)."""
    beats: list[BeatOutcome] = field(default_factory=list)
    """Per director's beat of the bout, whether and when it was met (frames from its start)."""


@dataclass(frozen=True)
class FighterRig:
    """Where a fighter's animation goes in the shot's prim hierarchy."""

    skel_root: str
    """Prim path of the fighter's SkelRoot."""
    skeleton: str
    """Prim path of the first Skeleton under it, ``""`` when it has none."""
    joints: tuple[str, ...]
    """That Skeleton's joint tokens (empty when none)."""
    skel_root_to_world: np.ndarray
    """``(4, 4)`` row-vector local-to-world matrix of the SkelRoot at the first frame, stage
    units."""
    skeleton_to_world: np.ndarray
    """``(4, 4)`` the same for the Skeleton (equal to the SkelRoot's when none)."""
    character: str = ""
    """Prim path of the fighter's production character (:class:`Character`), ``""`` for none."""


@dataclass(frozen=True, eq=False)
class Character:
    """A production character read from a stage: its Skeleton as core arrays, where it lives
    and how its joints were matched to a fighter's capture."""

    path: str
    """Prim path of the character (the target of ``fight:character``)."""
    skeleton_path: str
    """Prim path of its Skeleton (below :attr:`path`)."""
    tokens: tuple[str, ...]
    """The Skeleton's joint tokens, in its order."""
    skeleton: Skeleton
    """Joint names (the tokens' last elements), parents and rest local offsets, metres, Y up,
    in the space of the character prim's parent."""
    rest_lrot: np.ndarray
    """``(J, 4)`` rest local rotations (the rig's joint orients and rest pose), x y z w."""
    skeleton_to_parent: np.ndarray
    """``(4, 4)`` row-vector matrix from the Skeleton's space to the character prim's parent
    space, stage units (what placing the character under a SkelRoot puts below it)."""
    meshes: tuple[str, ...] = ()
    """Prim paths of the meshes bound to the Skeleton."""


@dataclass
class ShotSetup:
    """Everything a solve needs from a shot stage, as plain records
    (:func:`usdfight.usd.shot.read_shot` reads one)."""

    path: str
    """The shot file."""
    fighters: list[Fighter]
    """The fighters in a stable order (prim paths sorted, or the FightShot's ``fight:fighters``;
    :mod:`usdfight.usd.shot`)."""
    libraries: dict[str, MotionLibrary]
    """Motion libraries by library prim path (including reaction libraries)."""
    styles: dict[str, Style]
    """The fighters' styles by style prim path."""
    start: float
    """First time code to solve."""
    end: float
    """Last time code to solve, inclusive."""
    time_codes_per_second: float
    """The stage's timeCodesPerSecond, which is also the solve's frame rate."""
    frames_per_second: float
    """The stage's framesPerSecond (playback rate authored on the output)."""
    up_axis: str
    """The stage's upAxis, ``"Y"`` or ``"Z"``."""
    metres_per_unit: float
    """The stage's metersPerUnit."""
    seed: int
    """Seed of every random choice."""
    default_prim: str = ""
    """Name of the stage's default prim, ``""`` when none."""
    shot_prim: str = ""
    """Path of the FightShot prim, ``""`` when the shot has none."""
    settings: dict = field(default_factory=dict)
    """The FightShot's other settings (``grouping_radius`` metres, ``regroup_interval``
    seconds, ``workers``)."""
    rigs: dict[str, FighterRig] = field(default_factory=dict)
    """Per fighter prim path, where its animation is written."""
    input_files: tuple[str, ...] = ()
    """Absolute paths of every layer file the composed shot uses (never to be written)."""
    input_hash: str = ""
    """SHA-256 over the contents of :attr:`input_files` (not their paths), hex."""
    characters: dict = field(default_factory=dict)
    """Production characters (:class:`Character`) by prim path, those fighters are bound to."""
    beats: tuple[Beat, ...] = ()
    """The shot's FightBeat prims (frames as indices from :attr:`start`), by prim path."""

    @property
    def frame_count(self) -> int:
        """Frames in the solved range, one per time code."""
        return round(self.end - self.start) + 1

    @property
    def fps(self) -> float:
        """Frames per second of the solve (the stage's timeCodesPerSecond)."""
        return self.time_codes_per_second

    def time_codes(self) -> np.ndarray:
        """``(F,)`` time codes of the solved frames."""
        return self.start + np.arange(self.frame_count, dtype=float)


@dataclass(eq=False)
class SolvedFighter:
    """One fighter of a solved shot as UsdSkel composes it: world joints, its capsule body and
    the labels of the actions it may launch."""

    path: str
    """Prim path of the fighter's SkelRoot (matches :attr:`Event.actor` / ``target``)."""
    team: str
    """Team name; every fighter of a team gets the team's colour."""
    gpos: np.ndarray
    """``(F, J, 3)`` world joint positions per frame, metres, Y up."""
    capsule_joints: np.ndarray
    """``(C, 2)`` int joint indices of each capsule's two ends (equal for a sphere)."""
    capsule_radii: np.ndarray
    """``(C,)`` capsule radii, metres."""
    head: int = -1
    """Joint index above which the overlay label sits; ``-1`` uses the highest joint."""
    capsule_t: np.ndarray | None = None
    """``(C, 2)`` where each capsule's axis starts and ends along its joint pair (0 at the
    first joint, 1 at the second; the physics body model runs heads and fists past their
    joints); ``None`` means ``(0, 1)``, joint to joint."""

    action_labels: dict[str, str] = field(default_factory=dict)
    """Label of each action name the fighter may launch (``a0042`` -> ``jab``), for the overlay;
    names missing here are shown as they are."""
    joint_tokens: tuple[str, ...] = ()
    """The Skeleton's joint tokens, in the order of the joint axis (empty when built from
    arrays without them)."""
    parents: np.ndarray | None = None
    """``(J,)`` int parent index of each joint, -1 for roots (``None`` when not read)."""
    lrot: np.ndarray | None = None
    """``(F, J, 4)`` local joint rotations ``xyzw`` per frame as UsdSkel composes them (read
    on request: ``read_solved(..., local_rotations=True)``), else ``None``."""

    def __post_init__(self) -> None:
        self.gpos = np.asarray(self.gpos, dtype=float)
        self.capsule_joints = np.asarray(self.capsule_joints, dtype=np.int64).reshape(-1, 2)
        self.capsule_radii = np.asarray(self.capsule_radii, dtype=float).reshape(-1)
        if self.capsule_t is None:
            self.capsule_t = np.tile([0.0, 1.0], (self.capsule_joints.shape[0], 1))
        self.capsule_t = np.asarray(self.capsule_t, dtype=float).reshape(-1, 2)

    def capsule_ends(self, frame: int) -> tuple[np.ndarray, np.ndarray]:
        """``(C, 3)`` start and end points of every capsule axis at frame index ``frame``, metres."""
        first = self.gpos[frame][self.capsule_joints[:, 0]]
        second = self.gpos[frame][self.capsule_joints[:, 1]]
        start = first + self.capsule_t[:, :1] * (second - first)
        end = first + self.capsule_t[:, 1:] * (second - first)
        return start, end

    @property
    def name(self) -> str:
        """The last element of :attr:`path` (``/World/Red1`` -> ``Red1``)."""
        return self.path.rstrip("/").rsplit("/", 1)[-1]


@dataclass(eq=False)
class SolvedCamera:
    """A camera per frame: where it is, what it looks at, which way is up, and its lens."""

    position: np.ndarray
    """``(F, 3)`` eye positions, metres, Y up."""
    target: np.ndarray
    """``(F, 3)`` points looked at, metres, Y up."""
    up: np.ndarray
    """``(F, 3)`` up vectors (need not be orthogonal to the view direction)."""
    fov_deg: np.ndarray
    """``(F,)`` vertical field of view, degrees."""
    name: str = "auto"
    """Where it came from: ``auto`` or the UsdGeom.Camera prim path."""

    def __post_init__(self) -> None:
        self.position = np.asarray(self.position, dtype=float).reshape(-1, 3)
        self.target = np.asarray(self.target, dtype=float).reshape(-1, 3)
        self.up = np.asarray(self.up, dtype=float).reshape(-1, 3)
        self.fov_deg = np.asarray(self.fov_deg, dtype=float).reshape(-1)


@dataclass(eq=False)
class SolvedShot:
    """A solved shot read back (:func:`usdfight.usd.solved.read_solved`), or built from arrays:
    what the preview renders and the benchmarks measure. Metres, Y up, seconds."""

    name: str
    """Shot name for headers and titles (the solved file's stem)."""
    time_codes: np.ndarray
    """``(F,)`` stage time code of each frame (``1001.0, 1002.0, ...``)."""
    fps: float
    """Frames per second (the stage's timeCodesPerSecond)."""
    fighters: list[SolvedFighter]
    """Every fighter, in the shot's order."""
    events: list[Event] = field(default_factory=list)
    """Every event; :attr:`Event.time` is seconds from the first frame."""
    camera: SolvedCamera | None = None
    """A stage camera to render through, or ``None`` for the automatic one."""

    def __post_init__(self) -> None:
        self.time_codes = np.asarray(self.time_codes, dtype=float).reshape(-1)

    @property
    def frame_count(self) -> int:
        """Number of frames F."""
        return int(self.time_codes.shape[0])

    def teams(self) -> list[str]:
        """Team names in order of first appearance."""
        return list(dict.fromkeys(fighter.team for fighter in self.fighters))

    def frame_seconds(self) -> np.ndarray:
        """``(F,)`` seconds of each frame from the first, ``(tc - tc[0]) / fps``."""
        return (self.time_codes - self.time_codes[0]) / self.fps
