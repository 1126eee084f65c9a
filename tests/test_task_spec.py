"""Task files: LIBERO's BDDL and our YAML/TOML read to one checked ``TaskSpec``; bad files fail by name and line."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from roboreel.control.tasks.bddl import ARITY, LIBERO_ROBOT_X, load_bddl, parse_bddl
from roboreel.control.tasks.loader import dump_yaml, load_task_file, task_from_dict, task_to_dict
from roboreel.control.tasks.spec import PREDICATES, Entity, Predicate, Region, TaskSpec, TaskSpecError

DATA = Path(__file__).resolve().parent / "data" / "tasks"
DRAWER = DATA / "libero_open_drawer_bowl.bddl"

#: A small valid task; tests swap one section for a broken one.
MINIMAL = """\
(define (problem tiny)
  (:domain robosuite)
  (:language put the bowl on the plate)
  (:regions
    (bowl_region (:target table) (:ranges ((-0.1 -0.1 0.1 0.1))))
    (top_region (:target cabinet_1)))
  (:fixtures table - table cabinet_1 - wooden_cabinet)
  (:objects bowl_1 - bowl plate_1 - plate)
  (:init (On bowl_1 table_bowl_region))
  (:goal (And (On bowl_1 plate_1))))
"""


def expected_drawer_task() -> TaskSpec:
    def table_region(local: str, box: tuple[float, float, float, float], yaw: float) -> Region:
        return Region(f"kitchen_table_{local}", "kitchen_table", local, (box,), ((yaw, yaw),))

    def cabinet_region(local: str) -> Region:
        return Region(f"wooden_cabinet_1_{local}", "wooden_cabinet_1", local)

    return TaskSpec(
        name="LIBERO_Kitchen_Tabletop_Manipulation",
        language="open the top drawer of the cabinet and put the bowl in it",
        fixtures=(Entity("kitchen_table", "kitchen_table"), Entity("wooden_cabinet_1", "wooden_cabinet")),
        objects=(Entity("akita_black_bowl_1", "akita_black_bowl"), Entity("plate_1", "plate")),
        regions=(
            table_region("wooden_cabinet_init_region", (-0.01, -0.31, 0.01, -0.29), 3.141592653589793),
            table_region("akita_black_bowl_init_region", (-0.025, 0.075, 0.025, 0.125), 0.0),
            table_region("plate_init_region", (-0.025, 0.225, 0.025, 0.275), 0.0),
            cabinet_region("top_side"),
            cabinet_region("top_region"),
            cabinet_region("middle_region"),
            cabinet_region("bottom_region"),
        ),
        objects_of_interest=("wooden_cabinet_1", "akita_black_bowl_1"),
        init=(
            Predicate("On", ("akita_black_bowl_1", "kitchen_table_akita_black_bowl_init_region")),
            Predicate("On", ("plate_1", "kitchen_table_plate_init_region")),
            Predicate("On", ("wooden_cabinet_1", "kitchen_table_wooden_cabinet_init_region")),
        ),
        goal=(
            Predicate("Open", ("wooden_cabinet_1_top_region",)),
            Predicate("In", ("akita_black_bowl_1", "wooden_cabinet_1_top_region")),
        ),
        source=str(DRAWER),
        extra={"file_stem": "libero_open_drawer_bowl"},
        robot_x=LIBERO_ROBOT_X,
    )


def without_origin(spec: TaskSpec) -> TaskSpec:
    return dataclasses.replace(spec, source="", extra={})


def line_of(text: str, needle: str) -> int:
    return next(number for number, line in enumerate(text.splitlines(), start=1) if needle in line)


def minimal_with(old: str, new: str) -> str:
    assert old in MINIMAL
    return MINIMAL.replace(old, new)


# --- BDDL ----------------------------------------------------------------------------------------------------------


def test_libero_file_parses_to_exactly_the_expected_task():
    spec = load_bddl(DRAWER)
    assert spec == expected_drawer_task()
    assert spec.region("wooden_cabinet_1_top_region").ranges == ()


def test_libero_multiline_mixed_case_layout_parses_to_the_same_task():
    spec = load_bddl(DATA / "libero_open_drawer_bowl_multiline.bddl")
    assert without_origin(spec) == without_origin(expected_drawer_task())
    assert spec.extra["file_stem"] == "libero_open_drawer_bowl_multiline"


def test_turnon_is_canonicalised_and_an_empty_objects_section_is_allowed():
    spec = load_bddl(DATA / "libero_turn_on_stove.bddl")
    assert spec.goal == (Predicate("TurnOn", ("flat_stove_1",)),)
    assert spec.objects == ()
    assert spec.fixtures == (Entity("main_table", "table"), Entity("flat_stove_1", "flat_stove"))
    assert spec.region("flat_stove_1_cook_region").target == "flat_stove_1"


@pytest.mark.parametrize(
    "written, canonical",
    [
        ("on", "On"),
        ("IN", "In"),
        ("open", "Open"),
        ("CLOSE", "Close"),
        ("Turnon", "TurnOn"),
        ("turnoff", "TurnOff"),
        ("up", "Up"),
    ],
)
def test_any_capitalisation_of_a_predicate_maps_to_its_canonical_name(written, canonical):
    args = "bowl_1 plate_1" if ARITY[canonical] == 2 else "cabinet_1_top_region"
    spec = parse_bddl(minimal_with("(And (On bowl_1 plate_1))", f"(AND ({written} {args}))"))
    assert spec.goal == (Predicate(canonical, tuple(args.split())),)


def test_every_canonical_predicate_has_an_arity():
    assert set(ARITY) == set(PREDICATES)


def test_goal_without_and_and_shared_categories_and_comments():
    objects = "(:OBJECTS bowl_1 bowl_2 - bowl ; two bowls\n plate_1 - plate)"
    text = minimal_with("(:objects bowl_1 - bowl plate_1 - plate)", objects)
    spec = parse_bddl(text.replace("(:goal (And (On bowl_1 plate_1)))", "(:goal (On bowl_2 plate_1))"))
    assert spec.objects == (Entity("bowl_1", "bowl"), Entity("bowl_2", "bowl"), Entity("plate_1", "plate"))
    assert spec.goal == (Predicate("On", ("bowl_2", "plate_1")),)


@pytest.mark.parametrize(
    "ranges",
    [
        "(:ranges ((-0.1 -0.1 0.1 0.1)))",
        "(:ranges (-0.1 -0.1 0.1 0.1))",
        "(:ranges -0.1 -0.1 0.1 0.1)",
        "(:RANGES\n  (\n    (-0.1 -0.1 0.1 0.1)\n  )\n)",
    ],
)
def test_ranges_read_with_or_without_their_outer_parentheses(ranges):
    spec = parse_bddl(minimal_with("(:ranges ((-0.1 -0.1 0.1 0.1)))", ranges))
    assert spec.region("table_bowl_region").ranges == ((-0.1, -0.1, 0.1, 0.1),)


def test_several_ranges_and_yaw_ranges_are_kept_in_order():
    spec = parse_bddl(
        minimal_with(
            "(:ranges ((-0.1 -0.1 0.1 0.1)))",
            "(:ranges ((-0.1 -0.1 0.1 0.1) (0.2 0.2 0.3 0.3))) (:yaw_rotation ((0 1.5) (2 3)))",
        )
    )
    region = spec.region("table_bowl_region")
    assert region.ranges == ((-0.1, -0.1, 0.1, 0.1), (0.2, 0.2, 0.3, 0.3))
    assert region.yaw_ranges == ((0.0, 1.5), (2.0, 3.0))


def test_unknown_predicate_names_it_the_known_ones_and_the_line():
    text = minimal_with("(:init (On bowl_1 table_bowl_region))", "(:init\n  (Grasped bowl_1))")
    with pytest.raises(TaskSpecError) as error:
        parse_bddl(text, source="tiny.bddl")
    message = str(error.value)
    assert f"tiny.bddl:{line_of(text, 'Grasped')}:" in message
    assert "'Grasped'" in message and all(name in message for name in PREDICATES)


@pytest.mark.parametrize("goal, arity", [("(Open bowl_1 plate_1)", "1 argument,"), ("(On bowl_1)", "2 arguments")])
def test_wrong_arity_is_an_error(goal, arity):
    with pytest.raises(TaskSpecError, match=rf"tiny.bddl:\d+: .* takes {arity}"):
        parse_bddl(minimal_with("(On bowl_1 plate_1)", goal), source="tiny.bddl")


def test_undeclared_name_is_an_error_with_its_line_and_a_suggestion():
    text = minimal_with("(And (On bowl_1 plate_1))", "(And\n  (On bowl_1 plate_1)\n  (In bowl_1 top_region))")
    with pytest.raises(TaskSpecError) as error:
        parse_bddl(text, source="tiny.bddl")
    message = str(error.value)
    assert f"tiny.bddl:{line_of(text, '(In bowl_1')}:" in message
    assert "'top_region'" in message and "did you mean 'cabinet_1_top_region'" in message


def test_region_target_and_object_of_interest_must_be_declared():
    used = minimal_with("(:target cabinet_1)", "(:target shelf_1)")
    used = used.replace("(On bowl_1 plate_1)", "(In bowl_1 shelf_1_top_region)")
    with pytest.raises(TaskSpecError, match="targets 'shelf_1'"):
        parse_bddl(used)
    # unused, as libero_goal's bowl-drainer regions without a bowl drainer: dropped, as LIBERO ignores them
    spec = parse_bddl(minimal_with("(:target cabinet_1)", "(:target shelf_1)"))
    assert [r.name for r in spec.regions] == ["table_bowl_region"]
    with pytest.raises(TaskSpecError, match="object of interest 'mug_1'"):
        parse_bddl(minimal_with("(:init", "(:obj_of_interest mug_1) (:init"))


def test_duplicate_names_are_an_error():
    with pytest.raises(TaskSpecError, match="'plate_1' is declared twice"):
        parse_bddl(minimal_with("plate_1 - plate", "plate_1 - plate plate_1 - dish"))


@pytest.mark.parametrize(
    "old, new, needle",
    [
        # an extra ')' closes (define ...) early: blamed on the line where it did
        ("(:init (On bowl_1 table_bowl_region))", "(:init (On bowl_1 table_bowl_region)))", ":init"),
        # a missing ')' swallows the next section: blamed on the section left open
        ("(:objects bowl_1 - bowl plate_1 - plate)", "(:objects bowl_1 - bowl (plate_1 - plate)", ":objects"),
        (
            "(:regions\n    (bowl_region (:target table) (:ranges ((-0.1 -0.1 0.1 0.1))))",
            "(:regions\n    (bowl_region (:target table) (:ranges ((-0.1 -0.1 0.1 0.1)))",
            ":regions",
        ),
        # counts that only fail at the end of the file
        ("(On bowl_1 plate_1))))", "(On bowl_1 plate_1)))))", ":goal"),
        ("(On bowl_1 plate_1))))", "(On bowl_1 plate_1)))", "(define"),
    ],
)
def test_unbalanced_parentheses_name_the_line(old, new, needle):
    text = minimal_with(old, new)
    with pytest.raises(TaskSpecError, match=rf"tiny.bddl:{line_of(text, needle)}: .*unbalanced"):
        parse_bddl(text, source="tiny.bddl")


def test_missing_goal_is_an_error():
    with pytest.raises(TaskSpecError, match=r"missing required section \(:goal \.\.\.\)"):
        parse_bddl(minimal_with("  (:goal (And (On bowl_1 plate_1))))", ")"))


def test_empty_goal_and_unknown_section_are_errors():
    with pytest.raises(TaskSpecError, match="goal is empty"):
        parse_bddl(minimal_with("(And (On bowl_1 plate_1))", "(And)"))
    with pytest.raises(TaskSpecError, match="unknown section ':goals'"):
        parse_bddl(minimal_with("(:goal (And", "(:goals (And"))


def test_a_malformed_range_names_the_line():
    text = minimal_with("(-0.1 -0.1 0.1 0.1)", "(-0.1 -0.1 0.1)")
    with pytest.raises(TaskSpecError, match=rf"<string>:{line_of(text, ':ranges')}: .*4 numbers, got 3"):
        parse_bddl(text)


# --- our format and the entry point --------------------------------------------------------------------------------


def test_yaml_and_toml_files_load_to_equal_specs():
    from_yaml = load_task_file(DATA / "bowl_on_plate.yaml")
    from_toml = load_task_file(DATA / "bowl_on_plate.toml")
    assert dataclasses.replace(from_yaml, source="") == dataclasses.replace(from_toml, source="")
    assert from_yaml.source.endswith("bowl_on_plate.yaml")
    assert from_yaml.init[1] == Predicate("On", ("plate_1", "kitchen_table_plate_init_region"))
    assert from_yaml.region("kitchen_table_plate_init_region").yaw_ranges == ((-0.5, 0.5),)


def test_load_task_file_dispatches_bddl():
    assert load_task_file(DRAWER) == expected_drawer_task()


@pytest.mark.parametrize("path", [DRAWER, DATA / "libero_turn_on_stove.bddl", DATA / "bowl_on_plate.yaml"])
def test_dict_round_trip(path):
    spec = load_task_file(path)
    assert task_from_dict(task_to_dict(spec), source=spec.source) == spec


def test_yaml_dump_loads_back_to_an_equal_spec(tmp_path):
    spec = load_task_file(DRAWER)
    dumped = tmp_path / "drawer.yml"
    dumped.write_text(dump_yaml(spec))
    assert dataclasses.replace(load_task_file(dumped), source=spec.source) == spec
    assert "- Open(wooden_cabinet_1_top_region)" in dumped.read_text()


def test_unknown_suffix_lists_the_supported_ones(tmp_path):
    path = tmp_path / "task.json"
    path.write_text("{}")
    with pytest.raises(TaskSpecError, match=r"task.json: unsupported .*'.json'.*\.bddl, \.yaml, \.yml, \.toml"):
        load_task_file(path)


def test_missing_file_is_named(tmp_path):
    with pytest.raises(TaskSpecError, match=r"nowhere\.yaml does not exist"):
        load_task_file(tmp_path / "nowhere.yaml")


def bowl_task_dict() -> dict:
    return task_to_dict(load_task_file(DATA / "bowl_on_plate.yaml"))


@pytest.mark.parametrize(
    "change, message",
    [
        ({"fixtures": ["kitchen_table"]}, "field 'fixtures' must be a mapping, got list"),
        ({"language": 3}, "field 'language' must be a string, got int"),
        ({"goal": "On(akita_black_bowl_1, plate_1)"}, "field 'goal' must be a list"),
        ({"goal": ["Grasp(plate_1)"]}, r"field 'goal\[0\]': unknown predicate 'Grasp'; known predicates are On, In"),
        ({"goal": ["In(plate_1)"]}, r"field 'goal\[0\]': In takes 2 arguments, got 1"),
        ({"init": ["On(plate_1, table)"]}, r"field 'init\[0\]': On names 'table', which is not a declared"),
        ({"goal": ["On plate_1 table"]}, r"field 'goal\[0\]' is 'On plate_1 table'; write a predicate as Name\(arg"),
        ({"goal": ["On(plate_1,, table)"]}, r"field 'goal\[0\]' is .*write a predicate as"),
        (
            {"regions": {"plate_init_region": {"target": "kitchen_table", "ranges": [[0, 0, 1]]}}},
            r"field 'regions.plate_init_region.ranges\[0\]' must be a list of 4 numbers",
        ),
        (
            {"regions": {"plate_init_region": {"target": "kitchen_table", "yaw": [[0, True]]}}},
            r"field 'regions.plate_init_region.yaw\[0\]' must hold numbers, got bool",
        ),
        ({"regions": {"plate_init_region": {"ranges": []}}}, "field 'regions.plate_init_region' needs 'target'"),
        ({"goals": []}, "unknown field 'goals'"),
    ],
)
def test_dict_errors_name_the_field_and_the_source(change, message):
    with pytest.raises(TaskSpecError, match=rf"^bowl\.yaml: {message}"):
        task_from_dict({**bowl_task_dict(), **change}, source="bowl.yaml")


def test_dict_requires_a_goal():
    data = bowl_task_dict()
    del data["goal"]
    with pytest.raises(TaskSpecError, match="missing required field 'goal'"):
        task_from_dict(data, source="bowl.yaml")


def test_dict_predicates_tolerate_spaces_and_capitalisation():
    goal = ["  turnON ( kitchen_table )", "on(plate_1,kitchen_table)"]
    spec = task_from_dict({**bowl_task_dict(), "goal": goal}, source="bowl.yaml")
    assert spec.goal == (Predicate("TurnOn", ("kitchen_table",)), Predicate("On", ("plate_1", "kitchen_table")))
