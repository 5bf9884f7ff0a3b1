"""Submit a usdfight crowd solve to AWS Thinkbox Deadline from the tasks.json of
``usdfight plan-tasks``.

One Deadline job per planning window, on the stock ``CommandLine`` plugin, whose frames are
the window's shards (frame N runs ``usdfight solve SHOT -o OUT --task wKKKKsN``: Deadline
replaces ``<STARTFRAME>`` with N, chunk size 1), then an ``assemble`` job. The jobs are
submitted together with ``deadlinecommand -SubmitMultipleJobs -dependent``, which makes each
job wait for the one before it. The job and plugin info files are built in pure Python;
only ``--submit`` runs ``deadlinecommand``::

    usdfight plan-tasks stages/crowd/brawl.usda -o farm/tasks.json --shards 8
    python examples/deadline_submit.py farm/tasks.json --folder farm/deadline
    python examples/deadline_submit.py farm/tasks.json --folder farm/deadline --submit

Every Worker needs usdfight on its PATH (or give ``--executable``) and the shot, libraries
and work folder on shared storage at the same paths.
"""

from __future__ import annotations

import argparse
import json
import shlex
import subprocess
import sys
from pathlib import Path

FRAME_TOKEN = "<STARTFRAME>"
"""Deadline's CommandLine plugin replaces this in the arguments with the task's frame."""


def load_tasks(path: str | Path) -> dict:
    """The tasks.json document of ``usdfight plan-tasks``."""
    return json.loads(Path(path).read_text())


def jobs(tasks: dict, batch_name: str, executable: str = "usdfight", pool: str = "",
         group: str = "", priority: int = 50) -> list[tuple[dict, dict]]:
    """``(job info, plugin info)`` per Deadline job, in submission (dependency) order."""
    by_window: dict[int, list[dict]] = {}
    for task in tasks["tasks"]:
        if task["kind"] == "solve":
            by_window.setdefault(task["window"], []).append(task)
    common = {"Plugin": "CommandLine", "BatchName": batch_name, "ChunkSize": "1",
              "Priority": str(priority)}
    if pool:
        common["Pool"] = pool
    if group:
        common["Group"] = group
    out = []
    for window in sorted(by_window):
        shards = sorted(by_window[window], key=lambda t: t["shard"])
        command = list(shards[0]["command"])
        command[command.index("--task") + 1] = f"w{window:04d}s{FRAME_TOKEN}"
        job_info = dict(common, Name=f"{batch_name} window {window:04d}",
                        Frames=f"0-{len(shards) - 1}")
        out.append((job_info, _plugin_info(command, executable)))
    assemble = next(task for task in tasks["tasks"] if task["kind"] == "assemble")
    out.append((dict(common, Name=f"{batch_name} assemble", Frames="0"),
                _plugin_info(assemble["command"], executable)))
    return out


def _plugin_info(command: list[str], executable: str) -> dict:
    """CommandLine plugin info: the executable and its argument string."""
    arguments = shlex.join(command[1:]).replace(shlex.quote(FRAME_TOKEN), FRAME_TOKEN)
    return {"Executable": executable, "Arguments": arguments, "Shell": "default",
            "ShellExecute": "False"}


def info_text(values: dict) -> str:
    """A Deadline info file: ``Key=Value`` lines."""
    return "".join(f"{key}={value}\n" for key, value in values.items())


def write_job_files(job_list: list[tuple[dict, dict]], folder: str | Path) -> list[tuple[Path, Path]]:
    """Write ``jobNN_info.job`` and ``jobNN_plugin.job`` per job into ``folder``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    files = []
    for n, (job_info, plugin_info) in enumerate(job_list):
        job_file, plugin_file = folder / f"job{n:03d}_info.job", folder / f"job{n:03d}_plugin.job"
        job_file.write_text(info_text(job_info))
        plugin_file.write_text(info_text(plugin_info))
        files.append((job_file, plugin_file))
    return files


def submit_command(files: list[tuple[Path, Path]], deadlinecommand: str = "deadlinecommand") -> list[str]:
    """The ``deadlinecommand`` argv submitting the jobs as a dependent chain."""
    argv = [deadlinecommand, "-SubmitMultipleJobs", "-dependent"]
    for job_file, plugin_file in files:
        argv += ["-job", str(job_file), str(plugin_file)]
    return argv


def main(argv: list[str] | None = None) -> int:
    """Write the job files and print (or run, with ``--submit``) the submission."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("tasks", type=Path, help="tasks.json of usdfight plan-tasks")
    parser.add_argument("--folder", type=Path, required=True, help="where the job files go")
    parser.add_argument("--batch-name", help="Deadline batch name (default: the shot's name)")
    parser.add_argument("--executable", default="usdfight")
    parser.add_argument("--pool", default="")
    parser.add_argument("--group", default="")
    parser.add_argument("--submit", action="store_true", help="run deadlinecommand")
    args = parser.parse_args(argv)
    tasks = load_tasks(args.tasks)
    batch = args.batch_name or Path(tasks["shot"]).stem
    files = write_job_files(jobs(tasks, batch, args.executable, args.pool, args.group),
                            args.folder)
    command = submit_command(files)
    if args.submit:
        return subprocess.run(command, check=False).returncode
    print(shlex.join(command))
    return 0


if __name__ == "__main__":
    sys.exit(main())
