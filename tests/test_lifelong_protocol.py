"""The lifelong protocol's settings: DART-perturbed demonstrations, and a run's saved protocol read back on resume."""

from __future__ import annotations

import json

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
