"""Client messages: every malformed or unknown one is refused with a named field."""

from __future__ import annotations

import pytest

from bayesteach.web.protocol import (
    MAX_MESSAGE_CHARS,
    MoveBall,
    NewRoom,
    ProtocolError,
    SpeedChange,
    Watch,
    error_message,
    parse_client_message,
)


@pytest.mark.parametrize("text, expected", [
    ('{"type": "reward"}', {"type": "reward"}),
    ('{"type": "pause", "paused": true}', {"type": "pause", "paused": True}),
    ('{"type": "speed", "value": 2}', {"type": "speed", "value": 2.0}),
    ('{"type": "new_room"}', {"type": "new_room", "seed": None, "layout": "random",
                            "model": None}),
    ('{"type": "new_room", "seed": 7, "layout": "paper"}',
     {"type": "new_room", "seed": 7, "layout": "paper", "model": None}),
    ('{"type": "new_room", "layout": "same", "model": "progress"}',
     {"type": "new_room", "seed": None, "layout": "same", "model": "progress"}),
    ('{"type": "move_ball", "ball": 2, "x": 100, "y": 250.5}',
     {"type": "move_ball", "ball": 2, "x": 100.0, "y": 250.5}),
    ('{"type": "finish"}', {"type": "finish"}),
    ('{"type": "watch"}', {"type": "watch", "teacher": "shaping", "task": None,
                            "model": None}),
    ('{"type": "watch", "teacher": "noisy", "task": {"mov": 0, "wrt": 3, "distance_mm": 400}}',
     {"type": "watch", "teacher": "noisy", "task": {"mov": 0, "wrt": 3, "distance_mm": 400.0},
      "model": None}),
])
def test_valid_messages(text, expected):
    assert parse_client_message(text).model_dump() == expected


def test_message_classes():
    assert isinstance(parse_client_message('{"type":"speed","value":1}'), SpeedChange)
    assert isinstance(parse_client_message('{"type":"new_room"}'), NewRoom)
    assert isinstance(parse_client_message('{"type":"move_ball","ball":1,"x":1,"y":1}'),
                      MoveBall)
    assert isinstance(parse_client_message('{"type":"watch"}'), Watch)


@pytest.mark.parametrize("text, field, words", [
    ("nope", None, "not valid JSON"),
    ('{"type": "reward"', None, "not valid JSON"),
    ("[1, 2]", None, "JSON object"),
    ("42", None, "JSON object"),
    ("{}", "type", "no \"type\""),
    ('{"type": "warp"}', "type", "unknown message type 'warp'"),
    ('{"type": 5}', "type", "unknown message type"),
    ('{"type": "reward", "extra": 1}', "extra", "unknown field 'extra'"),
    ('{"type": "pause"}', "paused", "needs 'paused'"),
    ('{"type": "pause", "paused": "yes"}', "paused", "boolean"),
    ('{"type": "speed", "value": "3"}', "value", "number"),
    ('{"type": "speed", "value": 0}', "value", "greater than 0"),
    ('{"type": "speed", "value": 1000}', "value", "less than or equal to 50"),
    ('{"type": "speed", "value": NaN}', "value", "finite"),
    ('{"type": "move_ball", "ball": 1.5, "x": 1, "y": 1}', "ball", "integer"),
    ('{"type": "move_ball", "ball": true, "x": 1, "y": 1}', "ball", "integer"),
    ('{"type": "move_ball", "ball": 0, "x": 1, "y": 1}', "ball", "greater than or equal to 1"),
    ('{"type": "move_ball", "ball": 1, "x": 1}', "y", "needs 'y'"),
    ('{"type": "new_room", "layout": "moon"}', "layout", "'random', 'paper' or 'same'"),
    ('{"type": "new_room", "seed": -1}', "seed", "greater than or equal to 0"),
    ('{"type": "watch", "task": {"mov": "x", "wrt": 2, "distance_mm": 3}}', "task.mov",
     "integer"),
    ('{"type": "watch", "task": {"mov": 1, "wrt": 2}}', "task.distance_mm", "needs"),
])
def test_bad_messages_name_the_problem(text, field, words):
    with pytest.raises(ProtocolError) as info:
        parse_client_message(text)
    exc = info.value
    assert exc.field == field
    assert words in exc.message
    msg = error_message(exc)
    assert msg["type"] == "error" and msg["field"] == field and msg["message"] == exc.message


def test_binary_and_oversized_messages_are_refused():
    with pytest.raises(ProtocolError, match="text frames"):
        parse_client_message(b'{"type": "reward"}')
    with pytest.raises(ProtocolError, match="text frames"):
        parse_client_message(None)
    with pytest.raises(ProtocolError, match="too long"):
        parse_client_message('{"type": "reward", "x": "' + "a" * MAX_MESSAGE_CHARS + '"}')


def test_request_type_is_reported_for_known_messages():
    with pytest.raises(ProtocolError) as info:
        parse_client_message('{"type": "move_ball", "ball": "2", "x": 1, "y": 1}')
    assert info.value.request == "move_ball"
