"""Read LIBERO's BDDL task files into a ``TaskSpec``, and hold the checks every task format shares.

LIBERO describes its 130 tasks in BDDL, a PDDL-like s-expression language, so reading it
directly lets us run their tasks without translating them by hand. The files are written
by hand and by generators, so the reader is tolerant where they vary (sections over one or
many lines, ``On``/``on``/``Turnon``, ``:ranges`` with or without its outer parentheses)
and strict where a mistake would only surface later in simulation (an unknown predicate,
a wrong arity, a name nobody declared): those fail here, naming the file and line.

``build_task`` is the one place where a task is checked, whatever its format;
``loader.py`` uses it for our YAML and TOML files, so both formats accept the same tasks.
"""

from __future__ import annotations

import dataclasses
import difflib
import re
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from roboreel.control.tasks.spec import PREDICATES, Entity, Predicate, Region, TaskSpec, TaskSpecError

#: How many arguments each canonical predicate takes.
ARITY: dict[str, int] = {"On": 2, "In": 2, "Open": 1, "Close": 1, "TurnOn": 1, "TurnOff": 1, "Up": 1}

_CANONICAL = {name.lower(): name for name in PREDICATES}
#: Where LIBERO stands its Panda, per problem class: x from the table's centre (m), which its files lay their regions
#: out from. robosuite's base offset for the arena less the table's own offset: mounted at a 1 m table,
#: -(0.16 + 1.0 / 2); at the study table, which LIBERO sets 0.2 m back, -(0.25 + 1.0 / 2) + 0.2; on the ground by
#: the living room's 0.7 m table, -(0.16 + 0.7 / 2); in its floor scenes, robosuite's "empty" offset.
LIBERO_ROBOT_X = -0.66
LIBERO_ROBOT_XS = {
    "LIBERO_Tabletop_Manipulation": LIBERO_ROBOT_X,
    "LIBERO_Kitchen_Tabletop_Manipulation": LIBERO_ROBOT_X,
    "LIBERO_Study_Tabletop_Manipulation": -0.55,
    "LIBERO_Living_Room_Tabletop_Manipulation": -0.51,
    "LIBERO_Floor_Manipulation": -0.6,
}
_TOKEN = re.compile(r"[()]|[^\s()]+")
_SECTIONS = (
    "problem",
    ":domain",
    ":language",
    ":regions",
    ":fixtures",
    ":objects",
    ":obj_of_interest",
    ":init",
    ":goal",
)
_REQUIRED_SECTIONS = ("problem", ":language", ":fixtures", ":goal")


# --- checks shared by every task format ----------------------------------------------------------------------------


@dataclass(frozen=True)
class WrittenPredicate:
    """A predicate as a file writes it, before it is checked; ``where`` is its place in the file, for errors."""

    name: str
    args: tuple[str, ...]
    where: str


def make_region(
    target: str,
    local_name: str,
    ranges: Sequence[Sequence[float]] = (),
    yaw_ranges: Sequence[Sequence[float]] = (),
) -> Region:
    """A region named as predicates refer to it: ``<target>_<local name>``, as LIBERO names them."""
    return Region(
        name=f"{target}_{local_name}",
        target=target,
        local_name=local_name,
        ranges=tuple(tuple(row) for row in ranges),
        yaw_ranges=tuple(tuple(row) for row in yaw_ranges),
    )


def build_task(
    *,
    name: str,
    language: str,
    fixtures: Sequence[Entity],
    objects: Sequence[Entity],
    regions: Sequence[Region],
    objects_of_interest: Sequence[str],
    init: Sequence[WrittenPredicate],
    goal: Sequence[WrittenPredicate],
    source: str,
    extra: Mapping[str, str] | None = None,
    robot_x: float | None = None,
    plan: Sequence[WrittenPredicate] = (),
) -> TaskSpec:
    """Check a task read from any format and return it as a ``TaskSpec``; raise ``TaskSpecError`` on the first problem.

    Names must be unique (entities and full region names share one namespace; a local name may repeat under
    different targets, as LIBERO's ``top_region`` of a cabinet and of a wine rack do), regions must
    target a declared fixture or object and have ordered ranges, objects of interest must be declared, predicates
    must be known, take the right number of arguments and name declared things, and the goal must not be empty.
    """
    if not name:
        raise TaskSpecError(f"{source}: the task has no name")
    entity_names = _unique([e.name for e in (*fixtures, *objects)], "fixture or object", source)
    regions = _meaningful(regions, entity_names, (*init, *goal, *plan))
    declared = _unique([*entity_names, *(r.name for r in regions)], "fixture, object or region", source)
    for region in regions:
        _check_region(region, entity_names, source)
    for interest in objects_of_interest:
        if interest not in declared:
            raise TaskSpecError(f"{source}: object of interest {interest!r} is not declared{_hint(interest, declared)}")
    if not goal:
        raise TaskSpecError(f"{source}: the goal is empty; give at least one predicate")
    return TaskSpec(
        name=name,
        language=language,
        fixtures=tuple(fixtures),
        objects=tuple(objects),
        regions=tuple(regions),
        objects_of_interest=tuple(objects_of_interest),
        init=tuple(make_predicate(p, declared) for p in init),
        goal=tuple(make_predicate(p, declared) for p in goal),
        source=source,
        extra=dict(extra or {}),
        robot_x=robot_x,
        plan=tuple(make_predicate(p, declared) for p in plan),
    )


def _meaningful(
    regions: Sequence[Region], entity_names: frozenset[str], predicates: Sequence[WrittenPredicate]
) -> list[Region]:
    """``regions`` less those on a target the task does not declare that no predicate names.

    All ten of LIBERO's ``libero_goal`` files declare a ``bowl_drainer_1``'s regions without the bowl drainer (their
    scene template's), and LIBERO ignores them; a region a predicate does use still fails the target check.
    """
    used = {arg for predicate in predicates for arg in predicate.args}
    return [r for r in regions if r.target in entity_names or r.name in used]


def make_predicate(written: WrittenPredicate, declared: frozenset[str]) -> Predicate:
    """The canonical predicate for ``written``, whose arguments must be among ``declared``."""
    canonical = _CANONICAL.get(written.name.lower())
    if canonical is None:
        raise TaskSpecError(
            f"{written.where}: unknown predicate {written.name!r}; known predicates are "
            f"{', '.join(PREDICATES)} (any capitalisation)"
        )
    arity = ARITY[canonical]
    if len(written.args) != arity:
        raise TaskSpecError(
            f"{written.where}: {canonical} takes {arity} argument{'s' if arity > 1 else ''}, "
            f"got {len(written.args)}: {canonical}({', '.join(written.args)})"
        )
    for arg in written.args:
        if arg not in declared:
            raise TaskSpecError(
                f"{written.where}: {canonical} names {arg!r}, which is not a declared fixture, object or region"
                f"{_hint(arg, declared)}"
            )
    return Predicate(canonical, written.args)


def read_task_text(path: Path) -> str:
    """The text of a task file; a missing or unreadable file is a ``TaskSpecError`` naming it."""
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise TaskSpecError(f"task file {path} does not exist") from None
    except (OSError, UnicodeDecodeError) as error:
        raise TaskSpecError(f"cannot read task file {path}: {error}") from None


def _unique(names: list[str], kind: str, source: str) -> frozenset[str]:
    seen: set[str] = set()
    for name in names:
        if name in seen:
            raise TaskSpecError(f"{source}: {kind} name {name!r} is declared twice")
        seen.add(name)
    return frozenset(seen)


def _check_region(region: Region, entity_names: frozenset[str], source: str) -> None:
    if region.target not in entity_names:
        raise TaskSpecError(
            f"{source}: region {region.local_name!r} targets {region.target!r}, which is not a declared fixture or "
            f"object{_hint(region.target, entity_names)}"
        )
    for x_min, y_min, x_max, y_max in region.ranges:
        if x_min > x_max or y_min > y_max:
            raise TaskSpecError(
                f"{source}: region {region.local_name!r} has range ({x_min}, {y_min}, {x_max}, {y_max}); "
                "write it as (x_min, y_min, x_max, y_max)"
            )
    for low, high in region.yaw_ranges:
        if low > high:
            raise TaskSpecError(
                f"{source}: region {region.local_name!r} has yaw range ({low}, {high}); write it as (min, max)"
            )


def _hint(name: str, known: frozenset[str]) -> str:
    """Suggest the full name when ``name`` is a region's local name (the usual slip), else the closest spelling."""
    close = sorted(k for k in known if k.endswith(f"_{name}")) or difflib.get_close_matches(name, sorted(known), n=1)
    return f"; did you mean {close[0]!r}?" if close else ""


# --- s-expressions -------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Atom:
    text: str
    line: int


@dataclass(frozen=True)
class Group:
    """A parenthesised list; ``line`` is the line of its opening parenthesis."""

    items: tuple[Node, ...]
    line: int


Node = Atom | Group


def _tokens(text: str) -> Iterator[tuple[str, int]]:
    for line_number, line in enumerate(text.splitlines(), start=1):
        code = line.split(";", 1)[0]
        for match in _TOKEN.finditer(code):
            yield match.group(), line_number


def _read(text: str, source: str) -> tuple[Node, ...]:
    """The top-level forms of ``text``; unbalanced parentheses are an error naming the line.

    Sections must sit directly inside ``(define ...)``; checking that as we read lets a missing or extra ``)``
    be blamed on the section where it happens rather than on the end of the file, where the count finally fails.
    """
    stack: list[tuple[int, list[Node]]] = [(0, [])]
    top_closed_at = 0
    for token, line in _tokens(text):
        if token == "(":
            stack.append((line, []))
        elif token == ")":
            if len(stack) == 1:
                raise TaskSpecError(f"{source}:{line}: ')' closes nothing; the parentheses are unbalanced")
            opened, items = stack.pop()
            stack[-1][1].append(Group(tuple(items), opened))
            top_closed_at = line if len(stack) == 1 else top_closed_at
        else:
            if len(stack) > 1 and not stack[-1][1] and token.lower() in _SECTIONS:
                _check_section_depth(stack, token, line, top_closed_at, source)
            stack[-1][1].append(Atom(token, line))
    if len(stack) > 1:
        raise TaskSpecError(f"{source}:{stack[-1][0]}: '(' is never closed; the parentheses are unbalanced")
    return tuple(stack[0][1])


def _check_section_depth(
    stack: list[tuple[int, list[Node]]], keyword: str, line: int, top_closed_at: int, source: str
) -> None:
    """A section keyword opens a group directly inside ``(define ...)``: the third frame of the reader's stack."""
    if len(stack) == 2 and top_closed_at:
        raise TaskSpecError(
            f"{source}:{top_closed_at}: (define ...) closes here, leaving ({keyword} ...) on line {line} outside it; "
            "the parentheses are unbalanced (an extra ')' at or before this line?)"
        )
    if len(stack) > 3:
        section_line, section_items = stack[2]
        head = section_items[0].text if section_items and isinstance(section_items[0], Atom) else "..."
        raise TaskSpecError(
            f"{source}:{section_line}: ({head} ...) is never closed, so ({keyword} ...) on line {line} ends up "
            "inside it; the parentheses are unbalanced (a missing ')'?)"
        )


def _group(node: Node, source: str, what: str) -> Group:
    if isinstance(node, Atom):
        raise TaskSpecError(f"{source}:{node.line}: expected {what} in parentheses, got {node.text!r}")
    return node


def _head(group: Group, source: str, what: str) -> str:
    """The keyword or name a group starts with."""
    if not group.items or isinstance(group.items[0], Group):
        raise TaskSpecError(f"{source}:{group.line}: {what} must start with a name")
    return group.items[0].text


def _plain(nodes: Sequence[Node], source: str, what: str) -> list[Atom]:
    """``nodes``, which must all be plain words."""
    atoms: list[Atom] = []
    for node in nodes:
        if isinstance(node, Group):
            raise TaskSpecError(f"{source}:{node.line}: {what} takes plain words, not a parenthesised list")
        atoms.append(node)
    return atoms


def _words(group: Group | None, source: str) -> list[Atom]:
    """The plain words after a group's head; an absent section has none."""
    return _plain(group.items[1:], source, f"({_head(group, source, 'a section')} ...)") if group is not None else []


def _one_word(group: Group, source: str) -> str:
    words = _words(group, source)
    if len(words) != 1:
        what = _head(group, source, "a section")
        raise TaskSpecError(f"{source}:{group.line}: ({what} ...) takes exactly one name, got {len(words)}")
    return words[0].text


def _keyed(nodes: Sequence[Node], source: str, what: str) -> dict[str, Group]:
    """Groups by their lower-cased head keyword; a repeated keyword is an error."""
    keyed: dict[str, Group] = {}
    for node in nodes:
        group = _group(node, source, f"a {what} entry")
        key = _head(group, source, f"a {what} entry").lower()
        if key in keyed:
            raise TaskSpecError(f"{source}:{group.line}: {what} has {key!r} twice (first at line {keyed[key].line})")
        keyed[key] = group
    return keyed


# --- BDDL sections -------------------------------------------------------------------------------------------------


def parse_bddl(text: str, source: str = "<string>") -> TaskSpec:
    """The task a LIBERO BDDL text describes; ``source`` names it in errors and in ``TaskSpec.source``."""
    sections = _sections(_define(_read(text, source), source), source)
    problem = _one_word(sections["problem"], source)
    return build_task(
        name=problem,
        language=" ".join(word.text for word in _words(sections[":language"], source)),
        fixtures=_entities(sections[":fixtures"], source),
        objects=_entities(sections.get(":objects"), source),
        regions=[_region(node, source) for node in _rest(sections.get(":regions"))],
        objects_of_interest=[word.text for word in _words(sections.get(":obj_of_interest"), source)],
        init=[_predicate(node, source) for node in _rest(sections.get(":init"))],
        goal=[_predicate(node, source) for node in _goal_items(sections[":goal"], source)],
        source=source,
        robot_x=LIBERO_ROBOT_XS.get(problem, LIBERO_ROBOT_X),
    )


def load_bddl(path: str | Path) -> TaskSpec:
    """The task in a BDDL file; ``extra["file_stem"]`` keeps the file's stem, which is how LIBERO names its tasks."""
    path = Path(path)
    spec = parse_bddl(read_task_text(path), source=str(path))
    return dataclasses.replace(spec, extra={**spec.extra, "file_stem": path.stem})


def _define(forms: tuple[Node, ...], source: str) -> Group:
    expected = "expected one (define (problem NAME) ...) form"
    if not forms:
        raise TaskSpecError(f"{source}: the file is empty; {expected}")
    define = forms[0]
    if isinstance(define, Atom) or _head(define, source, "the file").lower() != "define":
        raise TaskSpecError(f"{source}:{define.line}: {expected}")
    if len(forms) > 1:
        raise TaskSpecError(f"{source}:{forms[1].line}: text after the (define ...) form; {expected}")
    return define


def _sections(define: Group, source: str) -> dict[str, Group]:
    sections = _keyed(define.items[1:], source, "(define ...)")
    for key, group in sections.items():
        if key not in _SECTIONS:
            known = ", ".join(_SECTIONS)
            raise TaskSpecError(f"{source}:{group.line}: unknown section {key!r}; known sections: {known}")
    missing = [f"({key} ...)" for key in _REQUIRED_SECTIONS if key not in sections]
    if missing:
        raise TaskSpecError(f"{source}: missing required section {', '.join(missing)}")
    return sections


def _rest(group: Group | None) -> tuple[Node, ...]:
    """A section's contents after its keyword; an absent section is empty."""
    return group.items[1:] if group is not None else ()


def _entities(section: Group | None, source: str) -> list[Entity]:
    """PDDL typed names: ``a b - plate c - bowl``."""
    entities: list[Entity] = []
    names: list[Atom] = []
    words = iter(_words(section, source))
    for word in words:
        if word.text != "-":
            names.append(word)
            continue
        category = next(words, None)
        if not names or category is None or category.text == "-":
            raise TaskSpecError(f"{source}:{word.line}: write declarations as 'name [name ...] - category'")
        entities.extend(Entity(name.text, category.text) for name in names)
        names = []
    if names:
        raise TaskSpecError(f"{source}:{names[0].line}: {', '.join(n.text for n in names)} has no '- category'")
    return entities


def _region(node: Node, source: str) -> Region:
    group = _group(node, source, "a region (NAME (:target T) ...)")
    local_name = _head(group, source, "a region")
    fields = _keyed(group.items[1:], source, f"region {local_name!r}")
    if ":target" not in fields:
        raise TaskSpecError(f"{source}:{group.line}: region {local_name!r} has no (:target ...)")
    yaw = fields.get(":yaw_rotation", fields.get(":rotation"))
    return make_region(
        target=_one_word(fields[":target"], source),
        local_name=local_name,
        ranges=_rows(fields[":ranges"], 4, source) if ":ranges" in fields else (),
        yaw_ranges=_rows(yaw, 2, source) if yaw is not None else (),
    )


def _rows(field: Group, width: int, source: str) -> list[tuple[float, ...]]:
    """Rows of numbers: ``((a b ..) ..)`` as LIBERO writes them, or one row as ``(a b ..)`` or bare ``a b ..``."""
    values = field.items[1:]
    if len(values) == 1 and isinstance(values[0], Group) and all(isinstance(v, Group) for v in values[0].items):
        values = values[0].items
    if all(isinstance(value, Atom) for value in values):
        rows = [values] if values else []
    else:
        rows = [_group(value, source, "a row of numbers").items for value in values]
    return [_row(row, width, field, source) for row in rows]


def _row(nodes: tuple[Node, ...], width: int, field: Group, source: str) -> tuple[float, ...]:
    key = _head(field, source, "a region entry")
    words = _plain(nodes, source, f"a row of ({key} ...)")
    if len(words) != width:
        raise TaskSpecError(f"{source}:{field.line}: each row of ({key} ...) holds {width} numbers, got {len(words)}")
    try:
        return tuple(float(word.text) for word in words)
    except ValueError as error:
        raise TaskSpecError(f"{source}:{field.line}: ({key} ...) holds a value that is not a number: {error}") from None


def _goal_items(section: Group, source: str) -> tuple[Node, ...]:
    """The predicates of ``(:goal (And p ...))``, or of a goal written without ``And``."""
    items = section.items[1:]
    if len(items) == 1 and isinstance(items[0], Group) and _head(items[0], source, "a goal").lower() == "and":
        return items[0].items[1:]
    return items


def _predicate(node: Node, source: str) -> WrittenPredicate:
    group = _group(node, source, "a predicate (Name arg ...)")
    name = _head(group, source, "a predicate")
    args = _plain(group.items[1:], source, f"predicate {name}")
    return WrittenPredicate(name, tuple(arg.text for arg in args), f"{source}:{group.line}")
