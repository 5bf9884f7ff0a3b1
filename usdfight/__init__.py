"""usdfight: crowd fight shots from singly captured motions, as USD.

Importing the package registers the ``usdFight`` schema plugin with USD (see
:mod:`usdfight.usd.schemas`), so stages opened afterwards know the Fight* types. Before
``pxr`` is loaded this only appends the plugin folder to ``PXR_PLUGINPATH_NAME`` (pxr is not
imported); once ``pxr`` is loaded it registers the folder with ``Plug.Registry``.

The Python API (:mod:`usdfight.api`) is re-exported here: ``usdfight.solve_shot(...)``,
``usdfight.ingest(...)``, ``usdfight.validate(...)``, ``usdfight.export(...)`` and the farm
calls. Its ``preview`` and ``synth`` are called as ``usdfight.api.preview`` and
``usdfight.api.synth``: ``usdfight.preview`` and ``usdfight.synth`` are the packages that
render and that make sample performers.
"""

__version__ = "0.1.0"

from usdfight.usd.schemas import register as _register_schemas

_register_schemas()

from usdfight import api  # after the plugin is registered
from usdfight.api import (
    IngestResult,
    Progress,
    SolveResult,
    ValidationReport,
    assemble,
    export,
    ingest,
    inspect_stage,
    plan_shot,
    plan_tasks,
    read_shot,
    solve_command,
    solve_shot,
    solve_task,
    validate,
    write_solved,
)

__all__ = ["IngestResult", "Progress", "SolveResult", "ValidationReport", "api", "assemble",
           "export", "ingest", "inspect_stage", "plan_shot", "plan_tasks", "read_shot",
           "solve_command", "solve_shot", "solve_task", "validate", "write_solved"]
