"""Question parsing: English text to an IQUAD question (existence, counting or contains)."""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal

from world.vocabulary import OBJECT_CLASSES, RECEPTACLE_CLASSES

QuestionType = Literal["existence", "counting", "contains"]

# Surface phrases (singular, lower case) for each vocabulary name; every name also stands for itself.
OBJECT_ALIASES: dict[str, str] = {
    "head of lettuce": "lettuce",
    "loaf of bread": "bread",
    "loaf": "bread",
    "coffee mug": "mug",
}
RECEPTACLE_ALIASES: dict[str, str] = {
    "stove": "stove burner",
    "stovetop": "stove burner",
    "stove top": "stove burner",
    "burner": "stove burner",
    "table": "table top",
    "tabletop": "table top",
    "counter": "table top",
    "countertop": "table top",
    "counter top": "table top",
    "garbage": "garbage can",
    "garbage bin": "garbage can",
    "trash": "garbage can",
    "trash can": "garbage can",
    "trash bin": "garbage can",
    "bin": "garbage can",
    "microwave oven": "microwave",
    "refrigerator": "fridge",
    "cupboard": "cabinet",
}

# Plurals of every noun in the names above; the regular ones take "s".
IRREGULAR_PLURALS: dict[str, str] = {
    "knife": "knives",
    "loaf": "loaves",
    "potato": "potatoes",
    "tomato": "tomatoes",
}

# Contractions expanded before anything else.
CONTRACTIONS: dict[str, tuple[str, ...]] = {
    "there's": ("there", "is"),
    "what's": ("what", "is"),
    "where's": ("where", "is"),
    "it's": ("it", "is"),
    "isn't": ("is", "not"),
    "aren't": ("are", "not"),
    "don't": ("do", "not"),
    "doesn't": ("does", "not"),
    "we've": ("we", "have"),
    "you've": ("you", "have"),
    "let's": ("let", "us"),
}

COUNTING_CUES: tuple[tuple[str, ...], ...] = (("how", "many"), ("how", "much"), ("number", "of"), ("count",))
YES_NO_CUES: frozenset[str] = frozenset(
    {"is", "are", "any", "have", "has", "find", "see", "spot", "look", "exist", "exists",
     "contain", "contains", "hold", "holds"}
)
PREPOSITIONS: frozenset[str] = frozenset({"in", "inside", "on", "within", "into"})
CONTAIN_VERBS: frozenset[str] = frozenset({"contain", "contains", "hold", "holds", "have", "has"})
DETERMINERS: frozenset[str] = frozenset(
    {"a", "an", "the", "any", "some", "this", "that", "these", "those", "our", "my", "your", "one", "of"}
)
# Words that carry no content for these questions ("in the room", "somewhere nearby", "please tell me if").
FILLER_WORDS: frozenset[str] = (
    DETERMINERS
    | PREPOSITIONS
    | CONTAIN_VERBS
    | YES_NO_CUES
    | {
        "be", "do", "does", "did", "there", "here", "i", "we", "you", "me", "us", "it",
        "please", "tell", "let", "know", "if", "whether", "think", "believe", "correct", "right", "true",
        "can", "could", "would", "will", "for", "what", "check", "how", "many", "much", "number", "count",
        "total", "altogether", "all", "between", "and", "room", "kitchen", "house", "area", "place",
        "nearby", "around", "somewhere", "anywhere", "located", "kept", "stored", "sitting", "lying", "placed",
    }
)
WH_WORDS: frozenset[str] = frozenset({"what", "where", "which", "who", "whom", "whose", "why", "when"})
PROPERTY_WORDS: frozenset[str] = frozenset(
    {"open", "opened", "closed", "close", "shut", "color", "colour", "size", "big", "small", "large",
     "empty", "full", "hot", "cold", "clean", "dirty", "broken", "sliced", "cooked"}
)
NEGATIONS: frozenset[str] = frozenset({"not", "no", "never", "nothing", "none"})

EXAMPLES: dict[str, str] = {
    "existence": "Is there an apple in the room?",
    "counting": "How many eggs are there in the room?",
    "contains": "Is there a tomato in the fridge?",
}


class QuestionError(ValueError):
    """A question the parser does not understand; the message says what failed and what is supported."""

    def __init__(self, reason: str) -> None:
        """Build the full message from the reason and the supported questions and names."""
        self.reason = reason
        examples = ", ".join(f'{kind} (e.g. "{text}")' for kind, text in EXAMPLES.items())
        parts = [reason, f"Supported question types: {examples}"]
        for label, names in (("known objects", OBJECT_CLASSES), ("known containers", RECEPTACLE_CLASSES)):
            if label not in reason:
                parts.append(f"{label.capitalize()}: {', '.join(names)}")
        super().__init__(". ".join(parts) + ".")


@dataclass(frozen=True)
class Question:
    """A parsed question: its type, the object asked about and, for contains, the container."""

    type: QuestionType
    object: str
    container: str | None = None

    def to_json(self) -> dict[str, str | None]:
        """Return the question as a JSON-ready dictionary."""
        return {"type": self.type, "object": self.object, "container": self.container}


@dataclass(frozen=True)
class _Mention:
    """A vocabulary name found at tokens [start, end)."""

    start: int
    end: int
    name: str
    is_object: bool


def _plural(word: str) -> str:
    """Return the plural of a vocabulary noun."""
    return IRREGULAR_PLURALS.get(word, word + "s")


def _phrase_table() -> dict[tuple[str, ...], tuple[str, bool]]:
    """Map each singular phrase (as a token tuple) to (vocabulary name, is_object)."""
    table: dict[tuple[str, ...], tuple[str, bool]] = {}
    for names, aliases, is_object in (
        (OBJECT_CLASSES, OBJECT_ALIASES, True),
        (RECEPTACLE_CLASSES, RECEPTACLE_ALIASES, False),
    ):
        for phrase, name in {**{n: n for n in names}, **aliases}.items():
            table[tuple(phrase.split())] = (name, is_object)
    return table


PHRASES: dict[tuple[str, ...], tuple[str, bool]] = _phrase_table()
MAX_PHRASE = max(len(p) for p in PHRASES)
# Plural -> singular for every noun in the phrase table ("loaves" -> "loaf", "cans" -> "can").
SINGULAR: dict[str, str] = {_plural(w): w for phrase in PHRASES for w in phrase if w != "of"}


def _tokenise(text: str) -> list[str]:
    """Lower-case the text, expand contractions and split it into words and numbers."""
    words: list[str] = []
    for word in re.findall(r"[a-z0-9]+(?:'[a-z]+)?", text.lower().replace("\u2019", "'")):
        words.extend(CONTRACTIONS.get(word, (word.replace("'", ""),)))
    return words


def _find_mentions(norm: list[str]) -> list[_Mention]:
    """Find vocabulary names left to right, preferring the longest phrase at each position."""
    mentions: list[_Mention] = []
    i = 0
    while i < len(norm):
        for n in range(min(MAX_PHRASE, len(norm) - i), 0, -1):
            hit = PHRASES.get(tuple(norm[i : i + n]))
            if hit:
                mentions.append(_Mention(i, i + n, hit[0], hit[1]))
                i += n
                break
        else:
            i += 1
    return mentions


def _after_preposition(norm: list[str], start: int) -> bool:
    """Whether the tokens before `start` are a preposition followed only by determiners."""
    i = start - 1
    while i >= 0 and norm[i] in DETERMINERS:
        i -= 1
    return i >= 0 and norm[i] in PREPOSITIONS


def _has_counting_cue(norm: list[str]) -> bool:
    """Whether the question asks for a number ("how many", "count", "number of")."""
    return any(tuple(norm[i : i + len(cue)]) == cue for cue in COUNTING_CUES for i in range(len(norm)))


def _check_refusals(norm: list[str], counting: bool) -> None:
    """Refuse questions outside the three types: wh-questions, properties, negations."""
    for i, word in enumerate(norm):
        if word in WH_WORDS and not (counting and word == "what"):
            raise QuestionError(f'"{word}" questions are not supported')
        if word == "how" and norm[i + 1 : i + 2] not in (["many"], ["much"]):
            raise QuestionError('"how" questions other than "how many" are not supported')
        if word in PROPERTY_WORDS:
            raise QuestionError(f'questions about properties or states ("{word}") are not supported')
        if word in NEGATIONS:
            raise QuestionError(f'negated questions ("{word}") are not supported')


def _unknown_words(
    words: list[str], norm: list[str], mentions: list[_Mention], has_object: bool, counting: bool
) -> None:
    """Refuse the first run of words that is neither a vocabulary name nor a filler word (numbers only in counting)."""
    known = {i for m in mentions for i in range(m.start, m.end)}
    known |= {i for i, w in enumerate(norm) if counting and w.isdigit()}
    i = 0
    while i < len(norm):
        if i in known or norm[i] in FILLER_WORDS:
            i += 1
            continue
        j = i
        while j < len(norm) and j not in known and norm[j] not in FILLER_WORDS:
            j += 1
        phrase = " ".join(words[i:j])
        if _after_preposition(norm, i):
            raise QuestionError(f'unknown container "{phrase}"; known containers: {", ".join(RECEPTACLE_CLASSES)}')
        if not has_object:
            raise QuestionError(f'unknown object "{phrase}"; known objects: {", ".join(OBJECT_CLASSES)}')
        raise QuestionError(f'did not understand "{phrase}"')


def _container(norm: list[str], mentions: list[_Mention]) -> str | None:
    """Return the receptacle named as the container, refusing receptacles used any other way."""
    containers: set[str] = set()
    for m in mentions:
        in_place = _after_preposition(norm, m.start)
        if m.is_object:
            if in_place:
                raise QuestionError(
                    f'"{m.name}" is an object, not a container; known containers: {", ".join(RECEPTACLE_CLASSES)}'
                )
            continue
        if in_place or any(w in CONTAIN_VERBS for w in norm[m.end :]):
            containers.add(m.name)
        else:
            raise QuestionError(
                f'"{m.name}" is a container, not an object; known objects: {", ".join(OBJECT_CLASSES)}'
            )
    if len(containers) > 1:
        raise QuestionError(f"more than one container ({', '.join(sorted(containers))}); ask about one at a time")
    return containers.pop() if containers else None


MAX_QUESTION_CHARS = 500  # the longest IQUAD question is under 60


def parse_question(text: str) -> Question:
    """Parse an English question into a Question, raising QuestionError if it is not understood."""
    if len(text) > MAX_QUESTION_CHARS:
        raise QuestionError(f"a question of {len(text)} characters is too long (at most {MAX_QUESTION_CHARS})")
    words = _tokenise(text)
    if not words:
        raise QuestionError("empty question")
    norm = [SINGULAR.get(w, w) for w in words]
    counting = _has_counting_cue(norm)
    _check_refusals(norm, counting)
    mentions = _find_mentions(norm)
    objects = sorted({m.name for m in mentions if m.is_object})
    _unknown_words(words, norm, mentions, bool(objects), counting)
    if not counting and not YES_NO_CUES.intersection(norm):
        raise QuestionError(f'"{text.strip()}" is not a question of a supported type')
    if not objects:
        receptacles = [m.name for m in mentions]
        if receptacles:
            raise QuestionError(
                f'"{receptacles[0]}" is a container, not an object; known objects: {", ".join(OBJECT_CLASSES)}'
            )
        raise QuestionError(f"no object named; known objects: {', '.join(OBJECT_CLASSES)}")
    container = _container(norm, mentions)
    if len(objects) > 1:
        raise QuestionError(f"more than one object ({', '.join(objects)}); ask about one at a time")
    if counting:
        if container is not None:
            raise QuestionError(
                f'counting inside a container ("{container}") is not supported; counting questions count in the room'
            )
        return Question("counting", objects[0])
    return Question("contains" if container else "existence", objects[0], container)
