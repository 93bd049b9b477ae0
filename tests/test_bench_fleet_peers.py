"""scripts/bench_fleet_peers.py's harness, with stand-in peer programs (this test's own scripts, not lacam3 or
MAPF-LNS2): the arguments each peer gets, its solution read and checked here (a conflicting one is a failure, a
missing one a failure with the peer's last words), the rows, and the record that is never overwritten."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from test_fleet_cli import _map, _scen
from test_fleet_solution_io import PAIRS, ROWS, _lacam_text, _lns_text

from agv_aco.fleet import FleetInstance, solve
from agv_aco.maps import resolve_map

ROOT = Path(__file__).resolve().parents[1]

#: a stand-in peer: records its argv, then copies the file named by its environment to the output its flags name
FAKE = """#!{python}
import shutil, sys, json
argv = sys.argv[1:]
json.dump(argv, open({log!r}, "a")); open({log!r}, "a").write("\\n")
flag = "-o" if {kind!r} == "lacam3" else "--outputPaths"
if {source!r}:
    shutil.copy({source!r}, argv[argv.index(flag) + 1])
else:
    print("Failed to find an initial solution")
"""


def _fake(tmp_path: Path, kind: str, source: str) -> tuple[Path, Path]:
    log = tmp_path / f"{kind}.argv"
    exe = tmp_path / f"fake-{kind}"
    exe.write_text(FAKE.format(python=sys.executable, log=str(log), kind=kind, source=source))
    exe.chmod(0o755)
    return exe, log


def _bench(tmp_path: Path):
    movingai = tmp_path / "bench" / "movingai"
    (movingai / "maps").mkdir(parents=True)
    (movingai / "scen").mkdir()
    m = _map(movingai / "maps", ROWS, name="tiny-4-4.map")
    s = _scen(movingai / "scen", m.name, 4, 4, PAIRS, name="tiny-4-4-random-1.scen")
    return tmp_path / "bench", FleetInstance.from_scen(s, len(PAIRS), map_grid=resolve_map(str(m)))


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "scripts/bench_fleet_peers.py", *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=600)


def test_peers_are_run_read_and_checked_and_the_record_is_kept(tmp_path) -> None:
    bench, inst = _bench(tmp_path)
    good = solve(inst, "pp", time_limit=10, seed=0)
    assert good.success
    lacam_file = tmp_path / "lacam3-solution.txt"
    lacam_file.write_text(_lacam_text(good.paths))
    broken = [list(p) for p in good.paths]
    broken[1] = [(3, 3)] + [(0, 0)] * 3  # a jump across the map
    lns_file = tmp_path / "lns2-solution.txt"
    lns_file.write_text(_lns_text(broken))
    lacam3, lacam3_log = _fake(tmp_path, "lacam3", str(lacam_file))
    lns2, lns2_log = _fake(tmp_path, "lns2", str(lns_file))
    out = tmp_path / "record.json"
    args = ["--bench-dir", str(bench), "--maps", "tiny-4-4", "--agents", "3", "--time-limits", "1.5", "--seeds", "1",
            "--ours", "pibt", "--lacam3", str(lacam3), "--lns2", str(lns2), "--out", str(out)]
    r = _run(*args)
    assert r.returncode == 0, r.stderr[-2000:]
    record = json.loads(out.read_text())
    rows = {row["solver"]: row for row in record["rows"]}
    assert set(rows) == {"ours pibt", "lacam3", "MAPF-LNS2"}
    lb = 6 + 6 + 5
    assert rows["lacam3"]["solved"] == "1/1"
    assert abs(rows["lacam3"]["median_ratio"] - good.stats["sum_of_loss"] / lb) < 1e-9
    assert rows["ours pibt"]["solved"] == "1/1" and rows["ours pibt"]["sum_of_loss_lb"] == lb
    assert rows["MAPF-LNS2"]["solved"] == "0/1"  # its solution conflicts: judged here, not believed
    (lns_run,) = [run for run in record["runs"] if run["solver"] == "MAPF-LNS2"]
    assert lns_run["conflicts"] > 0 and "move conflict" in lns_run["reason"]
    # each peer got the instance, the budget, the seed and (MAPF-LNS2) an unbounded anytime run
    (a,) = [json.loads(line) for line in lacam3_log.read_text().splitlines()]
    assert a[a.index("-N") + 1] == "3" and a[a.index("-t") + 1] == "1.5" and a[a.index("-s") + 1] == "0"
    assert a[a.index("-m") + 1].endswith("tiny-4-4.map") and a[a.index("-i") + 1].endswith("tiny-4-4-random-1.scen")
    (b,) = [json.loads(line) for line in lns2_log.read_text().splitlines()]
    assert b[b.index("-k") + 1] == "3" and b[b.index("--seed") + 1] == "0" and int(b[b.index("--maxIterations") + 1]) > 10**6
    assert set(record["manifest"]["peers"]) == {"lacam3", "lns2"}
    assert all(len(p["sha256"]) == 64 for p in record["manifest"]["peers"].values())
    before = out.read_text()
    again = _run(*args)
    assert again.returncode == 2 and "never overwritten" in again.stderr and out.read_text() == before


def test_a_peer_without_a_solution_and_bad_arguments(tmp_path) -> None:
    bench, _ = _bench(tmp_path)
    silent, _ = _fake(tmp_path, "lns2", "")
    out = tmp_path / "record.json"
    r = _run("--bench-dir", str(bench), "--maps", "tiny-4-4", "--agents", "3", "--time-limits", "1", "--seeds", "1",
             "--ours", "pibt", "--lns2", str(silent), "--out", str(out))
    assert r.returncode == 0, r.stderr[-2000:]
    (run,) = [x for x in json.loads(out.read_text())["runs"] if x["solver"] == "MAPF-LNS2"]
    assert not run["success"] and "Failed to find an initial solution" in run["reason"]
    assert _run("--lacam3", str(tmp_path / "missing"), "--out", str(tmp_path / "x.json")).returncode == 2
    assert _run("--time-limits", "0", "--out", str(tmp_path / "y.json")).returncode == 2
    bad = _run("--ours", "lacam:nonsense=1", "--out", str(tmp_path / "z.json"))
    assert bad.returncode == 2 and "--ours" in bad.stderr
