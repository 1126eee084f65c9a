"""The lifelong protocol's settings: DART-perturbed demonstrations, and a run's saved protocol read back on resume."""

from __future__ import annotations

import json
from dataclasses import replace

import pytest

from roboreel.cli.main import build_parser
from roboreel.cli.main import main as reel
from roboreel.learn.lifelong.protocol import Protocol


def test_perturbed_demonstrations_go_to_their_own_folder_with_reel_records_flags():
    plain = Protocol("suite_goal", "er")
    noisy = Protocol("suite_goal", "er", perturb=(0.003, 0.01, 0.5))
    assert plain.demos_folder() == "demos" and plain.record_flags() == []
    assert noisy.demos_folder() == "demos-perturbed-0.003-0.01-0.5"
    args = build_parser().parse_args(["record", "--task", "pick_place_cube", "--device", "scripted", "--out", "d",
                                      *noisy.record_flags()])  # fmt: skip
    assert (args.perturb_position, args.perturb_rotation, args.perturb_correlation) == (0.003, 0.01, 0.5)


def test_a_saved_protocol_reads_back_equal_and_one_saved_before_perturb_existed_as_unperturbed():
    noisy = Protocol("suite_goal", "lotus", perturb=(0.003, 0.01, 0.5))
    assert Protocol(**json.loads(json.dumps(noisy.to_dict()))) == noisy, "the JSON list back as the tuple"
    older = Protocol("suite_goal", "lotus").to_dict()
    del older["perturb"]
    assert Protocol(**older) == Protocol("suite_goal", "lotus")
    assert Protocol(**older) != noisy, "a perturbed run does not resume an unperturbed one"


@pytest.mark.parametrize("text", ["0.003,0.01", "a,b,c"])
def test_a_malformed_perturbation_is_refused_with_its_form(text, capsys):
    with pytest.raises(SystemExit):
        reel(["lifelong", "--suite", "suite_goal", "--out", "x", "--perturb", text])
    assert "POS,ROT,CORR, e.g. 0.003,0.01,0.5" in capsys.readouterr().err


def test_runs_that_differ_only_after_the_base_stage_share_it_and_no_others_do():
    er = Protocol("suite_goal", "er", base_steps=100, lifelong_demos=10)
    sweep = [replace(er, lifelong_demos=25), replace(er, lifelong_steps=7), replace(er, buffer_steps=3),
             replace(er, stages=2)]  # fmt: skip
    assert all(er.same_base(other) and other.same_base(er) for other in sweep)
    assert er.same_base(Protocol("suite_goal", "sequential", base_steps=100, lifelong_demos=25)), "its twin's"
    others = [Protocol("suite_goal", "lotus", base_steps=100), Protocol("suite_goal", "er", base_steps=50),
              Protocol("suite_goal", "er", base_steps=100, base_demos=20), Protocol("suite_goal", "er", base_steps=100,
              seed=1), Protocol("suite_goal", "er", base_steps=100, rollouts=3),
              Protocol("libero_goal", "er", base_steps=100)]  # fmt: skip
    assert not any(er.same_base(other) for other in others)
