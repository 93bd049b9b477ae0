from pathlib import Path

import numpy as np
import pytest

from agv_aco import plan
from agv_aco.maps import (
    MapFormatError,
    default_map,
    load_map,
    random_map,
    read_movingai_map,
    read_scenarios,
    save_map,
)

ROOT = Path(__file__).resolve().parents[1]


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_movingai_passability(tmp_path):
    p = write(tmp_path, "a.map", "type octile\nheight 2\nwidth 4\nmap\n.GS@\nOTW.\n")
    g = read_movingai_map(p)
    assert g.occupancy.tolist() == [[False, False, False, True], [True, True, True, False]]
    assert g.name == "a"


@pytest.mark.parametrize(
    "text, line, expected",
    [
        ("typo octile\nheight 2\nwidth 2\nmap\n..\n..\n", 1, "expected 'type octile'"),
        ("type octile\nheight x\nwidth 2\nmap\n..\n..\n", 2, "expected an integer height"),
        ("type octile\nwidth 2\nmap\n..\n..\n", 3, "expected 'height <integer>'"),
        ("type octile\nheight 2\nwidth 2\nmop\n..\n..\n", 4, "expected 'map'"),
        ("type octile\nheight 2\nwidth 3\nmap\n...\n..\n", 6, "expected a row of 3 characters"),
        ("type octile\nheight 3\nwidth 2\nmap\n..\n..\n", 7, "expected 3 map rows"),
        ("type octile\nheight 0\nwidth 2\nmap\n", 2, "positive height"),
    ],
)
def test_malformed_movingai_names_file_line_and_expectation(tmp_path, text, line, expected):
    p = write(tmp_path, "bad.map", text)
    with pytest.raises(MapFormatError, match=expected) as info:
        load_map(p)
    assert info.value.line == line
    assert str(p) in str(info.value) and f":{line}:" in str(info.value)


def test_text_map_round_trip_and_errors(tmp_path):
    g = random_map(7, 9, 0.3, seed=1)
    for name in ("g.txt", "g.map"):
        save_map(g, tmp_path / name)
        back = load_map(tmp_path / name)
        assert np.array_equal(back.occupancy, g.occupancy)
    p = write(tmp_path, "sep.txt", "# comment\n0 1 0\n0,0,1\n")
    assert load_map(p).occupancy.tolist() == [[False, True, False], [False, False, True]]
    with pytest.raises(MapFormatError, match=r"short\.txt:3: expected a row of 3 cells"):
        load_map(write(tmp_path, "short.txt", "000\n010\n01\n"))
    with pytest.raises(MapFormatError, match=r"x\.txt:1: expected only 0"):
        load_map(write(tmp_path, "x.txt", "0x0\n"))
    with pytest.raises(MapFormatError, match="found none"):
        load_map(write(tmp_path, "empty.txt", "# nothing\n"))
    with pytest.raises(FileNotFoundError, match="nope.map"):
        load_map(tmp_path / "nope.map")


def test_random_map_is_seeded_connected_and_exact_density():
    a, b, c = random_map(20, 20, 0.3, seed=5), random_map(20, 20, 0.3, seed=5), random_map(20, 20, 0.3, seed=6)
    assert np.array_equal(a.occupancy, b.occupancy)
    assert not np.array_equal(a.occupancy, c.occupancy)
    assert a.occupancy.sum() == 120
    assert not a.occupancy[0, 0] and not a.occupancy[19, 19]
    assert plan(a, (0, 0), (19, 19)).success
    with pytest.raises(ValueError, match="density"):
        random_map(10, 10, 1.2)
    with pytest.raises(ValueError, match="no connected"):
        random_map(10, 10, 0.95, seed=0, max_tries=5)


def test_default_map_file_matches_generator():
    g = default_map()
    assert np.array_equal(load_map(ROOT / "maps" / "default-20x20.map").occupancy, g.occupancy)
    assert plan(g, (0, 0), (19, 19)).length == pytest.approx(33.3137085, abs=1e-6)


def test_all_project_maps_load():
    for p in sorted((ROOT / "maps").glob("*.map")):
        g = load_map(p)
        assert g.height >= 5 and g.width >= 5


def test_read_scenarios(tmp_path):
    p = write(tmp_path, "a.scen", "version 1\n0\tm.map\t4\t3\t1\t2\t3\t0\t3.41421356\n")
    (s,) = read_scenarios(p)
    assert s.start == (2, 1) and s.goal == (0, 3) and s.optimal_length == pytest.approx(3.41421356)
    assert s.tolerance == 1e-6
    p = write(tmp_path, "b.scen", "version 1.0\n3 m.map 4 3 1 2 3 0 12.90\n3 m.map 4 3 1 2 3 1 2.00\n")
    assert [s.tolerance for s in read_scenarios(p)] == [0.005, 0.005]
    p = write(tmp_path, "g.scen", "version 1\n3\tm.map\t4\t3\t1\t2\t3\t0\t12.9\n3\tm.map\t4\t3\t1\t2\t3\t0\t294.764\n")
    assert [s.tolerance for s in read_scenarios(p)] == pytest.approx([1e-4, 1e-3])
    with pytest.raises(MapFormatError, match=r"c\.scen:2: expected 9 fields"):
        read_scenarios(write(tmp_path, "c.scen", "version 1\n1 2 3\n"))
    with pytest.raises(MapFormatError, match="expected 'version 1'"):
        read_scenarios(write(tmp_path, "d.scen", "hello\n"))
