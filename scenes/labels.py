"""NYU40 semantic classes (the label set of ScanNet benchmarks and HUMANISE) and the mapping of
everyday furniture names onto them.

Names come from file stems, node names and catalogues ("oakChair", "Settee_02", "bed3",
"bedsideTable2", "wooden_bookshelf_worn"). `label_words` splits them (camelCase, digits,
underscores, hyphens, dots, spaces); `label_class` finds the head noun and maps it through
`SYNONYMS` to a canonical name: a NYU40 class name or one of the `EXTRA_KINDS` (armchair,
stool, bench, wardrobe: furniture kinds NYU40 folds into a wider class). That one table feeds
both the NYU40 ids here and the sit / lie height bands of `scenes.models` (keyed by the same
canonical names), so a name that maps to "sofa" is a sofa for both.
"""

from __future__ import annotations

import re

NYU40_NAMES: tuple[str, ...] = (
    "wall", "floor", "cabinet", "bed", "chair", "sofa", "table", "door", "window", "bookshelf",
    "picture", "counter", "blinds", "desk", "shelves", "curtain", "dresser", "pillow", "mirror",
    "floor mat", "clothes", "ceiling", "books", "refridgerator", "television", "paper", "towel",
    "shower curtain", "box", "whiteboard", "person", "night stand", "toilet", "sink", "lamp",
    "bathtub", "bag", "otherstructure", "otherfurniture", "otherprop",
)  # fmt: skip
# NYU40 ids are 1-based; 0 means unlabelled
NYU40_ID: dict[str, int] = {name: i + 1 for i, name in enumerate(NYU40_NAMES)}

# canonical furniture kinds that are not NYU40 names -> their NYU40 class. armchair and stool as
# ScanNet's "armchair" / this project's generators (chair); bench as ScanNet's
# scannetv2-labels.combined.tsv (otherfurniture); wardrobe as the generators (cabinet).
EXTRA_KINDS: dict[str, str] = {"armchair": "chair", "stool": "chair", "bench": "otherfurniture",
                               "wardrobe": "cabinet"}
# everyday names (words or phrases, singular) -> canonical name (a NYU40 class or an EXTRA_KIND).
# "otherprop" marks head nouns of things that are not furniture, so that "toilet brush" or
# "table fan" do not become a toilet or a table.
SYNONYMS: dict[str, str] = {
    # seats
    "couch": "sofa", "settee": "sofa", "loveseat": "sofa", "love seat": "sofa", "divan": "sofa",
    "chesterfield": "sofa", "sectional": "sofa", "sofa": "sofa",
    "armchair": "armchair", "arm chair": "armchair", "easy chair": "armchair",
    "wing chair": "armchair", "club chair": "armchair", "recliner": "armchair",
    "lounge chair": "armchair", "sofa chair": "armchair",
    "chair": "chair", "office chair": "chair", "dining chair": "chair", "desk chair": "chair",
    "side chair": "chair", "folding chair": "chair", "rocking chair": "chair",
    "stool": "stool", "bar stool": "stool", "footstool": "stool", "ottoman": "stool",
    "pouf": "stool", "tabouret": "stool",
    "bench": "bench", "pew": "bench", "banquette": "bench",
    "bed": "bed", "double bed": "bed", "single bed": "bed", "bunk bed": "bed", "crib": "bed",
    "cot": "bed", "bedstead": "bed", "mattress": "bed", "sofa bed": "bed",
    "toilet": "toilet", "wc": "toilet",
    # tables and storage
    "nightstand": "night stand", "night stand": "night stand", "bedside table": "night stand",
    "bedside cabinet": "night stand", "night table": "night stand", "bedside": "night stand",
    "table": "table", "coffee table": "table", "dining table": "table", "end table": "table",
    "side table": "table", "kitchen table": "table", "console table": "table",
    "desk": "desk", "writing desk": "desk", "office desk": "desk",
    "bookcase": "bookshelf", "bookshelf": "bookshelf", "book shelf": "bookshelf",
    "shelf": "shelves", "shelving": "shelves", "shelves": "shelves",
    "wardrobe": "wardrobe", "closet": "wardrobe", "armoire": "wardrobe",
    "cabinet": "cabinet", "cupboard": "cabinet", "sideboard": "cabinet", "credenza": "cabinet",
    "kitchen cabinet": "cabinet", "dresser": "dresser", "chest of drawers": "dresser",
    "commode": "dresser",
    # the rest of a room
    "tv": "television", "television": "television", "fridge": "refridgerator",
    "refrigerator": "refridgerator", "rug": "floor mat", "carpet": "floor mat",
    "mat": "floor mat", "cushion": "pillow", "washbasin": "sink", "basin": "sink",
    "bath": "bathtub", "tub": "bathtub", "lantern": "lamp", "light": "lamp",
    "painting": "picture", "poster": "picture",
    # head nouns of props, which the words before them only describe
    "brush": "otherprop", "fan": "otherprop", "clock": "otherprop", "sign": "otherprop",
    "dispenser": "otherprop", "holder": "otherprop", "rack": "otherprop", "cup": "otherprop",
    "glass": "otherprop", "bottle": "otherprop", "plant": "otherprop", "vase": "otherprop",
    "toy": "otherprop", "sheet": "otherprop", "cover": "otherprop", "radiator": "otherprop",
    **{name: name for name in NYU40_NAMES},
}  # fmt: skip
# canonical names of furniture (what `furniture_kind` answers)
FURNITURE_CLASSES = frozenset({
    "sofa", "armchair", "chair", "stool", "bench", "bed", "toilet", "night stand", "table",
    "desk", "bookshelf", "shelves", "wardrobe", "cabinet", "dresser", "counter"})
# words that end the head of a name: "chair with cushion" is a chair, "table with cloth" a table
_PREPOSITIONS = {"with", "without", "and", "for", "on", "in", "of", "from", "by"}
_LONGEST = max(len(k.split()) for k in SYNONYMS)


def clean_label(name: str) -> str:
    """A label from a file stem or node name: drops a resolution suffix ("_1k", "_4k") and
    Blender's duplicate suffix (".001")."""
    name = re.sub(r"\.\d{3}$", "", name.strip())
    return re.sub(r"[_\-]\d+k$", "", name, flags=re.IGNORECASE) or name


def label_words(name: str) -> list[str]:
    """Lower-case words of a name: camelCase, digits, underscores, hyphens, dots and spaces
    all separate words ("bedsideTable2" -> ["bedside", "table"], "Settee_02" -> ["settee"],
    "XMLFile" -> ["xml", "file"]); digits and a resolution suffix ("_1k") are dropped."""
    name = re.sub(r"(?<=[a-z])(?=[A-Z])|(?<=[A-Z])(?=[A-Z][a-z])", " ", clean_label(name))
    return [w.lower() for w in re.findall(r"[A-Za-z]+", name)]


def _singulars(word: str) -> list[str]:
    """The word and its possible singulars: chairs -> chair, benches -> bench, shelves -> shelf."""
    out = [word]
    if word.endswith("ves"):
        out.append(word[:-3] + "f")
    if word.endswith("es"):
        out.append(word[:-2])
    if word.endswith("s") and not word.endswith("ss"):
        out.append(word[:-1])
    return out


def _lookup(words: list[str]) -> str | None:
    """The canonical name of a phrase (its last word may be plural), or None."""
    for last in _singulars(words[-1]):
        phrase = " ".join([*words[:-1], last])
        if phrase in SYNONYMS:
            return SYNONYMS[phrase]
    return None


def label_class(label: str) -> str | None:
    """The canonical name (a NYU40 class or an `EXTRA_KINDS` kind) a free label names, or None.

    The head noun decides: phrases naming something across a preposition first ("chest of
    drawers"), then the longest phrase ending at the last word before any preposition ("oak
    chair" -> chair, "chair with cushion" -> chair), then phrases ending at earlier words
    ("wooden bookshelf worn" -> bookshelf), then the words after the preposition ("built in
    wardrobe"). A prop's head noun stops the search ("toilet brush" -> otherprop, not toilet)."""
    words = label_words(label)
    if not words:
        return None
    text = " ".join(words)
    for key, value in SYNONYMS.items():
        if " " in key and set(key.split()) & _PREPOSITIONS and f" {key} " in f" {text} ":
            return value
    head = next((k for k, w in enumerate(words) if w in _PREPOSITIONS and k > 0), len(words))
    for end in [*range(head, 0, -1), *range(len(words), head, -1)]:
        for n in range(min(_LONGEST, end), 0, -1):
            found = _lookup(words[end - n:end])
            if found is not None:
                return found
    return None


def furniture_kind(label: str) -> str | None:
    """`label_class(label)` when it is a piece of furniture (`FURNITURE_CLASSES`), else None."""
    found = label_class(label)
    return found if found in FURNITURE_CLASSES else None


def nyu40_of(canonical: str) -> int:
    """NYU40 id of a canonical name (`label_class`'s answers)."""
    return NYU40_ID[EXTRA_KINDS.get(canonical, canonical)]


def guess_nyu40(label: str) -> int:
    """NYU40 id of a free label by its head noun (`label_class`): "painted_wooden_stool" ->
    chair, "oakChair" -> chair, "couch" -> sofa, "kitchen cabinets" -> cabinet. Falls back to
    otherfurniture (39)."""
    found = label_class(label)
    return nyu40_of(found) if found is not None else NYU40_ID["otherfurniture"]


def nyu40_id(label: str) -> int:
    """NYU40 id of a label string: a NYU40 class name (case-insensitive, "_" for " "), else
    `guess_nyu40` (synonyms and compound names: "armchair" -> chair, "Settee_02" -> sofa);
    unknown labels are "otherfurniture" (39)."""
    key = label.strip().lower().replace("_", " ")
    return NYU40_ID[key] if key in NYU40_ID else guess_nyu40(label)
