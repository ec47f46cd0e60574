"""The FE body file: a faithful round trip, checked reading, atomic writing."""
import h5py
import numpy as np
import pytest

from conftest import scene_dict, solid_body
from contracts.errors import InputError
from contracts.scene import scene_from_dict
from preprocess import build_body_model, read_fe_body, write_fe_body

PIN = {"center": [-0.5, 0.0, 0.0], "select": {"within": 0.03}}


@pytest.fixture(scope="module")
def body():
    return build_body_model(scene_from_dict(scene_dict(
        solid_body(size=0.05, order=2, interfaces={"pin": PIN}))), "bar")


def test_round_trip(body, tmp_path):
    path = write_fe_body(tmp_path / "bar.fe.h5", body)
    back = read_fe_body(path)
    assert np.array_equal(back.nodes, body.nodes) and np.array_equal(back.cells, body.cells)
    assert (back.M_s != body.M_s).nnz == 0 and (back.K != body.K).nnz == 0
    assert np.array_equal(back.interfaces["pin"].nodes, body.interfaces["pin"].nodes)
    assert back.interfaces["pin"].coupling == "rigid"
    assert back.input_hash == body.input_hash and back.order == 2
    assert back.mass_properties()["mass"] == body.mass_properties()["mass"]


def test_truncated_file_is_refused(body, tmp_path):
    path = write_fe_body(tmp_path / "bar.fe.h5", body)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match="FE file"):
        read_fe_body(path)


def test_newer_version_is_refused(body, tmp_path):
    path = write_fe_body(tmp_path / "bar.fe.h5", body)
    with h5py.File(path, "r+") as f:
        f.attrs["version"] = 99
    with pytest.raises(InputError, match="version is 99, allowed: <= 3"):
        read_fe_body(path)


def test_not_hdf5_is_refused(tmp_path):
    path = tmp_path / "x.fe.h5"
    path.write_text("hello")
    with pytest.raises(InputError, match="cannot be opened"):
        read_fe_body(path)


def test_failed_write_leaves_old_file_and_no_temp(body, tmp_path):
    path = write_fe_body(tmp_path / "bar.fe.h5", body)
    before = path.read_bytes()
    broken = type(body)(**{**body.__dict__, "K": "not a matrix"})
    with pytest.raises(Exception):
        write_fe_body(path, broken)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["bar.fe.h5"]


