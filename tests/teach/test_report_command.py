"""``teach report``: a PNG or HTML page for a take, from its files or corrected in memory."""

import json

import pytest

from teach.cli import main
from teach.sim.takes import simulate_table_task, write_take


@pytest.fixture(scope="module")
def take_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("take")
    write_take(folder, simulate_table_task(3, 0))
    return folder


def test_png_report_of_an_uncorrected_take(take_dir, capsys):
    out = take_dir / "robust.png"
    assert main(["report", str(take_dir), "--mode", "robust", "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "verdict ok" in capsys.readouterr().out
    assert not (take_dir / "correction.json").exists()  # nothing but the report is written


def test_html_report_from_the_files_teach_correct_wrote(take_dir, capsys):
    assert main(["correct", str(take_dir), "--mode", "robust"]) == 0
    document = json.loads((take_dir / "correction.json").read_text())
    out = take_dir / "report.html"
    assert main(["report", str(take_dir), "--out", str(out)]) == 0
    page = out.read_text()
    assert "verdict: ok" in page and "data:image/png;base64," in page
    # One table row per pair of correction.json.
    assert page.count("<tr><td>") == len(document["pairs"])


def test_a_report_must_be_png_or_html(take_dir, capsys):
    assert main(["report", str(take_dir), "--out", str(take_dir / "report.pdf")]) == 2
    assert "must be a .png or .html" in capsys.readouterr().err


def test_a_malformed_correction_file_is_one_clear_error(tmp_path, capsys):
    write_take(tmp_path, simulate_table_task(1, 0))
    (tmp_path / "corrected.csv").write_text("t,x,y,z\n0,0,0,0\n1,0,0,0\n")
    (tmp_path / "correction.json").write_text('{"hand_pois": []}')
    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "correction.json" in err and "missing or malformed field" in err
    assert not (tmp_path / "report.png").exists()
