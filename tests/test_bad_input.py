"""Bad input never crashes and never writes a wrong sample (issue 11, items 1 and 2).

Every case runs the real CLI as a subprocess: exit code 2, exactly one ``error:`` line
on stderr naming the field or the file, no traceback, nothing written. Output-path
errors are also shown to fail before any render starts, by calling the API with the
renderer (and the corpus runner) replaced by functions that fail the test.

Permission bits do not bind root: there the CLI runs under ``setpriv`` without the
capabilities that override them (CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH, CAP_FOWNER), so
a read-only folder really is not writable for it.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from conftest import REPO
from test_cli import cli
from test_spec import EXAMPLE

import render.api
import render.pipeline
from render.api import generate, render_file, render_stress
from scenes.errors import SpecError
from scenes.families import load_family_config
from scenes.spec import SceneSpec
from train.cli import main
from train.config import load_train_config

FLYING = REPO / "configs" / "families" / "flying.yaml"
UNPRIVILEGED = "--bounding-set=-dac_override,-dac_read_search,-fowner"


def tiny(mutate=None) -> dict:
    """docs/examples/two-objects.json at 32x24, 1 spp, with ``mutate`` applied."""
    data = json.loads(EXAMPLE.read_text())
    data["rig"].update(width=32, height=24, fx=28.0, fy=28.0, cx=16.0, cy=12.0)
    data["render"]["spp"] = 1
    data["objects"][0]["material"]["texture"]["resolution"] = 8
    if mutate is not None:
        mutate(data)
    return data


def write(tmp_path, data, name="scene.json") -> str:
    path = tmp_path / name
    path.write_text(json.dumps(data, allow_nan=True))  # NaN / Infinity literals as given
    return str(path)


def assert_one_error(res: subprocess.CompletedProcess, *needles: str) -> str:
    assert res.returncode == 2, (res.returncode, res.stderr)
    assert "Traceback" not in res.stderr, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


def assert_nothing_written(folder, out) -> None:
    assert not os.path.lexists(out)
    assert [p.name for p in folder.iterdir() if p.name.startswith(".")] == []


def files_of(folder) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


# --------------------------------------------------------------------- scene files
def test_binary_garbage_scene_file(tmp_path):
    (tmp_path / "b.json").write_bytes(b"\xff\xfe{}")
    res = cli("render", str(tmp_path / "b.json"), "--out", str(tmp_path / "out"))
    assert_one_error(res, "b.json", "UTF-8")
    assert_nothing_written(tmp_path, tmp_path / "out")


@pytest.mark.parametrize("name,text", [("deep.json", "[" * 1500 + "]" * 1500),
                                       ("deep.yaml", "[" * 1500 + "]" * 1500)])
def test_scene_nested_1500_levels_deep(tmp_path, name, text):
    (tmp_path / name).write_text(text)
    res = cli("render", str(tmp_path / name), "--out", str(tmp_path / "out"))
    assert_one_error(res, name, "nested too deeply")
    assert_nothing_written(tmp_path, tmp_path / "out")


NAN, INF = float("nan"), float("inf")


@pytest.mark.parametrize("mutate,field", [
    (lambda d: d["rig"].update(doffs=NAN), "rig.doffs"),
    (lambda d: d["rig"].update(baseline=INF), "rig.baseline"),
    (lambda d: d["rig"].update(cx=NAN), "rig.cx"),
    (lambda d: d["lights"][0].update(radiance=NAN), "lights[0].radiance"),
    (lambda d: d["rig"].update(fx=INF, fy=INF), "rig.fx"),
], ids=["doffs-nan", "baseline-inf", "cx-nan", "radiance-nan", "fx-fy-inf"])
def test_non_finite_numbers_name_the_field(tmp_path, mutate, field):
    scene = write(tmp_path, tiny(mutate))
    assert "NaN" in open(scene).read() or "Infinity" in open(scene).read()
    res = cli("render", scene, "--out", str(tmp_path / "out"))
    line = assert_one_error(res, f"{field}: ", "finite")
    assert "mitsuba" not in line.lower()
    assert_nothing_written(tmp_path, tmp_path / "out")


@pytest.fixture(scope="module")
def good_sample(tmp_path_factory):
    """A tiny sample rendered from the unmodified scene (the one --force would replace)."""
    folder = tmp_path_factory.mktemp("good")
    out = folder / "sample"
    res = cli("render", write(folder, tiny()), "--out", str(out))
    assert res.returncode == 0, res.stderr
    return out


@pytest.mark.parametrize("mutate,field", [
    (lambda d: d["rig"].update(width=True), "rig.width"),
    (lambda d: d["rig"].update(width="32"), "rig.width"),
    (lambda d: d["render"].update(spp="1"), "render.spp"),
], ids=["width-true", "width-string", "spp-string"])
def test_no_coercion_to_integers_and_force_keeps_the_good_sample(tmp_path, good_sample,
                                                                 mutate, field):
    out = tmp_path / "sample"
    shutil.copytree(good_sample, out)
    before = files_of(out)
    res = cli("render", write(tmp_path, tiny(mutate)), "--out", str(out), "--force")
    assert_one_error(res, f"{field}: must be an integer")
    assert files_of(out) == before
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_numbers_from_python_keep_working_and_nested_bools_are_named():
    data = tiny()
    data["rig"].update(width=np.int64(32), fx=np.float32(28.0), baseline=np.float64(0.12))
    data["objects"][1]["to_world"] = [tuple(row) for row in data["objects"][1]["to_world"]]
    data["objects"].append({"name": "tri", "shape": {"type": "mesh",
                                                     "vertices": [(0, 0, 5), (1, 0, 5), (0, 1, 5)],
                                                     "faces": [(0, 1, 2)]}})
    spec = SceneSpec.from_dict(data)
    assert spec.rig.width == 32 and spec.rig.fx == 28.0
    data["objects"][2]["shape"]["faces"] = [[0, 1, True]]
    with pytest.raises(SpecError, match=r"objects\[2\]\.shape\.faces: \[0\]\[2\] must be an "
                                        r"integer, not bool"):
        SceneSpec.from_dict(data)


@pytest.mark.parametrize("mutate,match", [
    (lambda d: d["render"].update(seed=-1), r"render\.seed: .*greater than or equal to 0"),
    (lambda d: d["objects"][0]["material"]["texture"].update(seed=2**40), r"texture\.seed"),
    (lambda d: d["lights"][0].update(radiance=-1.0), r"lights\[0\]\.radiance: .*greater"),
    (lambda d: d.update(world_up=[0, 0, 0]), r"world_up: a direction must not be the zero"),
    (lambda d: d["rig"].update(width=16384, height=16384), r"rig: width \* height"),
    (lambda d: d["rig"].update(doffs=1e300), r"rig\.doffs: .*less than or equal to"),
    (lambda d: d["objects"][0]["material"].update(texture_repeat=True),
     r"material\.texture_repeat: must be a number, not bool"),
    (lambda d: d["objects"][0]["material"].update(texture_repeat=[2.0, True]),
     r"material\.texture_repeat: \[1\] must be a number, not bool"),
    (lambda d: d["objects"][0]["material"].update(texture_repeat=[1.0, 2.0, 3.0]),
     r"material\.texture_repeat"),
    (lambda d: d["objects"][0]["material"].update(texture_repeat=0.0), r"material\.texture_repeat"),
])
def test_bounds_of_a_renderable_scene(mutate, match):
    with pytest.raises(SpecError, match=match):
        SceneSpec.from_dict(tiny(mutate))


def test_configs_reusing_strict_are_strict_too(tmp_path):
    family = tmp_path / "f.yaml"
    family.write_text(FLYING.read_text() + "\nspp: '4'\n")
    with pytest.raises(SpecError, match=r"f\.yaml: spp: must be an integer, not str"):
        load_family_config(family)
    train = tmp_path / "t.yaml"
    train.write_text("data:\n  train: [{format: ours, path: x, weight: .nan}]\n")
    with pytest.raises(SpecError, match=r"t\.yaml: data\.train\[0\]\.weight: .*finite"):
        load_train_config(train)
    with pytest.raises(SpecError, match=r"optim\.steps: must be an integer, not bool"):
        load_train_config(train, ["data.train=[{format: ours, path: x}]", "optim.steps=true"])


# --------------------------------------------------------------------- output paths
def as_unprivileged() -> list[str]:
    """The command prefix under which permission bits bind (empty when not root)."""
    if os.geteuid() != 0:
        return []
    if shutil.which("setpriv") is None:
        pytest.skip("running as root without setpriv: permission bits do not bind")
    return ["setpriv", UNPRIVILEGED]


@pytest.fixture
def locked(tmp_path):
    """A folder that the (unprivileged) CLI cannot write into."""
    folder = tmp_path / "locked"
    folder.mkdir()
    folder.chmod(0o555)
    probe = subprocess.run([*as_unprivileged(), sys.executable, "-c",
                            f"open({str(folder / 'probe')!r}, 'w')"], capture_output=True)
    assert probe.returncode != 0, "the probe could write into a read-only folder"
    yield folder
    folder.chmod(0o755)


NO_RENDER = textwrap.dedent("""
    import sys
    import render.api
    import render.pipeline
    from scenes.errors import SpecError

    def no_render(*args, **kwargs):
        raise AssertionError("a render started")

    render.pipeline.image_backend = render.api.run_corpus = no_render
    try:
        getattr(render.api, sys.argv[1])(*sys.argv[2:])
    except SpecError as exc:
        print(exc)
        sys.exit(2)
""")


def api_without_renderer(function: str, *args: str, prefix=()) -> str:
    """Run ``render.api.<function>(*args)`` in a subprocess whose renderer fails the test;
    returns the SpecError message (asserting one was raised)."""
    res = subprocess.run([*prefix, sys.executable, "-c", NO_RENDER, function, *args],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 2 and "a render started" not in res.stderr, res.stderr
    return res.stdout.strip()


@pytest.fixture
def no_render(monkeypatch):
    def fail(*args, **kwargs):
        raise AssertionError("a render started")
    monkeypatch.setattr(render.pipeline, "image_backend", fail)
    monkeypatch.setattr(render.api, "run_corpus", fail)


def test_render_out_in_a_non_writable_folder(tmp_path, locked):
    scene = write(tmp_path, tiny())
    out = locked / "sample"
    res = subprocess.run([*as_unprivileged(), sys.executable, "-m", "train.cli", "render",
                          scene, "--out", str(out)], capture_output=True, text=True,
                         timeout=600)
    assert_one_error(res, str(out), "not writable")
    assert list(locked.iterdir()) == []
    message = api_without_renderer("render_file", scene, str(out), prefix=as_unprivileged())
    assert "not writable" in message


def test_render_out_under_a_regular_file(tmp_path, no_render):
    scene = write(tmp_path, tiny())
    (tmp_path / "file").write_text("keep")
    out = tmp_path / "file" / "sample"
    assert_one_error(cli("render", scene, "--out", str(out)), str(out), "is a file")
    assert (tmp_path / "file").read_text() == "keep"
    with pytest.raises(SpecError, match="is a file, not a folder"):
        render_file(scene, out)


def test_generate_out_an_existing_file(tmp_path, no_render):
    (tmp_path / "ds").write_text("keep")
    res = cli("generate", str(FLYING), "-n", "1", "--out", str(tmp_path / "ds"))
    assert_one_error(res, str(tmp_path / "ds"), "not a folder")
    assert (tmp_path / "ds").read_text() == "keep"
    with pytest.raises(SpecError, match="exists and is not a folder"):
        generate(FLYING, tmp_path / "ds", 1)
    with pytest.raises(SpecError, match="exists and is not a folder"):
        render_stress("thin", tmp_path / "ds", 32, 24)


def test_generate_out_in_a_non_writable_folder(locked):
    out = locked / "ds"
    res = subprocess.run([*as_unprivileged(), sys.executable, "-m", "train.cli", "generate",
                          str(FLYING), "-n", "1", "--out", str(out)], capture_output=True,
                         text=True, timeout=600)
    assert_one_error(res, str(out), "not writable")
    assert list(locked.iterdir()) == []
    assert "not writable" in api_without_renderer("generate", str(FLYING), str(out), "1",
                                                  prefix=as_unprivileged())


def test_render_out_existing_without_force_fails_before_rendering(tmp_path, good_sample,
                                                                  no_render):
    out = tmp_path / "sample"
    shutil.copytree(good_sample, out)
    before = files_of(out)
    assert_one_error(cli("render", write(tmp_path, tiny()), "--out", str(out)),
                     str(out), "exists", "--force")
    with pytest.raises(SpecError, match="output folder exists"):
        render_file(write(tmp_path, tiny()), out)
    assert files_of(out) == before


@pytest.mark.parametrize("args", [
    ["stress", "--suite", "thin"],
    ["export", "DATASET", "--layout", "kitti"],
    ["evaluate", "--method", "sgbm", "--data", "DATASET", "--format", "ours"],
    ["predict", "--checkpoint", "none.pt", "left.png", "right.png"],
    ["train", str(REPO / "configs" / "train" / "small.yaml")],
    ["demo", "--quick"],
    ["preview", "DATASET"],
], ids=lambda a: a[0])
def test_every_writing_command_checks_out_first(tmp_path, args):
    (tmp_path / "file").write_text("keep")
    out = tmp_path / "file" / "out"
    args = [str(tmp_path) if a == "DATASET" else a for a in args]
    assert_one_error(cli(*args, "--out", str(out)), str(out), "is a file, not a folder")
    assert (tmp_path / "file").read_text() == "keep"


def test_os_errors_while_writing_are_one_line(tmp_path, monkeypatch, capsys):
    def disk_full(*args, **kwargs):
        raise OSError(28, "No space left on device", str(tmp_path / "out" / "im0.png"))
    monkeypatch.setattr(render.api, "render_file", disk_full)
    assert main(["render", write(tmp_path, tiny()), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err == f"error: {tmp_path / 'out' / 'im0.png'}: No space left on device\n"
