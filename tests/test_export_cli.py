"""`jaxcalli export` and `jaxcalli write ... --export`: whole characters end to end, and bad input.

Planning 一马当先 (four characters, batched, at the path's times) and 光 take seconds, so each is
planned once per module; everything else runs on the small two-stroke plan of tests/test_export.py.
"""

import io
import json
import re
import zipfile
from pathlib import Path

import numpy as np
import pytest

import jaxcalli.cli as cli
from jaxcalli.trajectory import read_trajectory, write_trajectory
from tests.test_export import firmware_deviation, firmware_parts_read_back, read_like_crazyswarm2, small_trajectory


def _files(d):
    return sorted(p.name for p in Path(d).iterdir()) if Path(d).exists() else []


@pytest.fixture(scope="module")
def airshow(tmp_path_factory):
    """`jaxcalli write 一马当先 --export crazyflie,setpoints,skyc` (once), at the path's own times: the
    exports take any trajectory, and re-timing a batch (tests/test_cli.py) was 55 of the fixture's 65 s.
    At these times the Crazyflie refit of 当 halved a piece until it held no sample, and the singular
    fit ended in scipy's "Internal error in root finding" (fixed in jaxcalli.export.refit._sequence)."""
    out = tmp_path_factory.mktemp("airshow")
    args = ["write", "一马当先", "--export", "crazyflie,setpoints,skyc", "--no-resegment", "--no-plot", "-q", "--out", str(out)]
    assert cli.main(args) == 0
    return out


@pytest.fixture(scope="module")
def small_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("small") / "two.trajectory.json"
    write_trajectory(small_trajectory(), path)
    return path


def _outputs(d) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in Path(d).iterdir()}


def test_airshow_exports_four_uavs_whose_boards_do_not_overlap(airshow):
    chars = "一马当先"
    files = _outputs(airshow)
    assert "show.skyc" in files
    boxes = []
    for c in chars:
        assert {f"{c}.setpoints.csv", f"{c}.trajectory.json"} <= set(files)
        traj = read_trajectory(airshow / f"{c}.trajectory.json")
        table = np.loadtxt(airshow / f"{c}.setpoints.csv", delimiter=",", skiprows=1)
        assert table[-1, 0] == traj.duration
        boxes.append((table[:, 1:3].min(axis=0), table[:, 1:3].max(axis=0)))
    for i in range(4):
        for j in range(i + 1, 4):
            (lo_i, hi_i), (lo_j, hi_j) = boxes[i], boxes[j]
            apart = np.maximum(lo_j - hi_i, lo_i - hi_j)  # > 0 on an axis where they are apart
            assert np.max(apart) >= 0.5, (chars[i], chars[j])
    with zipfile.ZipFile(airshow / "show.skyc") as z:
        drones = json.loads(z.read("show.json"))["swarm"]["drones"]
    assert [d["settings"]["name"] for d in drones] == list(chars)


def test_airshow_crazyflie_files_are_what_the_firmware_takes_within_2_mm(airshow):
    """Every part, read as Crazyswarm2 reads it and evaluated as the firmware does (float32), holds at most 31
    pieces (4096 B) and follows the placed trajectory (the setpoints, exact to 1e-9 m) within 2 mm."""
    files = _outputs(airshow)
    split = []
    for c in "一马当先":
        crazyflie = sorted(f for f in files if f.startswith(f"{c}.crazyflie."))
        assert crazyflie in (
            [f"{c}.crazyflie.csv"],
            [f"{c}.crazyflie.json"] + [f"{c}.crazyflie.part{k:02d}.csv" for k in range(1, len(crazyflie))],
        )
        parts = firmware_parts_read_back(files, c)
        assert all(rows.shape[0] <= 31 for _, rows in parts)
        traj = read_trajectory(airshow / f"{c}.trajectory.json")
        table = np.loadtxt(airshow / f"{c}.setpoints.csv", delimiter=",", skiprows=1)
        board = traj.to_scipy()
        origin = table[0, 1:4] - board(0.0)  # boards side by side, yaw 0: a shift, the same for every setpoint
        np.testing.assert_allclose(board(table[:, 0]) + origin, table[:, 1:4], atol=1e-9)
        end = parts[-1][0] + parts[-1][1][:, 0].sum()
        assert end == pytest.approx(traj.duration, abs=1e-9)
        deviation = firmware_deviation(parts, lambda t, board=board, origin=origin: board(t) + origin)
        assert deviation <= 2e-3, (c, deviation)
        split.append(len(parts))
    assert max(split) > 1  # 当 and 先 need more than one 4 KB part


def test_export_subcommand_max_pieces_31_on_yi_meets_2_mm(airshow, tmp_path, capsys):
    out = tmp_path / "o"
    assert (
        cli.main(
            ["export", str(airshow / "一.trajectory.json"), "--format", "crazyflie", "--max-pieces", "31", "--out", str(out)]
        )
        == 0
    )
    assert _files(out) == ["一.crazyflie.csv"]
    printed = capsys.readouterr().out
    assert "31 pieces (4,092 B raw)" in printed
    traj = read_trajectory(airshow / "一.trajectory.json")
    assert _dense_deviation(traj, (out / "一.crazyflie.csv").read_text()) < 2e-3


def _dense_deviation(traj, text, samples=40001):
    data = read_like_crazyswarm2(text)
    pieces_t = np.concatenate([[0.0], np.cumsum(data[:, 0])])
    t = np.linspace(0.0, traj.duration, samples)
    i = np.clip(np.searchsorted(pieces_t, t, side="left") - 1, 0, data.shape[0] - 1)
    tau = t - pieces_t[i]
    fitted = np.stack([sum(data[i, 1 + 8 * a + k] * tau**k for k in range(8)) for a in range(3)], axis=1)
    return float(np.max(np.linalg.norm(fitted - traj.to_scipy()(t), axis=1)))


@pytest.fixture(scope="module")
def guang(tmp_path_factory):
    out = tmp_path_factory.mktemp("guang")
    assert cli.main(["write", "光", "--no-plot", "-q", "--out", str(out)]) == 0
    return out / "光.trajectory.json"


def test_guang_by_default_in_parts_the_firmware_takes_and_the_printed_deviation_is_measured(guang, tmp_path, capsys):
    out = tmp_path / "o"
    assert cli.main(["export", str(guang), "--format", "crazyflie", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    files = _outputs(out)
    parts = firmware_parts_read_back(files, "光")
    assert len(parts) > 1 and sorted(files)[0] == "光.crazyflie.json"  # 648 spans: 44 pieces for 2 mm in one part
    traj = read_trajectory(guang)
    measured = firmware_deviation(parts, traj.to_scipy(), samples=20001)
    reported = [float(x) * 1e-3 for x in re.findall(r"in float32, as the firmware evaluates it: ([0-9.]+) mm", printed)]
    assert len(reported) == len(parts) and measured <= 2e-3
    assert measured == pytest.approx(max(reported), abs=2e-6)  # printed to the µm
    manifest = json.loads(files["光.crazyflie.json"])
    assert [p["file"] for p in manifest["parts"]] == [f"光.crazyflie.part{k:02d}.csv" for k in range(1, len(parts) + 1)]
    # a later export into the same folder that needs fewer files removes the parts it does not write again
    # (the default plan, re-timed with the tracking term, needs 9000-16000 bytes: two parts at 9000)
    assert cli.main(["export", str(guang), "--format", "crazyflie", "--memory-bytes", "16000", "--out", str(out), "-q"]) == 0
    assert _files(out) == ["光.crazyflie.csv"]


def test_write_whose_export_cannot_meet_its_tolerance_keeps_the_plan_and_says_what_would(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    for stale in ("一.crazyflie.json", "一.crazyflie.part01.csv", "一.setpoints.csv", "一.skyc"):  # an earlier run's
        (out / stale).write_text("old", encoding="utf-8")
    args = ["write", "一", "--no-plot", "--out", str(out), "--export", "crazyflie,setpoints", "--max-pieces", "3"]
    assert cli.main(args + ["--tolerance-mm", "0.001"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "一: crazyflie: stroke 1 of 1: the best fit in 3 pieces deviates up to" in err and "the plans are written" in err
    assert _files(out) == ["一.trajectory.json"]  # the plan, and no export (the old ones would not match it)
    found = re.search(r"--tolerance-mm ([0-9.]+) or (\d+) pieces a part", err)
    assert found, err
    again = ["export", str(out / "一.trajectory.json"), "--format", "crazyflie", "--out", str(out), "-q"]
    assert cli.main(again + ["--max-pieces", "3", "--tolerance-mm", found.group(1)]) == 0
    assert cli.main(again + ["--max-pieces", found.group(2), "--tolerance-mm", "0.001"]) == 0
    assert _files(out) == ["一.crazyflie.csv", "一.trajectory.json"]


def test_write_split_strokes_and_export_help(guang, tmp_path, capsys):
    out = tmp_path / "o"
    assert cli.main(["export", str(guang), "--format", "crazyflie", "--split-strokes", "--out", str(out), "-q"]) == 0
    assert _files(out) == ["光.crazyflie.json"] + [f"光.crazyflie.part{k:02d}.csv" for k in range(1, 7)]  # six strokes
    total = sum(read_like_crazyswarm2(f.read_text())[:, 0].sum() for f in sorted(out.glob("*.csv")))
    assert total == pytest.approx(read_trajectory(guang).duration, abs=1e-9)
    assert cli.main(["export", "--help"]) == 0
    text = capsys.readouterr().out
    for option in (
        "--format",
        "--origin",
        "--yaw",
        "--spacing",
        "--max-pieces",
        "--tolerance-mm",
        "--split-strokes",
        "--rate",
        "--frame",
    ):
        assert option in text


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--format", "gcode"], "unknown export format 'gcode'"),
        (["--format", "crazyflie", "--origin", "1,2"], "--origin '1,2'"),
        (["--format", "setpoints", "--rate", "0"], "--rate must be a positive"),
        (["--format", "setpoints", "--rate", "-3"], "--rate must be a positive"),
        (["--format", "crazyflie", "--max-pieces", "0"], "--max-pieces must be an integer from 1 to 255"),
        (["--format", "crazyflie", "--memory-bytes", "4k"], "--memory-bytes '4k': expected an integer"),
        (["--format", "crazyflie", "--max-pieces", "3.5"], "--max-pieces '3.5': expected an integer"),
        (["--format", "crazyflie", "--max-pieces", "6", "--tolerance-mm", "0.001"], "pieces a part (--memory-bytes"),
        (["--format", "setpoints", "--frame", "nwu"], "--frame must be one of enu, ned"),
        (
            ["--format", "crazyflie", "--split-strokes", "--max-pieces", "2"],
            "two: crazyflie: strokes 1, 2 of 2: 2 pieces cannot keep the brush's contact with the board",
        ),
    ],
)
def test_bad_export_input_is_exit_2_one_line_nothing_written(small_file, tmp_path, capsys, extra, message):
    out = tmp_path / "o"
    assert cli.main(["export", str(small_file), "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and "Traceback" not in err
    assert _files(out) == []


def test_a_file_that_is_not_a_trajectory_is_exit_2(small_file, tmp_path, capsys):
    bad = tmp_path / "strokes.json"
    bad.write_text('{"strokes": [{"points": [[0, 0], [1, 1]]}]}', encoding="utf-8")
    out = tmp_path / "o"
    assert cli.main(["export", str(small_file), str(bad), "--format", "crazyflie", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "strokes.json" in err and "jaxcalli.trajectory" in err
    assert _files(out) == []


def test_write_checks_export_options_before_planning(tmp_path, capsys, monkeypatch):
    def no_planning(*a, **k):
        raise AssertionError("planned before checking --export options")

    monkeypatch.setattr("jaxcalli.pipeline.plan_characters", no_planning)
    out = tmp_path / "o"
    assert cli.main(["write", "一", "--export", "setpoints", "--rate", "0", "--out", str(out)]) == 2
    assert "--rate" in capsys.readouterr().err and _files(out) == []
    assert cli.main(["write", "一", "--export", "crazyflie,pdf", "--out", str(out)]) == 2
    assert "unknown export format 'pdf'" in capsys.readouterr().err


def test_skyc_of_one_file_is_named_after_it(small_file, tmp_path):
    out = tmp_path / "o"
    assert (
        cli.main(
            [
                "export",
                str(small_file),
                "--format",
                "skyc,setpoints",
                "--frame",
                "NED",
                "--out",
                str(out),
                "-q",
                "--origin=-1,2,0.5",
            ]
        )
        == 0
    )
    assert _files(out) == ["two.setpoints.csv", "two.skyc"]
    with zipfile.ZipFile(io.BytesIO((out / "two.skyc").read_bytes())) as z:
        first = json.loads(z.read("show.json"))["swarm"]["drones"][0]["settings"]["trajectory"]["points"][0]
    table = np.loadtxt(out / "two.setpoints.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(table[0, 1:4], [first[1][1], first[1][0], -first[1][2]], atol=1e-12)  # NED of ENU
    assert first[1][0] < 0  # --origin x = -1
