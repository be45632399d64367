"""tools/diagnose.py: the oracle and the model drive the same sidewalk, and both are reported."""

import json

from tools import diagnose


def test_the_oracle_and_the_model_both_drive_and_are_scored(small_checkpoint, tmp_path):
    out = tmp_path / "diagnose.json"
    assert diagnose.main(["--checkpoint", str(small_checkpoint), "--km", "0.02", "--num-samples", "16",
                          "--out", str(out)]) == 0
    r = json.loads(out.read_text())
    assert r["oracle"]["metres"] == r["model"]["metres"] == 20.0
    assert "on_policy_auroc" in r["model"] and "on_policy_auroc" not in r["oracle"]
    assert 0.0 <= r["model"]["on_policy_auroc"] <= 1.0 or r["model"]["on_policy_positive_rate"] in (0.0, 1.0)
    assert sum(r["model"]["reasons"].values()) == r["model"]["disengagements"]


def test_action_sensitivity_scores_every_constant_turn_on_every_image(small_checkpoint):
    from tools import action_sensitivity as A

    images = A.safe_drive_images(12, 100_000)
    assert images.shape == (12, 96, 192, 3) and images.float().std() > 10
    prob = A.sensitivity(str(small_checkpoint), images)
    assert prob.shape == (12, len(A.TURNS)) and ((prob > 0) & (prob < 1)).all()
