"""The reproduction of section IV runs end to end at a tiny scale and writes every artefact."""

import json
from pathlib import Path

import pytest

import reproduce
from land import report


def test_the_tiny_reproduction_writes_every_artefact(tmp_path, capsys):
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
    assert "95% interval" in t1 and "LaND / Behavioural cloning: 95% interval" in t1
    assert "95% interval of the ratio" in t2
    land_row = next(line for line in t1.splitlines() if line.startswith("| LaND (ours)"))
    assert ", ".join(report.most_in_one_scene(r) for r in results["table1"]["land"]) in land_row
    (out / "table1.md").unlink()  # --report rebuilds the tables from results.json alone
    assert reproduce.main(["--report", str(out)]) == 0 and (out / "table1.md").read_text() == t1
    assert (out / "fig7.png").stat().st_size > 10_000
    assert results["times"]["total_min"] > 0
    stages = results["stage_seconds"]  # every stage ran once, and the parts' minutes are their sums
    assert len(stages) == 7 + 3 * 2 + 3 * 2 + 2 + 1 and all(v > 0 for v in stages.values())  # data, 3 methods, II, I
    parts = sum(v for k, v in results["times"].items() if k != "total_min")
    assert abs(parts - sum(stages.values()) / 60) < 0.01
    from tools import failure_places  # Table II's places: the counts are the drives' disengagements

    assert failure_places.main(["--run", str(out)]) == 0
    counts = capsys.readouterr().out.splitlines()[-1].split("|")[2:6]
    total = [sum(r[w]["disengagements"] for r in results["table2"]) for w in ("before", "after")]
    assert [int(counts[0]), int(counts[2])] == total and int(counts[1]) <= total[0] and int(counts[3]) <= total[1]
    assert failure_places.main(["--run", str(tmp_path / "no_run")]) == 2  # one line, no table
    refused = capsys.readouterr()
    assert "holds no finished reproduce.py run" in refused.err and len(refused.err.strip().splitlines()) == 1
    assert refused.out == ""
    data = tmp_path / "data" / "repro_tiny"
    assert {p.name for p in data.iterdir()} >= {"random", "by_land", "by_bc", "by_kendall", "table2_seed0"}


def test_a_finished_stage_is_skipped_and_an_interrupted_one_redone(tmp_path, monkeypatch):
    import collect
    from land.stages import step

    out, calls = tmp_path / "dataset", []

    def interrupted(cfg):
        out.mkdir()  # a partial dataset: it exists, but the stage never finished
        raise KeyboardInterrupt

    def stage(cfg):
        calls.append(cfg.km)
        out.mkdir(exist_ok=True)
        return 0

    def config(km):
        return collect.CollectConfig(sim=True, policy="random", km=km, out=str(out))

    monkeypatch.setattr(collect, "run", interrupted)
    with pytest.raises(KeyboardInterrupt):
        step(config(1.0), out, fresh=False)
    monkeypatch.setattr(collect, "run", stage)
    step(config(2.0), out, fresh=False)  # redone, although its output exists
    step(config(3.0), out, fresh=False)  # skipped: finished
    assert calls == [2.0]
    step(config(4.0), out, fresh=True)
    assert calls == [2.0, 4.0]
    assert (out.parent / "dataset.done").read_text().split() == ["collect.py", "--sim", "--policy", "random",
                                                                "--km", "4.0", "--out", str(out)]


def test_a_bad_stage_config_is_refused_before_its_output_is_touched(tmp_path):
    import train
    from land.stages import step

    run = tmp_path / "run"
    run.mkdir()
    (run / "model.safetensors").write_text("an earlier run's")
    with pytest.raises(SystemExit, match="train.py: error: --steps must be >= 1, not 0"):
        step(train.TrainConfig(data=["x"], steps=0, out=str(run)), run / "model.safetensors", fresh=True)
    assert (run / "model.safetensors").read_text() == "an earlier run's"


def test_a_redone_stage_replaces_its_own_run_and_results(small_dataset, tmp_path):
    """train.py and evaluate.py refuse to overwrite without --overwrite: the stages that redo pass it."""
    import evaluate
    from land.stages import step

    run, where = tmp_path / "runs" / "land_seed0", tmp_path / "results" / "table1_seed0"
    train_config = reproduce.train_config("land", [str(small_dataset)], run, reproduce.TINY, seed=0, steps=2)
    eval_config = reproduce.evaluate_config(["straight"], 0.03, evaluate.TEST_SEED_BASE, where, reproduce.TINY)
    for fresh in (False, True):  # finished, then redone
        step(train_config, run / "model.safetensors", fresh)
        step(eval_config, where / "results.json", fresh)
        assert (run / "log.jsonl").read_text() != "stale" and (where / "table.md").read_text() != "stale"
        (run / "log.jsonl").write_text("stale")  # what the redo must replace
        (where / "table.md").write_text("stale")


def test_the_paper_scale_trains_each_seeds_land_longer_and_jittered_but_not_the_bootstrap(tmp_path):
    """docs/results.md's decision: 16000 steps and colour jitter 0.2 for each seed's LaND; the bootstrap
    LaND, which records the shared data, keeps the paper's 8000 steps and no jitter."""
    seeds = reproduce.train_config("land", ["d"], tmp_path, reproduce.PAPER, seed=1)
    bootstrap = reproduce.train_config("land", ["d"], tmp_path, reproduce.PAPER, seed=0, bootstrap=True)
    bc = reproduce.train_config("bc", ["d"], tmp_path, reproduce.PAPER, seed=1)
    assert (seeds.steps, seeds.colour_jitter) == (16000, 0.2)
    assert (bootstrap.steps, bootstrap.colour_jitter) == (8000, 0.0)
    assert (bc.steps, bc.colour_jitter) == (3000, 0.0)


def fake_stages(monkeypatch, seen: list) -> None:
    """collect, train and evaluate's run(config) record their config and run nothing; each config's
    printed command line, parsed by the script's own parser, gives that config back."""
    import collect
    import evaluate
    import train
    from land import config

    def fake(module):
        def run(cfg):
            assert config.parse(type(cfg), config.argv(cfg)) == cfg
            seen.append((module.__name__, cfg))
            Path(cfg.out).mkdir(parents=True, exist_ok=True)
            return 0
        return run

    for module in (collect, train, evaluate):
        monkeypatch.setattr(module, "run", fake(module))


def test_algorithm1_passes_overwrite_to_the_stages_it_redoes(tmp_path, monkeypatch):
    import algorithm1

    seen = []
    fake_stages(monkeypatch, seen)
    algorithm1.run(algorithm1.QUICK, tmp_path / "data", tmp_path / "runs", tmp_path / "results", fresh=True)
    assert [script for script, _ in seen] == ["collect"] * 3 + ["train", "collect", "train", "evaluate"]
    assert all(args.overwrite for script, args in seen if script != "collect")


def test_algorithm1_seed_and_set_move_the_scenes_and_change_the_scale(tmp_path, monkeypatch):
    import algorithm1

    seen = []
    fake_stages(monkeypatch, seen)
    monkeypatch.chdir(tmp_path)
    assert algorithm1.main(["--quick", "--seed", "2", "--set", "rounds=2", "noisy_km=0.2", "--jobs", "1"]) == 0
    scripts = [script for script, _ in seen]
    assert scripts == ["collect"] * 4 + ["train"] + ["collect", "train"] * 2 + ["evaluate"]
    first_scenes = [args.seed for script, args in seen if script == "collect"]
    # every band moved by 2 x 1000; the random data's two parts 500 scenes apart; rounds 100 apart
    assert first_scenes == [3000, 3500, 22000, 32000, 42000, 42100]
    assert [args.km for script, args in seen if script == "collect"][:2] == [5.0, 5.0]  # QUICK's 10 km in two
    assert [args.seed for script, args in seen if script == "evaluate"] == [102000]
    assert {args.seed for script, args in seen if script == "train"} == {2}
    for bad in (["--set", "rounds"], ["--set", "rounds=two"], ["--set", "nonsense=1"], ["--jobs", "0"]):
        with pytest.raises(SystemExit) as e:
            algorithm1.main(["--quick", *bad])
        assert e.value.code == 2


def test_reproduce_encoder_reaches_every_methods_training_and_its_own_name(tmp_path, monkeypatch):
    seen = []
    fake_stages(monkeypatch, seen)
    with pytest.raises(OSError):  # the fake evaluations write no results.json: every training ran before
        reproduce.main(["--tiny", "--encoder", "patch_cnn", "--root", str(tmp_path), "--seeds", "1"])
    trained = [args for script, args in seen if script == "train"]
    assert {args.method for args in trained} == {"land", "bc", "kendall"}
    assert {args.encoder for args in trained} == {"patch_cnn"}
    assert all("repro_tiny_patch_cnn" in args.out for args in trained)
    with pytest.raises(SystemExit) as e:
        reproduce.main(["--tiny", "--encoder", "resnet"])
    assert e.value.code == 2


def test_table2_finetunes_as_the_scale_says_and_paper_finetuning_as_the_paper(tmp_path, monkeypatch):
    """docs/results.md's decision for Table II at the paper's scale: half of each batch from the new run,
    lr 3e-5, kept 0.7 of the way from the start (WiSE-FT); no other training takes them. --paper-finetuning: the
    paper's, under a name of its own."""
    seen = []
    fake_stages(monkeypatch, seen)
    cases = (([], "repro", (0.5, 3e-5, 0.7)), (["--paper-finetuning"], "repro_paperft", (0, 1e-4, 1)))
    for extra, name, wanted in cases:
        seen.clear()
        with pytest.raises(OSError):  # the fake evaluations write no results.json: every training ran before
            reproduce.main(["--seeds", "1", "--root", str(tmp_path), *extra])
        trained = [args for script, args in seen if script == "train"]
        table2 = [args for args in trained if args.out.endswith("land_seed0_finetuned")]
        assert len(table2) == 1 and (table2[0].newest_share, table2[0].lr, table2[0].wise) == wanted
        assert Path(table2[0].out).parent.name == name and len(trained) == 8  # 3 bootstrap, 5 of the seed
        assert all((args.newest_share, args.lr, args.wise) == (0, 1e-4, 1) for args in trained if args not in table2)


def test_most_in_one_scene_counts_where_each_disengagement_happened():
    """A trajectory that carries on into the next scene counts where it ended; ties go to the first scene."""
    def t(first, last, dis=True):
        return {"metres": 5.0, "disengaged": dis, "reason": 3, "scene": first, "last_scene": last}

    trajectories = [t(7, 7), t(7, 8), t(8, 8), t(8, 9), t(9, 9), t(9, 9, dis=False)]
    run = report.summarise("land", trajectories)
    assert run["disengagements"] == 5 and report.most_in_one_scene(run) == "2/5 (8)"
    assert report.most_in_one_scene(report.summarise("land", trajectories[:1])) == "1/1 (7)"
    assert report.most_in_one_scene(report.summarise("land", [t(1, 1, dis=False)])) == "-"
    no_scene = [{"metres": 5.0, "disengaged": True, "reason": 3}]  # from a recording (report.from_datasets)
    assert report.most_in_one_scene(report.summarise("rec", no_scene)) == "-"


def test_the_next_rounds_drive_finetune_and_give_every_method_of_a_seed_its_data(tmp_path):
    """--next-round-km, --next-rounds: the seed's LaND drives and records on sidewalks of its own, is finetuned
    on everything plus that, and the finetuned model drives the next round; Table I drives the last model, the
    seed's baselines train on the same data, and Table II starts from that model and finetunes on that data
    plus its own run. --gamma: every drive, recording or test, plans with it; --land-steps and --colour-jitter:
    the seed's LaND trainings take them, the bootstrap LaND (which records the shared data) does not.
    --table2-km: both of Table II's drives take it, Table I's do not."""
    assert reproduce.main(["--tiny", "--seeds", "1", "--next-round-km", "0.05", "--next-rounds", "2",
                           "--gamma", "200", "--land-steps", "70", "--colour-jitter", "0.2", "--table2-km", "0.1",
                           "--root", str(tmp_path)]) == 0
    name = "repro_tiny_next0.05km_rounds2_gamma200_steps70_jitter0.2_table20.1km"
    data, runs = tmp_path / "data" / name, tmp_path / "runs" / name
    first = runs / "land_seed0" / "model.safetensors"
    recorded, tuned = data / "next_round_seed0", runs / "land_seed0_next_round" / "model.safetensors"
    recorded2, tuned2 = data / "next_round2_seed0", runs / "land_seed0_next_round2" / "model.safetensors"

    def done(path):  # the command line a finished stage ran, from its marker
        return (path.parent / (path.name + ".done")).read_text()

    assert f"land={first}" in done(recorded) and f"--seed {reproduce.NEXT_ROUND_SEED} " in done(recorded)
    assert f"land={tuned}" in done(recorded2)  # the second round drives the first round's model
    assert f"--seed {reproduce.NEXT_ROUND_SEED + reproduce.SCENES_PER_ROUND} " in done(recorded2)
    assert (recorded / "meta" / "info.json").exists() and (recorded2 / "meta" / "info.json").exists()
    assert f"--init {first}" in done(tuned) and str(recorded) in done(tuned) and str(recorded2) not in done(tuned)
    assert f"--init {tuned}" in done(tuned2) and str(recorded) in done(tuned2) and str(recorded2) in done(tuned2)
    for method in ("bc", "kendall"):
        assert str(recorded) in done(runs / f"{method}_seed0" / "model.safetensors")
        assert str(recorded2) in done(runs / f"{method}_seed0" / "model.safetensors")
    results = json.loads((tmp_path / "results" / name / "results.json").read_text())
    assert results["settings"]["next_round_km"] == 0.05 and results["settings"]["next_rounds"] == 2
    assert results["table1"]["land"][0]["checkpoint"] == str(tuned2)
    table2 = done(runs / "land_seed0_finetuned" / "model.safetensors")
    assert f"--init {tuned2}" in table2 and str(recorded2) in table2
    assert f"land={tuned2}" in done(data / "table2_seed0")
    after = tmp_path / "results" / name / "table2_seed0" / "results.json"
    assert "--km 0.1 " in done(data / "table2_seed0") and "--km 0.1 " in done(after)
    assert "--km 0.1 " not in done(tmp_path / "results" / name / "table1_seed0" / "results.json")
    assert results["settings"]["table2_km"] == 0.1
    drives = [recorded, recorded2, data / "random", data / "by_land", data / "table2_seed0",
              tmp_path / "results" / name / "table1_seed0" / "results.json"]
    gammas = [(words := done(path).split())[words.index("--gamma") + 1] for path in drives]
    assert gammas == ["200.0"] * len(drives) and results["settings"]["gamma"] == 200
    assert "--steps 70 " in done(first) and "--steps 70 " not in done(runs / "bootstrap_land" / "model.safetensors")
    seeds_land = [first, tuned, tuned2, runs / "land_seed0_finetuned" / "model.safetensors"]
    assert all("--colour-jitter 0.2 " in done(path) for path in seeds_land)
    assert "--colour-jitter" not in done(runs / "bootstrap_land" / "model.safetensors")


def test_a_next_round_longer_than_its_scenes_is_refused(tmp_path, capsys):
    assert reproduce.main(["--tiny", "--next-round-km", "30", "--root", str(tmp_path)]) == 2
    assert "at most 25 km" in capsys.readouterr().err and not (tmp_path / "data").exists()
