"""Every railvib_msgs message crosses real DDS between two processes with its fields intact."""
import json

from railvib import topics
from railvib.io.msg_schema import PUBLISHED_TYPES
from tests.conftest import start, stop


def test_every_message_round_trips_between_processes(ros_env, tmp_path):
    sent_path = tmp_path / "sent.json"
    all_topics = [*topics.TOPIC_TYPES, topics.sensor_topic("geo_1"), topics.preview_topic("geo_1")]
    echo = start(["-m", "nodes.echo", *all_topics, "--count", str(len(all_topics)), "--timeout", "60"], ros_env)
    pub = start(["tests/helpers/publish_examples.py", str(sent_path), "20261213"], ros_env)
    out, err = echo.communicate(timeout=90)
    stop(pub)
    assert echo.returncode == 0, err
    received = {}
    for line in out.splitlines():
        rec = json.loads(line)
        received[rec["topic"]] = rec
    sent = json.loads(sent_path.read_text())
    assert set(received) == set(sent) and len(sent) == len(PUBLISHED_TYPES)
    for topic, rec in sent.items():
        assert received[topic]["type"] == rec["type"]
        assert received[topic]["msg"] == rec["msg"], topic
