from __future__ import annotations

import json

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from conftest import standing_motion

from wmlabel import dataset as wds
from wmlabel.errors import SchemaError
from wmlabel.motion import (
    HumanMotion,
    RobotMotion,
    load_human_motion,
    load_robot_motion,
    save_human_motion,
    save_robot_motion,
)


def _motion(g1, T=20, clip="c0"):
    rng = np.random.default_rng(0)
    m = standing_motion(g1, T, clip_id=clip)
    return m.replace(dof_pos_rad=m.dof_pos_rad + 0.01 * rng.standard_normal(m.dof_pos_rad.shape), dof_vel_rad_s=None)


def test_schemas_load_and_types(g1):
    for kind in wds.SCHEMA_KINDS:
        spec = wds.load_schema(kind)
        assert spec.version.count(".") == 2
    robot = wds.load_schema("robot_motion").arrow_schema({"K": 23})
    assert robot.field("dof_pos_rad").type == pa.list_(pa.float32(), 23)
    assert robot.field("root_quat_wxyz").type == pa.list_(pa.float32(), 4)
    labels = wds.load_schema("labels")
    assert set(wds.load_schema("robot_motion").column_names) < set(labels.column_names)
    assert {
        "contact_bodies",
        "com_xy_m",
        "support_polygon_xy_m",
        "com_in_support",
        "weightless_interval",
        "joint_active",
        "wm_target",
    } <= set(labels.column_names)


def test_robot_motion_roundtrip(g1, tmp_path):
    m = _motion(g1)
    path = save_robot_motion(m, wds.clip_path(tmp_path, m.clip_id))
    back = load_robot_motion(path)
    assert back.joint_names == list(g1.joint_names)
    np.testing.assert_allclose(back.dof_pos_rad, m.dof_pos_rad, atol=1e-6)
    np.testing.assert_allclose(back.dof_vel_rad_s, m.dof_vel_rad_s, atol=1e-4)
    md = wds.read_metadata(path)
    for key in ("schema", "schema_version", "robot", "joint_names", "fps", "source", "params", "stage_history"):
        assert key in md
    assert md["schema"] == "robot_motion" and md["robot"] == "g1_23dof" and md["fps"] == 50.0


def test_dataset_reads_as_one_table(g1, tmp_path):
    import duckdb
    import polars as pl
    import pyarrow.dataset as ds

    for i in range(3):
        save_robot_motion(_motion(g1, T=10 + i, clip=f"clip{i}"), tmp_path / f"clip{i}.parquet")
    (tmp_path / ".partial.parquet.tmp").write_bytes(b"junk")  # temp files are ignored
    assert ds.dataset(str(tmp_path), format="parquet").count_rows() == 33
    assert wds.open_dataset(tmp_path, "robot_motion").count_rows() == 33
    assert duckdb.sql(f"select count(distinct clip_id) from read_parquet('{tmp_path}/*.parquet')").fetchall()[0][0] == 3
    assert pl.read_parquet(str(tmp_path / "*.parquet")).height == 33


def test_invalid_files_are_refused(g1, tmp_path):
    m = _motion(g1)
    table = m.to_table()
    # wrong K: metadata says 23 joints, column has 22
    md = json.loads(table.schema.metadata[wds.METADATA_KEY])
    md["joint_names"] = md["joint_names"][:22]
    broken = table.replace_schema_metadata({wds.METADATA_KEY: json.dumps(md).encode()})
    with pytest.raises(SchemaError, match="dof_pos_rad"):
        wds.write_table(broken, tmp_path / "x.parquet", "robot_motion")
    assert not (tmp_path / "x.parquet").exists()
    # no metadata
    p = tmp_path / "plain.parquet"
    pq.write_table(pa.table({"a": [1, 2]}), p)
    with pytest.raises(SchemaError, match=r"plain\.parquet: no weightless metadata"):
        wds.read_table(p, "robot_motion")
    # corrupt bytes
    c = tmp_path / "corrupt.parquet"
    c.write_bytes(b"PAR1 not really")
    with pytest.raises(SchemaError, match=r"corrupt\.parquet: not a readable Parquet"):
        load_robot_motion(c)
    # wrong kind
    good = save_robot_motion(m, tmp_path / "good.parquet")
    with pytest.raises(SchemaError, match="expected 'labels'"):
        wds.read_table(good, "labels")
    # future major version
    md = json.loads(table.schema.metadata[wds.METADATA_KEY])
    md["schema_version"] = "9.0.0"
    with pytest.raises(SchemaError, match="schema version 9.0.0"):
        wds.validate_table(table.replace_schema_metadata({wds.METADATA_KEY: json.dumps(md).encode()}), "robot_motion")


def test_atomic_write_leaves_nothing_on_failure(tmp_path, monkeypatch):
    target = tmp_path / "out.parquet"
    target.write_bytes(b"old")

    def boom(*a, **k):
        raise RuntimeError("disk full")

    monkeypatch.setattr(pq, "write_table", boom)
    with pytest.raises(RuntimeError):
        wds.write_table(
            _motion(__import__("wmlabel.robots", fromlist=["get_profile"]).get_profile()).to_table(),
            target,
            "robot_motion",
        )
    assert target.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["out.parquet"]


def test_human_motion_roundtrip(tmp_path):
    T, J = 5, 3
    rng = np.random.default_rng(1)
    q = rng.standard_normal((T, J, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    h = HumanMotion(
        clip_id="h",
        fps=30.0,
        joint_names=["pelvis", "left_hip", "right_hip"],
        joint_parents=[-1, 0, 0],
        joint_pos_m=rng.standard_normal((T, J, 3)),
        joint_quat_wxyz=q,
        subject_height_m=1.7,
    )
    back = load_human_motion(save_human_motion(h, tmp_path / "h.parquet"))
    np.testing.assert_allclose(back.joint_pos_m, h.joint_pos_m, atol=1e-6)
    np.testing.assert_allclose(back.joint_quat_wxyz, h.joint_quat_wxyz, atol=1e-6)
    assert back.joint_parents == [-1, 0, 0] and back.subject_height_m == pytest.approx(1.7)


def test_motion_shape_checks(g1):
    with pytest.raises(SchemaError, match="dof_pos_rad has shape"):
        RobotMotion(
            clip_id="x",
            fps=50,
            robot=g1.name,
            joint_names=list(g1.joint_names),
            root_pos_m=np.zeros((3, 3)),
            root_quat_wxyz=np.tile([1, 0, 0, 0], (3, 1)),
            dof_pos_rad=np.zeros((3, 22)),
        )


def test_docs_document_every_column():
    from conftest import REPO

    text = (REPO / "docs" / "datasets.md").read_text()
    for kind in wds.SCHEMA_KINDS:
        for line in wds.schema_markdown(kind).splitlines():
            if line.startswith("| `"):
                assert line in text, (
                    f"docs/datasets.md is out of date for {kind}: run python docs/regenerate_datasets_doc.py"
                )
