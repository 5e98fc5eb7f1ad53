"""msgs_json/ is generated from the .msg files and in sync; the JSON form validates against it."""
import json
import pathlib
import random

import jsonschema
import pytest

from railvib.io import msg_schema
from railvib.io.msg_schema import PUBLISHED_TYPES, check_schemas, schema_filename, to_json
from tests.helpers.random_messages import random_message

ROOT = pathlib.Path(__file__).resolve().parents[1]
MSGS_JSON = ROOT / "msgs_json"


def test_msgs_json_is_in_sync_with_msg_files():
    problems = check_schemas(MSGS_JSON)
    assert problems == [], "msgs_json/ is stale; run: ./run railvib msgs-json --write\n" + "\n".join(problems)


def test_check_detects_a_stale_schema(tmp_path):
    msg_schema.write_schemas(tmp_path)
    victim = tmp_path / schema_filename("railvib_msgs/msg/VibrationAlarm")
    victim.write_text(victim.read_text().replace("Sensor that exceeded.", "Sensor."))
    (tmp_path / "old.Thing.schema.json").write_text("{}")
    problems = check_schemas(tmp_path)
    assert any("VibrationAlarm" in p and "out of date" in p for p in problems)
    assert any("old.Thing" in p for p in problems)


def test_schema_carries_units_from_msg_comments_and_resolves_nested_types():
    schema = json.loads((MSGS_JSON / schema_filename("railvib_msgs/msg/VibrationChunk")).read_text())
    assert "[Hz]" in schema["properties"]["sample_rate"]["description"]
    assert schema["properties"]["header"]["$ref"] == "#/$defs/std_msgs.msg.Header"
    assert "builtin_interfaces.msg.Time" in schema["$defs"]
    assert schema["x-ros-constants"]["FLAG_CLIPPED"] == 2


@pytest.mark.parametrize("type_name", PUBLISHED_TYPES)
def test_json_form_of_random_messages_validates(type_name):
    schema = json.loads((MSGS_JSON / schema_filename(type_name)).read_text())
    rng = random.Random(4150)
    for _ in range(5):
        jsonschema.validate(to_json(random_message(type_name, rng), type_name), schema)


def test_schema_rejects_wrong_field_type():
    type_name = "railvib_msgs/msg/VibrationAlarm"
    schema = json.loads((MSGS_JSON / schema_filename(type_name)).read_text())
    doc = to_json(random_message(type_name, random.Random(1)), type_name)
    doc["severity"] = "alarm"
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(doc, schema)
