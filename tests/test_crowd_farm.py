"""Farm tasks: the task graph, tasks run one by one, assembly, and the OpenCue and Deadline
job descriptions built from tasks.json (without either package installed)."""

from __future__ import annotations

import importlib.util
import json
import shlex
from xml.etree import ElementTree

import pytest
from conftest import REPO
from test_crowd_solve import SETTINGS, _same, brawl, tiny_library, walk_in_solver

from usdfight.crowd.solve import WorkFolder, solve_crowd
from usdfight.crowd.tasks import assemble_tasks, parse_task_id, plan_tasks, run_task
from usdfight.errors import BadInput, BadUsage

LIBRARIES = {"/Libraries/tiny": tiny_library()}


def _example(name: str):
    spec = importlib.util.spec_from_file_location(name, REPO / "examples" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _plan(tmp_path, shards: int = 2) -> dict:
    output = str(tmp_path / "out" / "brawl_solved.usda")
    document = plan_tasks(brawl(), LIBRARIES, SETTINGS, shards, "/shots/brawl.usda", output,
                          ["--seed", "5"])
    WorkFolder(document["work_dir"], document["fingerprint"], document["fingerprint_parts"]).start(
        fresh=True, extra={"shards": shards})
    return document


def test_the_task_graph_chains_windows_and_ends_with_assemble(tmp_path):
    document = _plan(tmp_path, shards=2)
    solve = [t for t in document["tasks"] if t["kind"] == "solve"]
    assert [t["id"] for t in solve[:4]] == ["w0000s00", "w0000s01", "w0001s00", "w0001s01"]
    assert len(solve) == 2 * len(document["windows"]) == 8
    assert solve[0]["depends_on"] == [] and solve[2]["depends_on"] == ["w0000s00", "w0000s01"]
    assert solve[0]["command"][:5] == ["usdfight", "solve", "/shots/brawl.usda", "-o",
                                       document["output"]]
    assert solve[0]["command"][-4:] == ["--seed", "5", "--task", "w0000s00"]
    # Window 0's groups are known and dealt to the shards; later ones form as they run.
    dealt = [tuple(g) for t in solve[:2] for g in t["groups"]]
    assert sorted(m for g in dealt for m in g) == sorted(f.path for f in brawl())
    assert solve[2]["groups"] is None
    assemble = document["tasks"][-1]
    assert assemble["kind"] == "assemble" and assemble["depends_on"] == ["w0003s00", "w0003s01"]


def test_tasks_run_one_by_one_assemble_to_the_local_solve(tmp_path):
    document = _plan(tmp_path, shards=3)
    for task in document["tasks"][:-1]:
        run_task(task["id"], brawl(), LIBRARIES, SETTINGS, document["work_dir"],
                 solver=walk_in_solver)
    farm = assemble_tasks(brawl(), LIBRARIES, SETTINGS, document["work_dir"], shards=3)
    _same(farm, solve_crowd(brawl(), LIBRARIES, SETTINGS, solver=walk_in_solver))


def test_a_task_before_its_window_is_ready_names_what_to_run_first(tmp_path):
    document = _plan(tmp_path)
    with pytest.raises(BadInput, match="window 0 is not finished.*w0000s00"):
        run_task("w0001s00", brawl(), LIBRARIES, SETTINGS, document["work_dir"],
                 solver=walk_in_solver)


def test_a_task_id_is_checked():
    assert parse_task_id("w0003s01") == (3, 1) == parse_task_id("w0003s1")
    with pytest.raises(BadUsage, match="--task 'shard3'"):
        parse_task_id("shard3")


def test_opencue_job_spec_has_a_layer_per_window_chained_then_assemble(tmp_path):
    opencue = _example("opencue_submit")
    document = _plan(tmp_path, shards=2)
    spec = opencue.job_spec(document, show="fight", shot="brawl", user="artist")
    root = ElementTree.fromstring(spec.split("\n", 2)[2])
    layers = root.findall("./job/layers/layer")
    assert [layer.get("name") for layer in layers] == ["w0000", "w0001", "w0002", "w0003",
                                                       "assemble"]
    assert all(layer.findtext("range") == "0-1" for layer in layers[:-1])
    command = shlex.split(layers[1].findtext("cmd"))
    task = command[command.index("--task") + 1]
    assert parse_task_id(task.replace("#IFRAME#", "1")) == (1, 1)
    depends = [(d.findtext("onlayer"), d.findtext("deplayer"))
               for d in root.findall("./depends/depend")]
    assert depends == [("w0000", "w0001"), ("w0001", "w0002"), ("w0002", "w0003"),
                       ("w0003", "assemble")]
    assert all(d.get("type") == "LAYER_ON_LAYER" for d in root.findall("./depends/depend"))


def test_deadline_jobs_are_one_per_window_and_submitted_as_a_dependent_chain(tmp_path):
    deadline = _example("deadline_submit")
    document = _plan(tmp_path, shards=2)
    job_list = deadline.jobs(document, "brawl")
    assert [info["Frames"] for info, _ in job_list] == ["0-1"] * 4 + ["0"]
    assert all(info["Plugin"] == "CommandLine" for info, _ in job_list)
    arguments = shlex.split(job_list[2][1]["Arguments"])
    task = arguments[arguments.index("--task") + 1]
    assert parse_task_id(task.replace("<STARTFRAME>", "0")) == (2, 0)
    assert job_list[-1][1]["Arguments"].startswith("assemble ")
    files = deadline.write_job_files(job_list, tmp_path / "deadline")
    command = deadline.submit_command(files)
    assert command[:3] == ["deadlinecommand", "-SubmitMultipleJobs", "-dependent"]
    assert command.count("-job") == 5
    assert (tmp_path / "deadline" / "job000_info.job").read_text().startswith("Plugin=CommandLine")


def test_the_submission_scripts_do_not_need_the_farm_packages():
    for name in ("opencue_submit", "deadline_submit"):
        text = (REPO / "examples" / f"{name}.py").read_text()
        top_level = [line for line in text.splitlines() if line.startswith(("import ", "from "))]
        assert not any("opencue" in line or "Deadline" in line for line in top_level)
    json.dumps(_example("opencue_submit").window_layers({"tasks": []}))


def test_a_local_resume_finishes_a_half_done_farm_solve(tmp_path):
    document = _plan(tmp_path, shards=2)
    for task in document["tasks"][:2]:  # window 0 only
        run_task(task["id"], brawl(), LIBRARIES, SETTINGS, document["work_dir"],
                 solver=walk_in_solver)
    resumed = []
    finished = solve_crowd(brawl(), LIBRARIES, SETTINGS, solver=walk_in_solver,
                           work_dir=document["work_dir"], resume=True,
                           progress=lambda p: resumed.append(p.resumed))
    assert resumed == [True, False, False, False]
    _same(finished, solve_crowd(brawl(), LIBRARIES, SETTINGS, solver=walk_in_solver))
