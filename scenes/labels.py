"""NYU40 semantic classes (the label set of ScanNet benchmarks and HUMANISE) and the mapping of
everyday furniture names onto them."""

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

# everyday names -> NYU40 class, following ScanNet's scannetv2-labels.combined.tsv where it has them
_ALIASES: dict[str, str] = {
    "armchair": "chair", "stool": "chair", "office chair": "chair", "bench": "otherfurniture",
    "couch": "sofa", "coffee table": "table", "dining table": "table", "end table": "table",
    "nightstand": "night stand", "bookcase": "bookshelf", "kitchen cabinet": "cabinet",
    "wardrobe": "cabinet", "tv": "television", "fridge": "refridgerator", "rug": "floor mat",
}  # fmt: skip


def nyu40_id(label: str) -> int:
    """NYU40 id of a label string (case-insensitive; aliases like "armchair" -> chair);
    unknown labels are "otherfurniture" (39)."""
    key = label.strip().lower().replace("_", " ")
    key = _ALIASES.get(key, key)
    return NYU40_ID.get(key, NYU40_ID["otherfurniture"])


def clean_label(name: str) -> str:
    """A label from a file stem or node name: drops a resolution suffix ("_1k", "_4k") and
    Blender's duplicate suffix (".001")."""
    name = re.sub(r"\.\d{3}$", "", name.strip())
    return re.sub(r"[_\-]\d+k$", "", name, flags=re.IGNORECASE) or name


def guess_nyu40(label: str) -> int:
    """NYU40 id of a free label: the whole label, else its last word or word pair naming a
    class ("painted_wooden_stool" -> chair, "wooden_bookshelf_worn" -> bookshelf); plurals are
    tried singular. Falls back to otherfurniture (39)."""
    words = [w for w in re.split(r"[^a-z]+", label.lower()) if w]
    phrases = [" ".join(words)] + [" ".join(words[i:i + n]) for n in (2, 1)
                                   for i in range(len(words) - n, -1, -1)]
    for phrase in phrases:
        for cand in (phrase, phrase[:-1] if phrase.endswith("s") else None):
            if cand and (nyu40_id(cand) != NYU40_ID["otherfurniture"] or cand == "otherfurniture"):
                return nyu40_id(cand)
    return NYU40_ID["otherfurniture"]
