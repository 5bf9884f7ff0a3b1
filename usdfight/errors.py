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


class RequiredBeatsNotMet(UsdFightError):
    """A solve wrote its output, but a ``required`` director's beat was not met (exit 4);
    the message names every such beat."""

    exit_code = 4
