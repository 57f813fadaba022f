"""BENCHMARKS.md is generated: it equals what ``benches/report.py`` makes from
the committed ``benches/results/*.json``, and every result validates against
the schema the report's docstring states."""

import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benches"))

import harness  # noqa: E402
import report  # noqa: E402

RESULTS = sorted(p for p in (ROOT / "benches" / "results").glob("*.json"))


def test_there_are_results_to_report():
    names = {p.stem for p in RESULTS}
    assert {"texcoords", "render", "envmap"} <= names, names


@pytest.mark.parametrize("path", RESULTS, ids=lambda p: p.name)
def test_each_result_validates(path):
    result = json.loads(path.read_text())
    stem = path.stem if not report._DATED.search(path.stem) else report._DATED.sub("", path.stem)
    assert report.validate(result, stem) == []


def test_benchmarks_md_is_the_generators_output():
    made = report.render(report.load())
    assert (ROOT / "BENCHMARKS.md").read_text() == made, (
        "BENCHMARKS.md differs from the committed JSON: run `python benches/report.py`"
    )


def good_result(**changes):
    result = {
        "bench": "filter", "title": "Texture filters", "command": "python benches/bench_filter.py",
        "date": "2026-12-21T23:40Z",
        "machine": {"cpu": "AMD EPYC (Zen 3)", "cores": 2, "isa": "avx2", "python": "3.11.7"},
        "tables": [{"title": "PSNR and time", "columns": ["scene", "PSNR dB", "ms"],
                    "rows": [["sphere 512²", 32.8, 12.3], ["knot", None, "1.5-1.7"]], "notes": ["one note"]}],
    }
    result.update(changes)
    return result


@pytest.mark.parametrize("change, words", [
    ({"extra": 1}, "unknown key 'extra'"),
    ({"date": "21 Dec 2026"}, "date"),
    ({"bench": "fil-ter"}, "letters, digits"),
    ({"machine": {"cpu": "x", "cores": "2", "isa": "avx2"}}, "machine.cores"),
    ({"tables": []}, "tables must not be empty"),
    ({"tables": [{"title": "t", "columns": ["a", "b"], "rows": [[1]]}]}, "rows[0] must be a list of 2 cells"),
    ({"tables": [{"title": "t", "columns": ["a"], "rows": [[float("nan")]]}]}, "finite float"),
    ({"tables": [{"title": "t", "columns": ["a"], "rows": [[[1]]]}]}, "a cell"),
])
def test_the_validator_refuses_what_the_schema_does_not_allow(change, words):
    assert report.validate(good_result()) == []
    problems = report.validate(good_result(**change))
    assert any(words in p for p in problems), problems


def test_a_result_under_another_name_is_refused():
    assert any("file's name" in p for p in report.validate(good_result(), "render"))


def test_an_unknown_bench_is_reported_after_the_known_ones(tmp_path):
    # A bench the generator has never heard of (bench_filter's), written by
    # the harness as a bench would, is shown with its tables and notes.
    harness.record_table(["scene", "PSNR dB", "ms"], [["sphere 512²", "32.8", 12.3]], title="Filters",
                         notes=["a note"])
    try:
        path = harness.write_result("filter", "Texture filters", command="python benches/bench_filter.py",
                                    isa="avx2", folder=tmp_path)
    finally:
        harness._TABLES.clear()
    dated = [p for p in tmp_path.glob("filter-*.json")]
    assert path.name == "filter.json" and len(dated) == 1
    for p in (path, *dated):
        assert report.validate(json.loads(p.read_text()), "filter") == []
    (tmp_path / "render.json").write_text((ROOT / "benches" / "results" / "render.json").read_text())
    results = report.load(tmp_path)
    assert [r["bench"] for r in results] == ["render", "filter"]
    text = report.render(results)
    assert "## Texture filters" in text and "| sphere 512² | 32.8 | 12.3 |" in text and "- a note" in text
    assert text.index("## Rendering") < text.index("## Texture filters")
    assert "|---|---:|---:|" in text  # number columns right-aligned


def test_an_invalid_result_stops_the_report(tmp_path):
    (tmp_path / "broken.json").write_text(json.dumps(good_result(bench="broken", tables=[])))
    with pytest.raises(ValueError, match="broken.json: tables must not be empty"):
        report.load(tmp_path)


def test_recording_keeps_the_tables_a_bench_prints(tmp_path, capsys):
    # A bench's tables as the benches print them: raw Markdown lines (most
    # benches, and a child's rows passed on) and print_markdown_table.
    with harness.recording("fake", "A fake bench", command="python benches/bench_fake.py", isa="avx2",
                           folder=tmp_path, dated=False):
        print("Python threads, best of 3")
        print()
        print("| work | 1 thread | 2 threads |")
        print("|---|---:|---:|")
        print("| texcoords | 0.199 s | 0.099 s |")
        print("\nload average 0.5")
        harness.print_markdown_table(["N", "Mvert/s"], [["1e4", "572"]], "lr", title="Kernels", notes=["n1"])
    printed = capsys.readouterr().out
    assert "| texcoords | 0.199 s | 0.099 s |" in printed and "| 1e4 | 572 |" in printed
    result = json.loads((tmp_path / "fake.json").read_text())
    assert report.validate(result, "fake") == []
    assert [t["title"] for t in result["tables"]] == ["Python threads, best of 3", "Kernels"]
    assert result["tables"][0]["rows"] == [["texcoords", "0.199 s", "0.099 s"]]
    assert result["tables"][1]["rows"] == [["1e4", 572]] and result["tables"][1]["notes"] == ["n1"]
    assert result["machine"]["isa"] == "avx2" and result["command"] == "python benches/bench_fake.py"


def test_recording_writes_nothing_when_the_bench_fails(tmp_path):
    with pytest.raises(RuntimeError):
        with harness.recording("fake", "A fake bench", folder=tmp_path):
            print("| a |\n|---|\n| 1 |")
            raise RuntimeError("the bench failed")
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("argv, written", [([], True), (["--quick"], False), (["--child", "2"], False)])
def test_run_recorded_writes_only_a_full_runs_result(tmp_path, monkeypatch, argv, written):
    monkeypatch.setattr(sys, "argv", ["benches/bench_fake.py", *argv])

    def main():
        print("| a | b |\n|---|---|\n| 1 | 2 |")
        return 0

    assert harness.run_recorded("fake", "A fake bench", main, isa=lambda: "avx2", folder=tmp_path, dated=False) == 0
    assert (tmp_path / "fake.json").exists() == written
    if written:
        result = json.loads((tmp_path / "fake.json").read_text())
        assert result["machine"]["isa"] == "avx2" and result["command"].startswith("python ") and "bench_fake.py" in result["command"]
