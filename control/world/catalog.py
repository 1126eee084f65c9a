"""Which builder makes each category a task can name.

LIBERO's BDDL files name objects and fixtures by category (``akita_black_bowl``,
``wooden_cabinet``); we have no meshes for them, so each category maps to one of the
parameterised primitive shapes of ``objects`` / ``fixtures`` with its own size and
colour. Our own generic names (``cube``, ``bowl``, ``cabinet``...) map to the same
shapes. This table is the only place a new category needs adding.
"""

from __future__ import annotations

import difflib
import math

from roboreel.control.world import fixtures as fx
from roboreel.control.world import geometry
from roboreel.control.world import objects as ob
from roboreel.control.world.parts import PartBuilder
from roboreel.schemas.errors import RoboreelError

_BROWN = (0.45, 0.28, 0.15, 1.0)
_CREAM = (0.95, 0.92, 0.80, 1.0)

_CABINET = fx.Cabinet("cabinet", geometry.WOOD)
#: LIBERO's wooden and white cabinets, from its asset's collision boxes: 24 cm wide, 19 cm deep, 22 cm tall, three
#: drawers that come out 16 cm and count as open from 14 cm (``WoodenCabinet.is_open``), facing -y. Ours are 1.3 cm
#: taller (6.5 cm bays, so a 5 cm bowl rides in a closing drawer). Handles stand 2.5 cm proud, as LIBERO's: a bowl
#: 5 cm from an open drawer's front (KITCHEN_SCENE4) is not in their way.
_LIBERO_CABINET = dict(width=0.24, depth=0.19, bay=0.065, board=0.01, plinth=0.0, travel=0.16, open_at=0.14,
                       closed_at=0.005, front_yaw=-math.pi / 2, standoff=0.025)  # fmt: skip
_STOVE = fx.Stove()
#: LIBERO's flat stove: KITCHEN_SCENE8 puts both its moka pots on the one burner, so the burner (and the cook region
#: inside it) is wider than ours; its asset's size is a guess.
_FLAT_STOVE = fx.Stove(burner_radius=0.1)
_KITCHEN_TABLE = fx.Table("table", (0.80, 1.20), geometry.LIGHT_WOOD)
#: LIBERO's microwave, from its asset's collision boxes: 34.5 cm wide, 22 cm deep, 19 cm tall, its control panel
#: 8.5 cm of the width, facing -y; the door opens to 120 degrees and counts as open from 75 (``Microwave.is_open``),
#: its handle bar 4 cm proud near the free edge.
_LIBERO_MICROWAVE = dict(width=0.345, depth=0.22, height=0.19, panel=0.085, swing=2.094, open_at=1.3, closed_at=0.005,
                         standoff=0.04, front_yaw=-math.pi / 2)  # fmt: skip

#: Fixtures: mocap bodies that stay where a reset puts them.
FIXTURES: dict[str, PartBuilder] = {
    "kitchen_table": _KITCHEN_TABLE,
    "table": _KITCHEN_TABLE,
    "living_room_table": fx.Table("table", (0.70, 1.00), (0.42, 0.30, 0.22, 1.0), geometry.DARK),
    "study_table": fx.Table("table", (0.70, 1.10), (0.85, 0.85, 0.82, 1.0), geometry.METAL),
    "floor": fx.Floor(),
    "wooden_cabinet": fx.Cabinet("cabinet", geometry.WOOD, **_LIBERO_CABINET),
    "white_cabinet": fx.Cabinet("cabinet", geometry.WHITE, geometry.DARK, **_LIBERO_CABINET),
    "cabinet": _CABINET,
    "flat_stove": _FLAT_STOVE,
    "stove": _STOVE,
    "microwave": fx.Microwave(**_LIBERO_MICROWAVE),
    # 26 cm wide: KITCHEN_SCENE9 stands a frying pan's edge 12 cm from the shelf's centre line, and it must still
    # take the pan in a bay (a guess between the two; LIBERO's meshes are not in its package)
    "wooden_two_layer_shelf": fx.Shelf(width=0.26),
    "wine_rack": fx.WineRack(),
    "desk_caddy": fx.DeskCaddy(),
}

_CUBE = ob.block((0.04, 0.04, 0.04), geometry.RED)
_WHITE_BOWL = ob.bowl(rgba=geometry.WHITE)
_MUG = ob.Mug()
_CAN = ob.Can()
_SAUCE = ob.Bottle(0.028, 0.12, 0.012, 0.03, 0.28)
_CHEESE = ob.carton((0.10, 0.055, 0.035), (0.85, 0.88, 0.95, 1.0), 0.1)
_BOOK = ob.book(rgba=geometry.DARK)
_POT = ob.pot()
_TRAY = ob.tray()

#: Movable objects: free bodies the robot picks up and places.
OBJECTS: dict[str, PartBuilder] = {
    # blocks
    "cube": _CUBE,
    "red_cube": _CUBE,
    "green_cube": ob.block((0.04, 0.04, 0.04), geometry.GREEN),
    "blue_cube": ob.block((0.04, 0.04, 0.04), geometry.BLUE),
    "block": ob.block((0.05, 0.05, 0.05), geometry.YELLOW),
    # bowls, plates, cups
    "bowl": _WHITE_BOWL,
    "white_bowl": _WHITE_BOWL,
    # libero_spatial puts the bowl's centre 11 cm from the plate's (2 cm regions): 9.6 cm bowl, 11 cm plate (guesses
    # within that; LIBERO's meshes are not in its package)
    "akita_black_bowl": ob.bowl(0.048, rgba=geometry.DARK),
    "glazed_rim_porcelain_ramekin": ob.bowl(0.04, 0.045, (0.85, 0.80, 0.70, 1.0), 0.1, "ramekin"),
    "plate": ob.plate(0.055),
    "mug": _MUG,
    "porcelain_mug": _MUG,
    "red_coffee_mug": ob.Mug(rgba=geometry.RED),
    "white_yellow_mug": ob.Mug(radius=0.03, height=0.09, rgba=geometry.YELLOW),
    # cans and bottles
    "can": _CAN,
    "alphabet_soup": ob.Can(0.033, 0.10, 0.25, (0.85, 0.20, 0.15, 1.0)),
    "tomato_sauce": ob.Can(0.032, 0.09, 0.22, (0.75, 0.10, 0.08, 1.0)),
    "bottle": _SAUCE,
    "ketchup": ob.Bottle(0.028, 0.12, 0.012, 0.03, 0.28, (0.80, 0.08, 0.05, 1.0)),
    "bbq_sauce": ob.Bottle(0.028, 0.12, 0.012, 0.03, 0.28, (0.35, 0.15, 0.08, 1.0)),
    "salad_dressing": ob.Bottle(0.026, 0.13, 0.011, 0.03, 0.28, (0.85, 0.75, 0.35, 1.0)),
    "new_salad_dressing": ob.Bottle(0.026, 0.13, 0.011, 0.03, 0.28, (0.55, 0.70, 0.30, 1.0)),
    "wine_bottle": ob.wine_bottle(),
    # cartons and boxes
    "box": _CHEESE,
    "cream_cheese": _CHEESE,
    "butter": ob.carton((0.09, 0.045, 0.035), (0.95, 0.90, 0.55, 1.0), 0.12),
    "milk": ob.carton((0.065, 0.065, 0.15), (0.95, 0.95, 0.95, 1.0), 0.3, ridge=0.02),
    "orange_juice": ob.carton((0.065, 0.065, 0.16), (0.98, 0.60, 0.10, 1.0), 0.3, ridge=0.02),
    "chocolate_pudding": ob.carton((0.075, 0.05, 0.04), _BROWN, 0.1),
    "cookies": ob.carton((0.14, 0.055, 0.045), (0.20, 0.35, 0.75, 1.0), 0.15),
    # books
    "book": _BOOK,
    "black_book": _BOOK,
    "yellow_book": ob.book(rgba=geometry.YELLOW),
    # cookware
    "pot": _POT,
    "pan": ob.frying_pan(),
    "chefmate_8_frypan": ob.frying_pan(0.09),  # 18 cm: KITCHEN_SCENE9's shelf and bowl leave no room for more
    "moka_pot": ob.MokaPot(),
    # containers
    "basket": ob.basket(),
    "tray": _TRAY,
    "wooden_tray": _TRAY,
    "bowl_drainer": ob.bowl_drainer(rgba=_CREAM),
}

#: Every category a task may name, sorted.
CATEGORIES: tuple[str, ...] = tuple(sorted(FIXTURES.keys() | OBJECTS.keys()))


class UnknownCategoryError(RoboreelError, KeyError):
    """A category the library has no builder for; the message lists the known ones."""

    def __init__(self, category: str) -> None:
        super().__init__(category)
        self.category = category

    def __str__(self) -> str:
        close = difflib.get_close_matches(self.category, CATEGORIES, n=3)
        hint = f" (did you mean {', '.join(close)}?)" if close else ""
        return f"unknown object category {self.category!r}{hint}; known categories: {', '.join(CATEGORIES)}"


def _key(category: str) -> str:
    key = category.strip().lower()
    if key not in FIXTURES and key not in OBJECTS:
        raise UnknownCategoryError(category)
    return key


def builder_for(category: str) -> PartBuilder:
    """The builder for ``category`` (case-insensitive); ``UnknownCategoryError`` (a ``KeyError``) if none."""
    key = _key(category)
    return FIXTURES[key] if key in FIXTURES else OBJECTS[key]


def is_fixture(category: str) -> bool:
    """Whether ``category`` is a fixture (a mocap body) rather than a movable object."""
    return _key(category) in FIXTURES
