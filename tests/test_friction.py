"""Issue 20's friction: the lock file goes after a clean evaluate, --plot says where it wrote, a missing map is
worded alike in plan, evaluate and drive, the docs' footprint tables say L x W as the CLI does, and the footprint
examples of docs/footprint.md run as written."""

from __future__ import annotations

import re
import shlex
import subprocess
import sys

import pytest
from helpers import ROOT

from envs.cli import main

FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.M | re.S)


def test_a_clean_evaluate_leaves_no_lock_file(tmp_path, capsys) -> None:
    out = tmp_path / "runs.csv"
    assert main(["evaluate", "--maps", "1", "--size", "8", "--planners", "astar", "--workers", "1", "--quiet",
                 "--out", str(out)]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["runs.csv", "runs.csv.manifest.json"]
    assert main(["evaluate", "--maps", "1", "--size", "8", "--planners", "astar", "--workers", "1", "--quiet",
                 "--out", str(out)]) == 0  # the resume takes the lock again and removes it again
    assert not (tmp_path / "runs.csv.lock").exists()


def test_plot_says_where_it_wrote(tmp_path, capsys) -> None:
    fig = tmp_path / "path.png"
    assert main(["plan", "default", "--plot", str(fig)]) == 0
    assert f"plot: {fig}" in capsys.readouterr().out and fig.is_file()
    assert main(["plan", "default", "--json", "--plot", str(fig)]) == 0
    captured = capsys.readouterr()
    assert f"plot: {fig}" in captured.err and captured.out.startswith("{")  # stdout stays one JSON object


@pytest.mark.parametrize("what", ["missing", "folder"])
def test_a_missing_map_is_worded_alike_in_plan_evaluate_and_drive(what: str, tmp_path, capsys) -> None:
    path = tmp_path / "nope.map"
    if what == "folder":
        path.mkdir()
    messages = []
    for argv in (["plan", str(path)], ["evaluate", "--map-files", str(path), "--out", str(tmp_path / "o.csv")],
                 ["drive", str(path)], ["reproduce", "--map", str(path), "--out", str(tmp_path / "r")]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        messages.append(err.split(": error: ", 1)[1])
    assert len(set(messages)) == 1, messages
    assert str(path) in messages[0] and "Errno" not in messages[0]


def test_footprint_tables_say_length_by_width() -> None:
    text = (ROOT / "docs" / "evaluation.md").read_text()
    assert "W x L" not in text and "W x L" not in (ROOT / "scripts" / "footprint_sweep.py").read_text()
    rows = re.findall(r"^\| \**([0-9.]+) x ([0-9.]+)\**(?: \(\d+ safe\))? \| `", text, re.M)
    assert len(rows) >= 10
    assert all(float(length) >= float(width) for length, width in rows), rows  # every swept AGV is longer than wide


def _footprint_blocks(lang: str) -> list[str]:
    text = (ROOT / "docs" / "footprint.md").read_text()
    return [m.group(2) for m in FENCE.finditer(text) if m.group(1) == lang]


def test_the_footprint_python_example_runs_as_written() -> None:
    (code,) = [b for b in _footprint_blocks("python") if "footprint=(1.0, 0.7)" in b]
    code += "\nassert r.success and abs(r.length - 39.657) < 1e-3, (r.success, r.reason)\n"
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]


def test_the_footprint_commands_run_as_written(tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.chdir(ROOT)
    (block,) = [b for b in _footprint_blocks("bash") if "footprint=1.0x0.7" in b]
    commands = [shlex.split(c) for c in block.replace("\\\n", " ").splitlines() if c.startswith("agv-aco ")]
    assert len(commands) == 2
    for words in commands:
        words = [w.replace("results/", f"{tmp_path}/") for w in words]
        assert main([*words[1:], *(["--workers", "1", "--quiet"] if words[1] == "evaluate" else [])]) == 0
        text = capsys.readouterr().out
        assert "no safe path" not in text and "no path" not in text
    assert "100% [21, 100]" in text  # both footprint-aware runs reached the goal without a collision


def test_the_readmes_result_commands_parse_and_the_dynamic_claim_names_its_density() -> None:
    from envs.cli import build_parser

    text = (ROOT / "README.md").read_text()
    results = text[text.index("## Results"):]
    inline = [" ".join(c.split()) for c in re.findall(r"`(agv-aco [^`]+)`", results, re.S)]
    assert len(inline) >= 3
    parser = build_parser()
    for command in inline:
        parser.parse_args(shlex.split(command)[1:])  # argparse exits (a test failure) on a wrong flag
    dynamic = next(c for c in inline if "--dynamic" in c)
    assert "--density 0.15" in dynamic and "astar:local=dwa" in dynamic


def test_scripts_default_to_the_clones_subset_and_results() -> None:
    for script in sorted(p for p in (ROOT / "scripts").glob("*.py") if p.name != "script_paths.py"):
        text = script.read_text()
        assert '"shared"' not in text, f"{script.name} reads ../shared by default"
        assert not re.search(r'default=[^\n]*"docs', text) and 'default=ROOT / "docs"' not in text, \
            f"{script.name} writes into docs/ without --docs"


def test_bench_astar_runs_in_a_clone_on_the_subset() -> None:
    out = subprocess.run([sys.executable, "scripts/bench_astar.py", "--limit", "3", "--baseline", ""], cwd=ROOT,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "tests/data/movingai/scen" in out.stdout and out.stdout.count("100.00%") == 3


def test_the_ci_runs_exactly_the_readmes_test_command() -> None:
    readme = (ROOT / "README.md").read_text()
    (command,) = [line for _, body in [(0, m.group(2)) for m in FENCE.finditer(readme) if m.group(1) == "bash"]
                  for line in body.splitlines() if "pytest" in line]
    ci = (ROOT / ".ci" / "run").read_text().strip().splitlines()
    assert ci[-1] == command and "-n 2" in command  # the suite runs in parallel (pytest-xdist, a test dependency)
