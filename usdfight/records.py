"""The nouns of usdfight as small dataclasses over numpy arrays.

These records are what the core (analysis, plan, physics, crowd) works on and what
:mod:`usdfight.usd` reads from and writes to stages. They never hold a ``pxr`` object, so
they pickle to worker processes. Vocabulary strings follow ``DESIGN.md``.

Body frame: origin on the floor under the hips at the action's first frame, x to the
performer's left, y up, z forward (the facing direction, horizontal).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from usdfight.motion.skeleton import Clip, Skeleton

ACTION_KINDS = ("attack", "defense", "transition", "reaction", "idle", "unknown")
ATTACK_LABELS = ("jab", "straight", "hook", "uppercut", "frontKick", "roundKick")
DEFENSE_LABELS = ("parry", "block", "duck", "swayBack", "slipLeft", "slipRight")
TRANSITION_LABELS = ("guard", "stepForward", "stepBack", "stepLeft", "stepRight", "turnLeft",
                     "turnRight", "run", "stop")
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
EVENT_KINDS = ("launch", "hit", "block", "dodge", "miss", "knockdown", "caught")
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
    attack coming, a defense up); 0 is the paper's perfect information."""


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
    summary: dict = field(default_factory=dict)
    """Per-fighter figures (actions by kind, landed, blocked, dodged, damage, distance)."""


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
