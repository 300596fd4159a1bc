"""Question parser: IQUAD V1's real questions, paraphrases and refusals."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from services.planner.question import Question, QuestionError, parse_question
from world.vocabulary import CLASS_NAMES, OBJECT_CLASSES, RECEPTACLE_CLASSES

IQUAD_DIR = Path(__file__).resolve().parents[4] / "shared" / "data" / "iquad"
IQUAD_FILES = ("unseen_existence.csv", "unseen_counting.csv", "unseen_contains.csv")
IQUAD_TYPES = {"0": "existence", "1": "counting", "2": "contains"}
IQUAD_NONE = 21


def iquad_rows() -> list[dict[str, str]]:
    """All rows of the three IQUAD V1 question files."""
    rows: list[dict[str, str]] = []
    for name in IQUAD_FILES:
        with open(IQUAD_DIR / name, newline="") as f:
            rows.extend(csv.DictReader(f))
    return rows


def expected(row: dict[str, str]) -> Question:
    """The question a CSV row stands for, in our vocabulary names (IQUAD ids match our class ids)."""
    container_id = int(row["container_id"])
    container = None if container_id == IQUAD_NONE else CLASS_NAMES[container_id]
    return Question(IQUAD_TYPES[row["question_type"]], CLASS_NAMES[int(row["object_id"])], container)


@pytest.mark.skipif(not IQUAD_DIR.is_dir(), reason=f"IQUAD V1 question files not present at {IQUAD_DIR}")
def test_iquad_questions_all_parse() -> None:
    """Every IQUAD V1 unseen-scene question parses to its row's type, object and container."""
    rows = iquad_rows()
    assert len(rows) == 1920
    failures = []
    for row in rows:
        want = expected(row)
        try:
            got = parse_question(row["question"])
        except QuestionError as e:
            failures.append(f"{row['question']!r}: {e.reason}")
            continue
        if got != want:
            failures.append(f"{row['question']!r}: got {got}, want {want}")
    assert not failures, f"{len(failures)} of {len(rows)} failed:\n" + "\n".join(failures[:20])


def test_iquad_ids_match_vocabulary() -> None:
    """IQUAD's object ids 1..20 are our class ids (objects then receptacles)."""
    assert CLASS_NAMES[1:] == (*OBJECT_CLASSES, *RECEPTACLE_CLASSES)
    assert (CLASS_NAMES[8], CLASS_NAMES[12], CLASS_NAMES[15], CLASS_NAMES[16], CLASS_NAMES[17]) == (
        "lettuce", "bread", "stove burner", "table top", "garbage can",
    )


PARAPHRASES: list[tuple[str, str, str, str | None]] = [
    ("Are there any apples?", "existence", "apple", None),
    ("Is there an apple here?", "existence", "apple", None),
    ("Is there a mug somewhere nearby?", "existence", "mug", None),
    ("Do you see a knife in the kitchen?", "existence", "knife", None),
    ("Any heads of lettuce around here?", "existence", "lettuce", None),
    ("there's a spoon in this room, right?", "existence", "spoon", None),
    ("Is an apple in the fridge?", "contains", "apple", "fridge"),
    ("Is the apple in the fridge?", "contains", "apple", "fridge"),
    ("Does the fridge contain a tomato?", "contains", "tomato", "fridge"),
    ("Does the microwave have any eggs?", "contains", "egg", "microwave"),
    ("Can you see any mugs in the microwave?", "contains", "mug", "microwave"),
    ("Is there a loaf of bread on the table?", "contains", "bread", "table top"),
    ("Are there loaves of bread on the table top?", "contains", "bread", "table top"),
    ("Is there a plate on the tabletop?", "contains", "plate", "table top"),
    ("Is there a potato on the stove?", "contains", "potato", "stove burner"),
    ("Are potatoes on a stove burner?", "contains", "potato", "stove burner"),
    ("Is there a bowl in the sink?", "contains", "bowl", "sink"),
    ("Is there an egg in the trash?", "contains", "egg", "garbage can"),
    ("Is there an egg in the garbage?", "contains", "egg", "garbage can"),
    ("Any tomatoes in the bin?", "contains", "tomato", "garbage can"),
    ("Are there tomatoes in one of the garbage cans?", "contains", "tomato", "garbage can"),
    ("Is there a fork in the cupboard?", "contains", "fork", "cabinet"),
    ("Is there a fork inside a cabinet?", "contains", "fork", "cabinet"),
    ("Are there knives within the cabinets?", "contains", "knife", "cabinet"),
    ("Is there a container in the refrigerator?", "contains", "container", "fridge"),
    ("How many eggs do we have?", "counting", "egg", None),
    ("Count the forks.", "counting", "fork", None),
    ("What is the number of spoons in the room?", "counting", "spoon", None),
    ("How many knives are there?", "counting", "knife", None),
    ("how many TOMATOES are there in the room", "counting", "tomato", None),
    ("  HOW   many\tloaves of  bread?? ", "counting", "bread", None),
    ("Can you count the heads of lettuce, please?", "counting", "lettuce", None),
    ("IS THERE AN APPLE IN THE FRIDGE!!!", "contains", "apple", "fridge"),
    ("Is there a mug on the stove burners?", "contains", "mug", "stove burner"),
    ("There\u2019s an egg in the sink, correct?", "contains", "egg", "sink"),
]


@pytest.mark.parametrize(("text", "qtype", "obj", "container"), PARAPHRASES)
def test_paraphrases(text: str, qtype: str, obj: str, container: str | None) -> None:
    """Ordinary paraphrases, plurals, multiword names, case, punctuation and spacing parse."""
    assert parse_question(text) == Question(qtype, obj, container)


def test_to_json() -> None:
    """to_json gives type, object and container with None where absent."""
    assert parse_question("How many mugs are there?").to_json() == {
        "type": "counting", "object": "mug", "container": None,
    }
    assert parse_question("Is there a mug in the sink?").to_json() == {
        "type": "contains", "object": "mug", "container": "sink",
    }


REFUSALS: list[tuple[str, str]] = [
    ("What color is the apple?", '"what"'),
    ("Where is the apple?", '"where"'),
    ("Is the fridge open?", '"open"'),
    ("", "empty question"),
    ("   ?! ", "empty question"),
    ("Is there a banana in the room?", 'unknown object "banana"'),
    ("How many bananas are there?", 'unknown object "bananas"'),
    ("Is there an apple in the oven?", 'unknown container "oven"'),
    ("How many fridges are there?", '"fridge" is a container, not an object'),
    ("Is there a sink in the room?", '"sink" is a container, not an object'),
    ("Is there an apple in the bowl?", '"bowl" is an object, not a container'),
    ("Is there an apple under the table?", '"under"'),
    ("Is there an apple near the fridge?", '"near"'),
    ("Is there an apple or an egg in the fridge?", '"or"'),
    ("Is there an apple and an egg in the room?", "more than one object"),
    ("Is there an apple in the fridge on the table?", "more than one container"),
    ("How many eggs are in the fridge?", "counting inside a container"),
    ("Isn't there an apple?", '"not"'),
    ("How big is the apple?", '"how"'),
    ("Bring me an apple.", '"bring"'),
    ("Apple.", "not a question of a supported type"),
    ("Are there 3 apples in the room?", '"3"'),
    ("Are there any cups?", 'unknown object "cups"'),
    ("Is the fridge empty?", '"empty"'),
]


@pytest.mark.parametrize(("text", "fragment"), REFUSALS)
def test_refusals(text: str, fragment: str) -> None:
    """Unsupported questions and unknown names raise QuestionError naming the problem and what is supported."""
    with pytest.raises(QuestionError) as info:
        parse_question(text)
    message = str(info.value)
    assert fragment in message
    for kind in ("existence", "counting", "contains"):
        assert kind in message
    assert message.lower().count("known objects: spoon, potato") == 1
    assert message.lower().count("known containers: sink, stove burner, table top") == 1


def test_unknown_object_lists_known_objects() -> None:
    """An unknown object word is quoted and followed by the known objects."""
    with pytest.raises(QuestionError) as info:
        parse_question("Is there a banana in the room?")
    assert info.value.reason == f'unknown object "banana"; known objects: {", ".join(OBJECT_CLASSES)}'


def test_question_error_is_value_error() -> None:
    """QuestionError is a ValueError."""
    with pytest.raises(ValueError):
        parse_question("Where is the apple?")


def test_cli_parse_prints_json_and_refuses_with_nonzero_exit() -> None:
    import json
    import subprocess
    import sys

    ok = subprocess.run([sys.executable, "-m", "iqa.cli", "parse", "Is there a mug in the microwave?", "--json"],
                        capture_output=True, text=True, check=False)
    assert ok.returncode == 0
    assert json.loads(ok.stdout) == {"type": "contains", "object": "mug", "container": "microwave"}
    bad = subprocess.run([sys.executable, "-m", "iqa.cli", "parse", "Is there a banana here?", "--json"],
                         capture_output=True, text=True, check=False)
    assert bad.returncode != 0 and "banana" in bad.stderr and "existence" in bad.stderr
