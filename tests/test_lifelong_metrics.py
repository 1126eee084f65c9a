"""LIBERO's lifelong metrics against values computed by hand, and results files that are wrong, named exactly."""

from __future__ import annotations

import json

import pytest

from roboreel.cli.main import main as reel
from roboreel.learn.lifelong.metrics import clamped, load_results, metrics, parse_results, rollout_noise

# Three stages, the first with two tasks. By hand (S = 3):
#   a: during 0.2 0.8 0.6 0.4 -> clamped after its peak 0.2 0.8 0.8 0.8: FWT 0.65 (0.5 unclamped);
#      NBT mean(0.8 - 0.6, 0.8 - 0.4) = 0.3; AUC (0.65 + 0.6 + 0.4) / 3 = 0.55
#   b: during flat 0.5: FWT 0.5; NBT mean(0.3, 0.0) = 0.15; AUC (0.5 + 0.2 + 0.5) / 3 = 0.4
#   c: during 0.0 0.6 0.3 -> 0.0 0.6 0.6: FWT 0.4; NBT 0.6 - 0.3 = 0.3; AUC (0.4 + 0.3) / 2 = 0.35
#   d: during 0.1 0.2 0.9: FWT 0.4; NBT undefined (last stage); AUC 0.4
#   over the run: FWT 0.4875, NBT mean(0.3, 0.15, 0.3) = 0.25, AUC 0.425
THREE_STAGES = {
    "stages": [
        {"tasks": ["a", "b"], "during": {"a": [0.2, 0.8, 0.6, 0.4], "b": [0.5, 0.5, 0.5, 0.5]}, "after": {}},
        {"tasks": ["c"], "during": {"c": [0.0, 0.6, 0.3]}, "after": {"a": 0.6, "b": 0.2}},
        {"tasks": ["d"], "during": {"d": [0.1, 0.2, 0.9]}, "after": {"a": 0.4, "b": 0.5, "c": 0.3}},
    ]
}
BY_HAND = {
    "a": (0.65, 0.3, 0.55),
    "b": (0.5, 0.15, 0.4),
    "c": (0.4, 0.3, 0.35),
    "d": (0.4, None, 0.4),
}


def _write(tmp_path, data, name="results.json"):
    path = tmp_path / name
    path.write_text(json.dumps(data))
    return path


def test_values_after_the_peak_are_clamped_to_it_and_those_before_are_kept():
    assert clamped((0.2, 0.8, 0.6, 0.4)) == [0.2, 0.8, 0.8, 0.8]
    assert clamped((0.3, 0.1, 0.5, 0.5, 0.2)) == [0.3, 0.1, 0.5, 0.5, 0.5]


def test_metrics_match_the_hand_computed_values(tmp_path):
    result = metrics(load_results(_write(tmp_path, THREE_STAGES)))
    for task, (fwt, nbt, auc) in BY_HAND.items():
        got = result.tasks[task]
        assert got.fwt == pytest.approx(fwt) and got.auc == pytest.approx(auc), task
        assert (got.nbt is None) if nbt is None else got.nbt == pytest.approx(nbt), task
    assert (result.fwt, result.nbt, result.auc) == pytest.approx((0.4875, 0.25, 0.425))


def test_reel_lifelong_metrics_prints_the_issue_format_as_json(tmp_path, capsys):
    assert reel(["lifelong", "metrics", str(_write(tmp_path, THREE_STAGES)), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"fwt", "nbt", "auc", "tasks"} and set(out["tasks"]) == set(BY_HAND)
    assert out["auc"] == pytest.approx(0.425) and out["tasks"]["d"]["nbt"] is None
    assert out["tasks"]["a"] == pytest.approx({"fwt": 0.65, "nbt": 0.3, "auc": 0.55})


def test_rollout_noise_is_the_binomial_spread_of_the_rates_it_is_measured_from():
    one = parse_results({"stages": [{"tasks": ["a"], "during": {"a": [0.5]}}]})
    for rollouts in (10, 40):  # FWT is the one rate: sqrt(p (1 - p) / n)
        noise = rollout_noise(one, rollouts, draws=4000)
        assert noise["fwt"] == pytest.approx((0.25 / rollouts) ** 0.5, rel=0.05) and noise["nbt"] is None
    sure = parse_results({"stages": [{"tasks": ["a"], "during": {"a": [0.0, 1.0]}},
                                     {"tasks": ["b"], "during": {"b": [1.0]}, "after": {"a": 0.0}}]})  # fmt: skip
    assert rollout_noise(sure, 10, draws=200) == {"fwt": 0.0, "nbt": 0.0, "auc": 0.0}, "0 and 1 are drawn as such"
    three = parse_results(THREE_STAGES)
    few, many = rollout_noise(three, 10), rollout_noise(three, 1000)
    assert 0 < many["auc"] < few["auc"] / 5 and 0 < many["nbt"] < few["nbt"] / 5


def test_reel_lifelong_metrics_says_the_rollout_noise_of_a_file_that_holds_its_protocol(tmp_path, capsys):
    path = _write(tmp_path, {**THREE_STAGES, "protocol": {"rollouts": 10}})
    assert reel(["lifelong", "metrics", str(path)]) == 0
    out = " ".join(capsys.readouterr().out.split())
    expected = rollout_noise(parse_results(THREE_STAGES), 10)
    assert f"rollout noise (10 rollouts an evaluation, training held fixed): AUC ± {expected['auc']:.3f}" in out


def test_several_files_give_the_mean_and_standard_error(tmp_path, capsys):
    other = json.loads(json.dumps(THREE_STAGES))
    other["stages"][0]["during"]["b"] = [1.0, 1.0, 1.0, 1.0]  # FWT_b 1.0: the run's FWT 0.6125
    files = [str(_write(tmp_path, THREE_STAGES, "s0.json")), str(_write(tmp_path, other, "s1.json"))]
    assert reel(["lifelong", "metrics", *files, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["fwt"]["mean"] == pytest.approx((0.4875 + 0.6125) / 2)
    assert out["fwt"]["stderr"] == pytest.approx(0.0625)  # std 0.0884 of two values over sqrt(2)
    assert reel(["lifelong", "metrics", *files]) == 0
    assert "standard error" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("broken", "message"),
    [
        (lambda d: d["stages"][1]["after"].pop("b"), "stage 2, task 'b': missing from \"after\""),
        (lambda d: d["stages"][2]["during"].pop("d"), "stage 3, task 'd': missing from \"during\""),
        (lambda d: d["stages"][1]["during"].update(c=[0.2, "x"]), "stage 2, task 'c', during[1]"),
        (lambda d: d["stages"][1]["during"].update(c=[]), "stage 2, task 'c': \"during\" must be a non-empty"),
        (lambda d: d["stages"][2]["tasks"].append("a"), "stage 3: task 'a' is learned more than once"),
        (lambda d: d["stages"][0]["after"].update(z=0.5), "stage 1, task 'z': in \"after\""),
        (lambda d: d["stages"][2]["after"].update(a=1.5), "stage 3, task 'a', after"),
        (lambda d: d.update(stages=[]), "at least one stage"),
    ],
)
def test_a_malformed_file_is_refused_naming_its_stage_and_task(tmp_path, capsys, broken, message):
    data = json.loads(json.dumps(THREE_STAGES))
    broken(data)
    path = _write(tmp_path, data)
    assert reel(["lifelong", "metrics", str(path)]) == 2
    err = " ".join(capsys.readouterr().err.split())
    assert str(path) in err and message in err


def test_a_file_that_is_not_json_says_where(tmp_path, capsys):
    path = tmp_path / "results.json"
    path.write_text('{"stages": [')
    assert reel(["lifelong", "metrics", str(path)]) == 2
    assert "not JSON" in capsys.readouterr().err
