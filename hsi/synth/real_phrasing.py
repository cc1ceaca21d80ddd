"""Real human phrasing for caption paraphrases, measured on descriptions people wrote.

The engine's paraphrases (`hsi.synth.paraphrase`) draw their subjects and clause joins evenly
from short lists. People write otherwise: over the 12,164 KIT Motion-Language descriptions of
`../shared/data/text/kitml_annotations.json`, most start with "a person", about one in six uses
the progressive ("a person is walking forwards."), and clauses are joined by "and" far more often
than by "first ..., and finally". `Phrasing` holds those shares, measured from any list of
descriptions (`Phrasing.from_texts`) or from the KIT-ML file (`load_phrasing`), and
`real_paraphrases` rewords a caption with them: the same clauses (`paraphrase.reword`, so the
same facts), with a subject, a tense and a join drawn with the real frequencies.

The texts give phrasing only: no motion, and nothing of what they describe enters a caption.
"""

from __future__ import annotations

import json
import re
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

from hsi.synth.paraphrase import distinct_rewordings, reword, split_clauses

#: well-formed subjects people use (misspellings such as "a peron" and bare "human" are left out)
SUBJECTS = ("a person", "a human", "someone", "the person", "somebody", "a man", "the human",
            "a woman")
#: joins of clauses in order, as `real_paraphrases` writes them; the measure counts the first that
#: a description holds, most specific first
JOINS = {"and then": ", and then ", "then": ", then ", "and": " and "}
_SUBJECT = re.compile(r"^(" + "|".join(SUBJECTS) + r")\b")
_PROGRESSIVE = re.compile(r"^(?:" + "|".join(SUBJECTS) + r") is \w+ing\b")
_JOIN_WORDS = {"and then": re.compile(r"\band then\b"), "then": re.compile(r"\bthen\b"),
               "and": re.compile(r"\band\b")}
# verbs whose -ing form doubles the last consonant
_DOUBLE = {"sit", "run", "jog", "hop", "step", "clap", "squat", "jab", "sidestep", "get", "put",
           "stop", "drop", "skip", "swim"}


class PhrasingError(ValueError):
    """A descriptions file that cannot be read as KIT-ML annotations."""


@dataclass(frozen=True)
class Phrasing:
    """Shares measured on `sentences` descriptions: `subjects` ((subject, share), summing to 1
    over the descriptions that start with one of SUBJECTS), `progressive` (the share of those
    in the progressive, "<subject> is <verb>ing"), `joins` ((join, share) over the descriptions
    holding one of the words of JOINS; the most specific counts, and a bare "and" is counted
    wherever it stands, also between nouns, so the "and" share is an upper bound)."""

    def __post_init__(self) -> None:
        for name, pairs in (("subjects", self.subjects), ("joins", self.joins)):
            known = SUBJECTS if name == "subjects" else tuple(JOINS)
            if not pairs or any(k not in known or not v > 0 for k, v in pairs):
                raise PhrasingError(f"Phrasing.{name}: expected (name, share > 0) pairs of "
                                    f"{list(known)}, got {pairs!r}")
        if not 0.0 <= self.progressive <= 1.0:
            raise PhrasingError(f"Phrasing.progressive={self.progressive!r}: expected a share "
                                "in [0, 1]")

    subjects: tuple[tuple[str, float], ...]
    progressive: float
    joins: tuple[tuple[str, float], ...]
    sentences: int

    @classmethod
    def from_texts(cls, texts: Iterable[str]) -> Phrasing:
        subjects: Counter[str] = Counter()
        joins: Counter[str] = Counter()
        progressive = total = 0
        for raw in texts:
            total += 1
            text = " ".join(str(raw).lower().split())
            m = _SUBJECT.match(text)
            if m:
                subjects[m.group(1)] += 1
                progressive += bool(_PROGRESSIVE.match(text))
            for name, pattern in _JOIN_WORDS.items():
                if pattern.search(text):
                    joins[name] += 1
                    break
        if not subjects or not joins:
            raise PhrasingError(f"{total} description(s) with {sum(subjects.values())} known "
                                f"subject(s) and {sum(joins.values())} joined clause(s): too "
                                f"few to measure phrasing (subjects: {list(SUBJECTS)})")
        n_subj, n_join = sum(subjects.values()), sum(joins.values())
        return cls(tuple((s, subjects[s] / n_subj) for s in SUBJECTS if subjects[s]),
                   progressive / n_subj, tuple((j, joins[j] / n_join) for j in JOINS if joins[j]),
                   total)

    @classmethod
    def from_kitml(cls, path: str | Path) -> Phrasing:
        """The phrasing of a KIT-ML annotations file (TMR's unified JSON: {id: {"annotations":
        [{"text": ...}, ...]}, ...}); plain JSON, nothing executed."""
        path = Path(path)
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
            raise PhrasingError(f"{path}: cannot read it as JSON ({err})") from None
        if not isinstance(data, dict):
            raise PhrasingError(f"{path}: expected a JSON object {{id: {{\"annotations\": "
                                f"[...]}}}}, got {type(data).__name__}")
        texts = []
        for key, entry in data.items():
            notes = entry.get("annotations") if isinstance(entry, dict) else None
            if not isinstance(notes, list) or not all(isinstance(a, dict) and isinstance(
                    a.get("text"), str) for a in notes):
                raise PhrasingError(f"{path}: entry {key!r} has no list of annotations with a "
                                    "'text' string (the KIT-ML layout)")
            texts += [a["text"] for a in notes]
        try:
            return cls.from_texts(texts)
        except PhrasingError as err:
            raise PhrasingError(f"{path}: {err}") from None


def kitml_path(root: str | Path | None = None) -> Path:
    """Where the KIT-ML descriptions are: `<data root>/text/kitml_annotations.json`."""
    from msq_hsi.paths import data_root

    return data_root(root) / "text" / "kitml_annotations.json"


def load_phrasing(path: str | None = None) -> Phrasing:
    """The phrasing of the KIT-ML file (default `kitml_path()`, resolved at each call), measured
    once per file and process; FileNotFoundError names the file when it is absent."""
    return _measured(Path(path) if path else kitml_path())


@cache
def _measured(file: Path) -> Phrasing:
    if not file.is_file():
        raise FileNotFoundError(f"{file}: the real descriptions are not there (the data "
                                "folder's text/kitml_annotations.json; set MSQ_HSI_DATA)")
    return Phrasing.from_kitml(file)


def ing(verb: str) -> str:
    """The -ing form of a third-person verb: walks -> walking, sits -> sitting, lies -> lying,
    waves -> waving, punches -> punching, goes -> going."""
    if verb in ("goes", "does"):
        base = verb[:-2]
    elif verb.endswith("ies") and len(verb) <= 5:  # lies, dies, ties: -ie verbs
        return verb[:-3] + "ying"
    elif verb.endswith("ies"):  # carries, hurries: -y verbs
        base = verb[:-3] + "y"
    elif re.search(r"(ch|sh|x|ss)es$", verb):
        base = verb[:-2]
    elif verb.endswith("s"):
        base = verb[:-1]
    else:
        base = verb
    if base in _DOUBLE:
        return base + base[-1] + "ing"
    if base.endswith("e") and not base.endswith("ee") and len(base) > 2:
        return base[:-1] + "ing"
    return base + "ing"


def progressive(clauses: Sequence[str]) -> list[str]:
    """Clauses in the present simple -> the progressive: "is walking forward" first, then
    "sitting down" (the "is" is not repeated); the verb after an inner "and" too ("walks and
    turns left" -> "walking and turning left"); a clause that starts with "is" stays."""
    out = []
    for i, clause in enumerate(clauses):
        verb, _, rest = clause.partition(" ")
        if verb == "is":
            out.append(clause)
            continue
        word = verb.rstrip(",;")
        rest = re.sub(r"\band (\w+s)\b", lambda m: "and " + ing(m.group(1)), rest)
        form = ing(word) + verb[len(word):] + (f" {rest}" if rest else "")
        out.append(f"is {form}" if i == 0 else form)
    return out


def _draw(pairs: tuple[tuple[str, float], ...], rng: np.random.Generator) -> str:
    names, shares = zip(*pairs, strict=True)
    return names[int(rng.choice(len(names), p=np.asarray(shares) / sum(shares)))]


def real_paraphrases(caption: str, rng: np.random.Generator, count: int,
                     phrasing: Phrasing) -> list[str]:
    """Up to `count` distinct rewordings of a `describe_motion` caption that differ from it:
    each clause reworded (`paraphrase.reword`), then a subject, a tense and a join drawn with
    `phrasing`'s shares (seeded)."""
    _, clauses = split_clauses(caption)

    def make() -> str:
        words = [reword(c, rng) for c in clauses]
        if rng.random() < phrasing.progressive:
            words = progressive(words)
        join = JOINS[_draw(phrasing.joins, rng)] if len(words) > 1 else ""
        body = ", ".join(words[:-1]) + join + words[-1] if len(words) > 1 else words[0]
        return f"{_draw(phrasing.subjects, rng)} {body}."

    return distinct_rewordings(caption, count, make)
