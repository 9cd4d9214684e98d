"""calib.json and Middlebury calib.txt: round trips and the real MiddEval3 files."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import real_data, rig_dict

from render.rig import StereoRig, read_calib_txt
from scenes.errors import SpecError
from scenes.spec import RigSpec


def make_rig(**kw) -> StereoRig:
    return StereoRig.from_spec(RigSpec(**rig_dict(**kw)))


def test_calib_json_round_trip(tmp_path):
    pose = np.eye(4)
    pose[:3, 3] = [1, 2, 3]
    rig = make_rig(width=64, height=48, f=51.5, cx=30.25, cy=22.0, baseline=0.2, doffs=1.5,
                   to_world=pose)
    rig.write_calib_json(tmp_path / "calib.json")
    data = json.loads((tmp_path / "calib.json").read_text())
    assert data["K1"][0][2] - data["K0"][0][2] == 1.5
    assert data["T"] == [-0.2, 0.0, 0.0] and data["R"] == np.eye(3).tolist()
    assert data["dist0"] == [0.0] * 5
    back = StereoRig.read_calib_json(tmp_path / "calib.json")
    for name in ("K0", "K1", "R", "T", "to_world"):
        np.testing.assert_array_equal(getattr(back, name), getattr(rig, name))
    assert (back.width, back.height, back.baseline) == (64, 48, 0.2)


@pytest.mark.parametrize("edit, needle", [
    (lambda d: "not json", "Expecting value"),
    (lambda d: "[1, 2]", "not a JSON object"),
    (lambda d: {k: v for k, v in d.items() if k != "K1"}, "no key 'K1'"),
    (lambda d: {**d, "T": [0.2, 0.0]}, "T has shape (2,), not (3,)"),
    (lambda d: {**d, "R": [["a", 0, 0], [0, 1, 0], [0, 0, 1]]}, "could not convert"),
    (lambda d: {k: v for k, v in d.items() if k != "baseline"}, "no key 'baseline'"),
], ids=["text", "array", "no-K1", "T-shape", "R-text", "no-baseline"])
def test_a_bad_calib_json_is_one_error_naming_the_file(tmp_path, edit, needle):
    make_rig(width=64, height=48).write_calib_json(tmp_path / "calib.json")
    data = edit(json.loads((tmp_path / "calib.json").read_text()))
    path = tmp_path / "calib.json"
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    with pytest.raises(SpecError) as err:
        StereoRig.read_calib_json(path)
    assert str(err.value).startswith(f"{path}: not a readable calib.json (")
    assert needle in str(err.value)
    with pytest.raises(SpecError, match=r"missing\.json: not a readable calib\.json"):
        StereoRig.read_calib_json(tmp_path / "missing.json")


def test_calib_txt_round_trip_converts_pixel_centres_and_millimetres(tmp_path):
    rig = make_rig(width=64, height=48, f=51.5, cx=30.25, cy=22.0, baseline=0.2, doffs=1.5)
    rig.write_calib_txt(tmp_path / "calib.txt", ndisp=40)
    text = (tmp_path / "calib.txt").read_text()
    assert "baseline=200.000000" in text  # millimetres, as Middlebury
    assert "cam0=[51.500000 0 29.750000;" in text  # 0-based pixel-centre coordinates
    back, extras = read_calib_txt(tmp_path / "calib.txt")
    np.testing.assert_allclose(back.K0, rig.K0)
    np.testing.assert_allclose(back.K1, rig.K1)
    assert back.baseline == pytest.approx(0.2) and back.doffs == pytest.approx(1.5)
    assert extras["ndisp"] == 40


@pytest.mark.parametrize("scene,f,baseline_mm,doffs", [
    ("Adirondack", 1038.018, 176.252, 53.271), ("ArtL", None, 160.0, 50.0),
    ("Teddy", None, 80.0, 52.0)])
def test_reads_real_middlebury_calib(scene, f, baseline_mm, doffs):
    folder = real_data("MiddEval3", "trainingQ", scene)
    rig, extras = read_calib_txt(folder / "calib.txt")
    text = (folder / "calib.txt").read_text()
    cam0 = text.split("cam0=[")[1].split("]")[0].replace(";", " ").split()
    assert rig.fx == float(cam0[0]) and (f is None or rig.fx == f)
    assert rig.cx == pytest.approx(float(cam0[2]) + 0.5)
    assert rig.baseline == pytest.approx(baseline_mm / 1000)
    assert rig.doffs == pytest.approx(doffs)
    assert rig.K1[0, 2] - rig.K0[0, 2] == pytest.approx(doffs)
    from render.io import read_png

    assert (rig.height, rig.width) == read_png(folder / "im0.png").shape[:2]
    # Middlebury's depth relation Z[mm] = baseline * f / (d + doffs) is ours in metres.
    d = 30.0
    assert rig.depth_from_disparity(d) * 1000 == pytest.approx(
        baseline_mm * rig.fx / (d + doffs))
    assert extras["ndisp"] > 0


def test_calib_txt_errors_name_file_and_key(tmp_path):
    p = tmp_path / "calib.txt"
    p.write_text("cam0=[1 0 2; 0 1 2; 0 0 1]\nbaseline=10\nwidth=4\nheight=3\n")
    with pytest.raises(SpecError, match=r"calib.txt: missing key 'cam1'"):
        read_calib_txt(p)
    p.write_text("cam0=[1 0 2; 0 1 2]\ncam1=[1 0 2; 0 1 2; 0 0 1]\nbaseline=10\n"
                 "width=4\nheight=3\n")
    with pytest.raises(SpecError, match="cam0 is not a 3x3 matrix"):
        read_calib_txt(p)
    with pytest.raises(SpecError, match="not found"):
        read_calib_txt(tmp_path / "nope.txt")
