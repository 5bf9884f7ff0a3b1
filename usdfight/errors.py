"""One error hierarchy for usdfight, each class named for what happened.

The command line turns a :class:`UsdFightError` into one line on stderr and an exit code
(see :mod:`usdfight.cli`); anything else is an internal error. Messages name the file, line
or prim at fault and say what to do about it.
"""

from __future__ import annotations


class UsdFightError(Exception):
    """Base of every error this package raises on purpose."""

    exit_code = 2


class BadInput(UsdFightError):
    """An input file, stage or argument cannot be used as given."""


class BadUsage(BadInput):
    """The command line itself is wrong (an option value, a missing argument)."""


class UnreadableFile(BadInput):
    """A file is missing, not readable, or not the format its name claims."""


class MalformedBvh(BadInput):
    """A BVH file breaks the format; the message names the line."""


class MalformedStage(BadInput):
    """A USD stage is readable but its fight data is inconsistent; the message names the prim."""


class SchemasNotRegistered(BadInput):
    """The usdFight schema plugin is not registered in this process."""


class JointsNotFound(BadInput):
    """A skeleton lacks the feet, hands, head or hips the analysis needs."""


class EmptyLibrary(BadInput):
    """A motion library lacks what the solver needs (attacks, reactions, a way out of a pose)."""


class SearchTooLarge(BadInput):
    """A requested search depth or projected tree size is beyond the documented budget."""


class MissingExtra(BadInput):
    """An optional feature needs a package extra that is not installed."""


class WriteFailed(UsdFightError):
    """A result or work file could not be written (no space, permission denied, a read-only
    mount, a parent that is a file); the message names the path and the system's error."""


class FolderLocked(UsdFightError):
    """Another solve holds the output folder's lock; the message names its host and process."""


class InputsChanged(BadInput):
    """A library, style, shot or setting changed since the farm plan or the work folder was
    made; the message names what changed."""


class WorkersKeptDying(UsdFightError):
    """A crowd worker died on every try of one group (signal 9 is most often the
    out-of-memory killer); finished windows are kept for ``--resume``."""

    exit_code = 5


class Terminated(KeyboardInterrupt):
    """The process received SIGTERM (preemption, a farm stopping the job): raised by the
    command line's handler so every pool, lock and temporary file is cleaned up on the way
    out (exit 143)."""


class RequiredBeatsNotMet(UsdFightError):
    """A solve wrote its output, but a ``required`` director's beat was not met (exit 4);
    the message names every such beat."""

    exit_code = 4
