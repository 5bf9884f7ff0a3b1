"""Submit a usdfight crowd solve to OpenCue from the tasks.json of ``usdfight plan-tasks``.

One OpenCue job holds one layer per planning window, whose frames are the window's shards
(frame N runs ``usdfight solve SHOT -o OUT --task wKKKKsN``, OpenCue's ``#IFRAME#`` token
giving N), each window layer waiting for the one before (``LAYER_ON_LAYER``), and a last
``assemble`` layer. The job is described in OpenCue's job-spec XML (cjsl 1.14), built here in
pure Python; only ``--submit`` imports ``opencue`` (pycue) and launches it::

    usdfight plan-tasks stages/crowd/brawl.usda -o farm/tasks.json --shards 8
    python examples/opencue_submit.py farm/tasks.json --show fight --shot brawl -o farm/job.xml
    python examples/opencue_submit.py farm/tasks.json --show fight --shot brawl --submit

Every render host needs usdfight installed and the shot, libraries and work folder on
shared storage at the same paths.
"""

from __future__ import annotations

import argparse
import getpass
import itertools
import json
import shlex
import sys
from pathlib import Path
from xml.etree import ElementTree

FRAME_TOKEN = "#IFRAME#"
"""OpenCue replaces this in a layer's command with the frame number (here the shard)."""
SPEC_DOCTYPE = ('<!DOCTYPE spec PUBLIC "SPI Cue Specification Language" '
                '"http://localhost:8080/spcue/dtd/cjsl-1.14.dtd">')


def load_tasks(path: str | Path) -> dict:
    """The tasks.json document of ``usdfight plan-tasks``."""
    return json.loads(Path(path).read_text())


def window_layers(tasks: dict) -> list[dict]:
    """One entry per window: its layer name, shard frame range and command template."""
    by_window: dict[int, list[dict]] = {}
    for task in tasks["tasks"]:
        if task["kind"] == "solve":
            by_window.setdefault(task["window"], []).append(task)
    layers = []
    for window in sorted(by_window):
        shards = sorted(by_window[window], key=lambda t: t["shard"])
        command = list(shards[0]["command"])
        command[command.index("--task") + 1] = f"w{window:04d}s{FRAME_TOKEN}"
        layers.append({"name": f"w{window:04d}", "range": f"0-{len(shards) - 1}",
                       "command": command})
    return layers


def _text(parent: ElementTree.Element, tag: str, value: str) -> ElementTree.Element:
    child = ElementTree.SubElement(parent, tag)
    child.text = value
    return child


def job_spec(tasks: dict, show: str, shot: str, user: str, job_name: str | None = None,
             cores: int = 1, memory_gb: int = 4, priority: int = 100,
             max_retries: int = 2, service: str = "shell") -> str:
    """The OpenCue job-spec XML of a task plan (one layer per window, then assemble)."""
    job_name = job_name or f"{show}-{shot}-usdfight"
    spec = ElementTree.Element("spec")
    _text(spec, "show", show)
    _text(spec, "shot", shot)
    _text(spec, "user", user)
    job = ElementTree.SubElement(spec, "job", name=job_name)
    _text(job, "paused", "False")
    _text(job, "priority", str(priority))
    _text(job, "maxretries", str(max_retries))
    layers_element = ElementTree.SubElement(job, "layers")
    layers = window_layers(tasks)
    assemble = next(task for task in tasks["tasks"] if task["kind"] == "assemble")
    layers.append({"name": "assemble", "range": "0", "command": assemble["command"],
                   "type": "Util"})
    for layer in layers:
        element = ElementTree.SubElement(layers_element, "layer", name=layer["name"],
                                         type=layer.get("type", "Render"))
        _text(element, "cmd", shlex.join(layer["command"]))
        _text(element, "range", layer["range"])
        _text(element, "chunk", "1")
        _text(element, "cores", str(cores))
        _text(element, "memory", f"{memory_gb}g")
        services = ElementTree.SubElement(element, "services")
        _text(services, "service", service)
    depends = ElementTree.SubElement(spec, "depends")
    for before, after in itertools.pairwise(layers):
        depend = ElementTree.SubElement(depends, "depend", type="LAYER_ON_LAYER",
                                        anyframe="False")
        _text(depend, "depjob", job_name)
        _text(depend, "deplayer", after["name"])
        _text(depend, "onjob", job_name)
        _text(depend, "onlayer", before["name"])
    ElementTree.indent(spec)
    body = ElementTree.tostring(spec, encoding="unicode")
    return f'<?xml version="1.0"?>\n{SPEC_DOCTYPE}\n{body}\n'


def main(argv: list[str] | None = None) -> int:
    """Write the job spec (``-o``) and/or launch it (``--submit``)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("tasks", type=Path, help="tasks.json of usdfight plan-tasks")
    parser.add_argument("--show", required=True)
    parser.add_argument("--shot", required=True)
    parser.add_argument("--user", default=getpass.getuser())
    parser.add_argument("--cores", type=int, default=1, help="cores per task")
    parser.add_argument("--memory-gb", type=int, default=4, help="memory per task, GB")
    parser.add_argument("-o", "--output", type=Path, help="write the job spec XML here")
    parser.add_argument("--submit", action="store_true", help="launch it with pycue")
    args = parser.parse_args(argv)
    spec = job_spec(load_tasks(args.tasks), args.show, args.shot, args.user,
                    cores=args.cores, memory_gb=args.memory_gb)
    if args.output:
        args.output.write_text(spec)
    if args.submit:
        import opencue  # only here: the description above needs no OpenCue install

        jobs = opencue.api.launchSpec(spec)
        print(f"submitted {', '.join(str(job) for job in jobs)}")
    elif not args.output:
        sys.stdout.write(spec)
    return 0


if __name__ == "__main__":
    sys.exit(main())
