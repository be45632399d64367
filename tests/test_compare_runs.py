"""tools/compare_runs.py: the ablation table's figures from evaluate.py's results.json, and one line
for a row that is not there."""

import json

from tools import compare_runs


def _results(path, land, straight):
    """A results.json as evaluate.py writes it: (metres, disengaged) trajectories per policy."""
    path.mkdir(parents=True)
    rows = [{"policy": name, "trajectories_list": [{"metres": m, "disengaged": d} for m, d in runs]}
            for name, runs in (("straight", straight), ("land (land_round1)", land))]
    (path / "results.json").write_text(json.dumps(rows))


def test_the_table_has_each_seeds_average_and_the_worst_ratio(tmp_path, capsys):
    straight = [(10.0, True)] * 4  # 10 m per disengagement on every seed
    _results(tmp_path / "a0", [(30.0, True), (30.0, True)], straight)  # 30 m
    _results(tmp_path / "a1", [(50.0, True), (150.0, False)], straight)  # 200 m over 1 disengagement
    _results(tmp_path / "b0", [(15.0, True)] * 4, straight)
    _results(tmp_path / "b1", [(20.0, True)] * 4, straight)
    assert compare_runs.main(["--row", f"a={tmp_path}/a{{K}}", f"b={tmp_path}/b{{K}}", "--seeds", "0", "1"]) == 0
    rows = [line.split(" | ") for line in capsys.readouterr().out.splitlines()[2:]]
    assert rows[0][1:3] == ["30.0 (2)", "200.0 (1)"] and rows[0][3].startswith("115.0 (")
    assert rows[0][4].startswith("3.00x, 11.50x")  # the worst seed 30 / 10; the mean 115 / 10
    assert rows[1][1:3] == ["15.0 (4)", "20.0 (4)"] and rows[1][4].startswith("1.50x, 1.75x")


def test_a_missing_policy_is_one_line(tmp_path, capsys):
    _results(tmp_path / "a0", [(30.0, True)], [(10.0, True)])
    assert compare_runs.main(["--row", f"a={tmp_path}/a{{K}}", "--seeds", "0", "--policy", "bc"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "no policy 'bc'" in err


def test_two_drives_pool_and_the_policy_can_name_the_seed(tmp_path, capsys):
    """DIR1+DIR2 pools the trajectories of two drives; {K} in --policy picks each seed's model of one
    evaluation; --baseline '' leaves the ratio column out."""
    for drive, metres in (("first", 30.0), ("second", 90.0)):
        path = tmp_path / drive
        path.mkdir()
        rows = [{"policy": f"land (seed{k})",
                 "trajectories_list": [{"metres": metres * (k + 1), "disengaged": True, "reason": 1 + 2 * k}]}
                for k in (0, 1)]
        (path / "results.json").write_text(json.dumps(rows))
    assert compare_runs.main(["--row", f"pooled={tmp_path}/first+{tmp_path}/second", "--seeds", "0", "1",
                              "--policy", "land (seed{K})", "--baseline", "", "--reasons"]) == 0
    header, _, row = capsys.readouterr().out.splitlines()
    assert "straight" not in header and row.endswith("| collision 2, driveway 2 |")  # seed 0's 1s, seed 1's 3s
    assert row.split(" | ")[1:3] == ["60.0 (2)", "120.0 (2)"]  # (30 + 90) / 2, (60 + 180) / 2
    assert compare_runs.main(["--row", f"first={tmp_path}/first", f"other={tmp_path}/second::land (seed{{K}})",
                              "--seeds", "1", "--policy", "land (seed0)", "--baseline", ""]) == 0
    rows = [line.split(" | ") for line in capsys.readouterr().out.splitlines()[2:]]
    assert rows[0][1] == "30.0 (1)" and rows[1][1] == "180.0 (1)"  # NAME=DIR::POLICY: that row's own policy
