"""The reproduction of section IV runs end to end at a tiny scale and writes every artefact."""

import json

import reproduce


def test_the_tiny_reproduction_writes_every_artefact(tmp_path):
    assert reproduce.main(["--tiny", "--root", str(tmp_path)]) == 0
    out = tmp_path / "results" / "repro_tiny"
    results = json.loads((out / "results.json").read_text())
    assert set(results["table1"]) == {"land", "bc", "kendall"}
    assert all(len(runs) == 2 for runs in results["table1"].values())  # two training seeds at this scale
    assert len(results["table2"]) == 2
    t1, t2 = (out / "table1.md").read_text(), (out / "table2.md").read_text()
    assert "LaND (ours)" in t1 and "Behavioural cloning" in t1 and "Kendall et al." in t1 and "87.5" in t1
    assert "Straight ahead" in t1 and results["straight"]["distance_m"] > 0
    assert "LaND with finetuning" in t2 and "218.3" in t2
    assert (out / "fig7.png").stat().st_size > 10_000
    assert results["times"]["total_min"] > 0
    data = tmp_path / "data" / "repro_tiny"
    assert {p.name for p in data.iterdir()} >= {"random", "by_land", "by_bc", "by_kendall", "table2_seed0"}


def test_a_finished_stage_is_skipped_and_an_interrupted_one_redone(tmp_path):
    from algorithm1 import step

    out, calls = tmp_path / "dataset", []

    def interrupted(argv):
        out.mkdir()  # a partial dataset: it exists, but the stage never finished
        raise KeyboardInterrupt

    def stage(argv):
        calls.append(argv)
        out.mkdir(exist_ok=True)
        return 0

    try:
        step("collect", interrupted, [], out, fresh=False)
    except KeyboardInterrupt:
        pass
    step("collect", stage, ["a"], out, fresh=False)  # redone, although its output exists
    step("collect", stage, ["b"], out, fresh=False)  # skipped: finished
    assert calls == [["a"]]
    step("collect", stage, ["c"], out, fresh=True)
    assert calls == [["a"], ["c"]]
