"""The report of a batch folder (jaxcalli.batch.report): read from a hand-written manifest, no planning."""

import json

import pytest

import jaxcalli.batch as jb
from jaxcalli.batch.progress import BatchSummary, summary_lines
from jaxcalli.cli import main
from jaxcalli.errors import InputError


def _write(folder, records):
    header = {"kind": "header", "format": "jaxcalli.batch-manifest", "version": 1}
    runs = [{"kind": "run", "event": "start"}, {"kind": "run", "event": "start"}]
    lines = [header, *runs, *({"kind": "character", **r} for r in records)]
    (folder / "manifest.jsonl").write_text("".join(json.dumps(r, ensure_ascii=False) + "\n" for r in lines), encoding="utf-8")


RECORDS = [
    {
        "key": "u4e00",
        "label": "一",
        "status": "done",
        "seconds": 0.5,
        "stats": {"ink_error_m": 0.002, "resegment": {"kkt_residual": 4e-4}},
    },
    {
        "key": "u5149",
        "label": "光",
        "status": "done",
        "seconds": 1.25,
        "stats": {"ink_error_m": 0.004, "resegment": {"kkt_residual": 1e-4}},
    },
    {"key": "u6210", "label": "成", "status": "done", "seconds": 0.75, "stats": {"ink_error_m": None}},  # not finite: left out
    {"key": "u90e1", "label": "郡", "status": "failed", "reason": "PlanError", "error": "郡: times must | increase"},
    {"key": "u9662", "label": "院", "status": "done"},
    {"key": "u9662", "label": "院", "status": "failed", "reason": "InputError", "error": "院: bad"},  # the latest wins
]


def test_the_report_counts_the_latest_record_of_each_character_and_finds_the_worst(tmp_path):
    _write(tmp_path, RECORDS)
    r = jb.folder_report(tmp_path)
    assert (r.characters, r.planned, r.runs) == (5, 3, 2)
    assert r.seconds == pytest.approx(2.5)
    assert r.worst_ink == (0.004, "光") and r.worst_kkt == (4e-4, "一")
    assert sorted(f[1:3] for f in r.failed) == [("郡", "PlanError"), ("院", "InputError")]
    md = jb.report_markdown(r)
    assert "| 5 | 3 | 2 | 2.5 | 0.833 | 4.00 mm (光) | 4.00e-04 (一) | 2 |" in md
    assert "| 郡 | PlanError | 郡: times must / increase |" in md  # its own message, the table intact
    assert "1 x PlanError" in md and "1 x InputError" in md


def test_the_report_of_a_folder_without_plans_says_none(tmp_path):
    _write(tmp_path, [])
    md = jb.report_markdown(jb.folder_report(tmp_path))
    assert "| 0 | 0 | 0 | 0.0 | n/a | none | none | 2 |" in md


def test_the_run_summary_names_the_worst_plans():
    s = BatchSummary("out", 2, 2, {}, 0, 0, 1.0, worst_ink=(0.0031, "光"), worst_kkt=(9e-4, "成"))
    assert "worst plans: largest ink error 3.10 mm (光), largest re-timing KKT residual 9.0e-04 (成)" in summary_lines(s)


def test_the_cli_prints_the_report_and_refuses_a_folder_without_manifest(tmp_path, capsys):
    _write(tmp_path, RECORDS)
    assert main(["batch", "--report", "--out", str(tmp_path)]) == 0
    assert "| 5 | 3 | 2 |" in capsys.readouterr().out
    with pytest.raises(InputError, match="no manifest.jsonl"):
        jb.folder_report(tmp_path / "missing")
    assert main(["batch", "--report", "--out", str(tmp_path / "missing")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("jaxcalli: error: ") and "no manifest.jsonl" in err and err.count("\n") == 1
