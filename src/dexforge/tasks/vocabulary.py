"""The offline instruction reader's vocabulary: verbs (mapped or refused), function words, same-kind nouns.

Data only; :mod:`dexforge.tasks.instruction` reads it. Adding a verb the action set can express means one
entry in :data:`VERB_FAMILIES`; one it cannot, an entry with its reason in :data:`REFUSED_VERBS`.
"""

from __future__ import annotations

VERB_FAMILIES: dict[str, tuple[str, ...]] = {
    # phrase -> candidate families, most specific first; the named objects pick among them
    "turn upside down": ("flip",), "flip over": ("flip",), "turn over": ("flip",), "flip": ("flip",),
    "invert": ("flip",), "upend": ("flip",),
    "put away": ("store_in",), "store": ("store_in",), "stow": ("store_in",), "tuck": ("store_in",),
    "pour": ("pour",), "decant": ("pour",), "tip": ("pour",), "empty": ("pour",),
    "stack": ("stack",), "pile": ("stack",), "balance": ("stack",), "perch": ("stack",),
    "put": ("place",), "place": ("place",), "set": ("place",), "drop": ("place",), "insert": ("place",),
    "transfer": ("place",), "deposit": ("place",), "move": ("place", "push"), "carry": ("place",),
    "bring": ("place",),
    "switch on": ("press",), "turn on": ("press",), "press": ("press",), "squeeze": ("press",),
    "spray": ("press",), "activate": ("press",), "click": ("press",), "trigger": ("press",),
    "actuate": ("press",), "operate": ("press",),
    "push": ("press", "close", "push"), "pull": ("open", "press"),
    "open": ("open",), "unlatch": ("open",), "close": ("close",), "shut": ("close",),
    "slide": ("push", "open"), "nudge": ("push",), "shove": ("push",), "scoot": ("push",), "sweep": ("push",),
    "rotate": ("rotate", "press"), "spin": ("rotate",), "twist": ("press", "rotate"), "reorient": ("rotate",),
    "twirl": ("rotate",), "turn": ("rotate", "press"),
    "pick up": ("lift",), "pick": ("lift",), "grab": ("lift",), "grasp": ("lift",), "take": ("lift",),
    "lift": ("lift",), "hold": ("lift",), "raise": ("lift",), "fetch": ("lift",), "hoist": ("lift",),
    "get": ("lift",),
}
"""Verb phrase -> the task families it can mean ("place" resolves to place_in / place_on / stack / store_in
by the destination object)."""

REFUSED_VERBS: dict[str, str] = {
    "fold": "folding deforms cloth; the simulator and the action set handle rigid and articulated objects only",
    "unfold": "unfolding deforms cloth; the simulator and the action set handle rigid and articulated objects only",
    "wipe": "wiping keeps a held tool in sliding contact along a path; no atomic action expresses that "
            "(push moves an object to a place, move carries a held object through free space)",
    "scrub": "scrubbing keeps a held tool in sliding contact along a path; no atomic action expresses that",
    "clean": "cleaning needs a held tool kept in contact along a path; no atomic action expresses that",
    "wash": "washing needs water, which is not simulated",
    "hand over": "a hand-over needs a receiver (a second hand or a person); the scene has one robot hand",
    "handover": "a hand-over needs a receiver (a second hand or a person); the scene has one robot hand",
    "give": "giving needs a receiver (a second hand or a person); the scene has one robot hand",
    "pass": "passing needs a receiver (a second hand or a person); the scene has one robot hand",
    "throw": "throwing needs a release at speed and ballistic flight; no atomic action expresses it",
    "toss": "tossing needs a release at speed and ballistic flight; no atomic action expresses it",
    "catch": "catching needs a moving object; no atomic action expresses it",
    "cut": "cutting changes an object's shape; library objects are rigid",
    "slice": "slicing changes an object's shape; library objects are rigid",
    "chop": "chopping changes an object's shape; library objects are rigid",
    "peel": "peeling changes an object's shape; library objects are rigid",
    "crush": "crushing deforms an object; library objects are rigid",
    "hang": "hanging needs a hook or rail; the library has none and no atomic action expresses it",
    "screw": "screwing needs a threaded joint; no library object has one",
    "unscrew": "unscrewing needs a threaded joint; no library object has one",
    "stir": "stirring needs liquid or granular contents, which are not simulated",
    "scoop": "scooping needs granular contents, which are not simulated",
    "mix": "mixing needs liquid or granular contents, which are not simulated",
    "fill": "filling needs liquid or granular contents, which are not simulated",
    "hit": "striking needs impact dynamics no atomic action expresses",
    "hammer": "hammering needs impact dynamics no atomic action expresses",
    "knock": "knocking needs impact dynamics no atomic action expresses",
    "swing": "swinging a tool at something needs impact dynamics no atomic action expresses",
    "write": "writing needs a drawing surface and ink, which are not simulated",
    "draw": "drawing needs a drawing surface and ink, which are not simulated",
    "type": "typing needs a keyboard model; the library has none",
    "shake": "shaking (a fast oscillation of a held object) is not one of the atomic actions",
    "roll": "rolling an object along the table is not one of the atomic actions (push slides it to a place)",
    "juggle": "juggling needs several objects in flight; no atomic action expresses it",
    "eat": "eating is not a manipulation the simulator can express",
    "cook": "cooking (heat) is not simulated",
    "heat": "heating is not simulated",
}
"""Verbs the offline action set cannot express, with the reason printed in the refusal."""

LEADING_FILLERS = ("please", "can you", "could you", "would you", "will you", "robot", "now", "go and", "try to",
                   "i want you to", "i need you to", "kindly", "carefully", "gently", "slowly", "quickly")

FUNCTION_WORDS = {
    "the", "a", "an", "to", "into", "in", "on", "onto", "upon", "of", "and", "then", "it", "them", "from", "with",
    "up", "inside", "over", "toward", "towards", "my", "that", "this", "its", "their", "at", "by", "for", "so",
    "as", "is", "are", "be", "which", "off", "out", "down", "away", "back", "next", "near", "beside", "behind",
    "above", "below", "under", "top", "bottom", "side", "front", "left", "right", "middle", "center", "centre",
    "edge", "corner", "surface", "table", "tabletop", "hand", "palm", "fingers", "fingertips", "wrist", "upright",
    "upside", "all", "way", "fully", "halfway", "bit", "little", "just", "also", "again", "degrees", "degree",
    "quarter", "half", "ninety", "times", "once", "twice", "until", "without", "while", "air", "there", "here",
    "you", "me", "robot", "now", "could", "would", "will", "should", "must", "small", "big", "large", "red",
    "green", "blue", "yellow", "white", "black", "wide", "closed", "position", "end", "other", "same", "one",
    "door", "drawer", "lid", "handle", "button", "trigger", "knob", "cap", "hinge", "contents",
}
"""Words that carry no object or action (articles, prepositions, places, parts, colours, adverbs)."""

DEST_PREPS = ("into", "in", "inside", "onto", "on", "to", "toward", "towards", "over", "above", "next to",
              "beside", "near", "under")
SOURCE_PREPS = ("from", "off", "out")
PREP_SKIP = {"the", "a", "an", "my", "that", "this", "its", "their", "top", "of", "front", "side", "middle"}

SAME_KIND: dict[str, str] = {
    "pear": "fruit", "peach": "fruit", "plum": "fruit", "mango": "fruit", "kiwi": "fruit", "grape": "fruit",
    "strawberry": "fruit", "fruit": "fruit", "lime": "lemon", "tangerine": "orange", "mandarin": "orange",
    "glass": "cup", "tumbler": "cup", "teacup": "cup", "dish": "plate", "saucer": "plate", "pot": "bowl",
    "basin": "bowl", "ball": "tennis_ball", "cube": "rubik_cube", "pencil": "pen", "crayon": "marker",
    "notebook": "book", "soda": "can", "tin": "can", "cupboard": "cabinet", "closet": "cabinet",
    "computer": "laptop", "remote": "remote_control", "brick": "block", "flask": "water_bottle",
    "carton": "milk_carton", "torch": "flashlight", "sprayer": "spray_bottle", "glue": "hot_glue_gun",
    "grinder": "salt_grinder", "duster": "air_duster",
}
"""A noun the library lacks -> the library object (basename) or category of the same kind."""

SUBSUMES: dict[str, set[str]] = {
    "lift": set(), "place_in": {"lift"}, "place_on": {"lift"}, "stack": {"lift", "place"},
    "store_in": {"lift", "open", "place"}, "pour": {"lift", "place"}, "press": {"lift"}, "rotate": {"lift"},
    "flip": {"lift", "rotate"}, "open": set(), "close": set(), "push": set(),
}
"""Clause families a task's steps already contain ('grab the apple and put it in the bowl' is one task)."""

SPLIT_PHRASES: dict[tuple[str, str], str] = {
    ("put", "away"): "put away", ("turn", "upside down"): "turn upside down",
    ("rotate", "upside down"): "turn upside down", ("flip", "upside down"): "turn upside down",
    ("hold", "upside down"): "turn upside down", ("pick", "up"): "pick up", ("turn", "on"): "turn on",
    ("switch", "on"): "switch on", ("flip", "over"): "flip over", ("turn", "over"): "turn over",
}
"""(verb, particle anywhere later in its clause) -> the phrase it means: 'put the apple away'."""

COMPLETENESS = ("store_in", "pour", "stack", "place_on", "place_in", "flip", "press", "rotate", "open", "close",
                "push", "lift")
"""When clauses name several families, the most complete one is the task."""
