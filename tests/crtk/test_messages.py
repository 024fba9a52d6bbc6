"""The API's gate: every payload is checked field by field, and a refusal names the rule, never the payload."""

import math

import pytest

from telemanip.crtk.keys import MAX_PAYLOAD_BYTES
from telemanip.crtk.messages import MessageError, decode, encode, parse_command

LEASE = "lease-abc"


def test_a_valid_servo_cp_is_read_with_its_orientation_normalised():
    fields = parse_command(
        "servo_cp", encode({"lease": LEASE, "position": [0.0, 0.01, 0.1], "orientation": [0, 0, 0, 1.2], "stamp": 3})
    )
    assert fields == {"lease": LEASE, "position": [0.0, 0.01, 0.1], "orientation": [0.0, 0.0, 0.0, 1.0], "stamp": 3.0}


SECRET = "s3cr3t-payload-marker"


@pytest.mark.parametrize(
    ("command", "payload", "kind"),
    [
        ("servo_cp", b'{"lease": "' + SECRET.encode() + b'", "position": [0, 0', "malformed_json"),
        ("servo_cp", b'{"lease": "l", "position": [NaN, 0, 0.1]}', "malformed_json"),
        ("servo_cp", b'{"lease": "l", "position": [Infinity, 0, 0.1]}', "malformed_json"),
        ("servo_cp", b'{"lease": "l", "position": [1e400, 0, 0.1]}', "malformed_json"),
        ("servo_cp", b'["' + SECRET.encode() + b'"]', "not_an_object"),
        ("servo_cp", encode({"lease": "l", "position": [0, 0, 0.1], "velocity": [SECRET]}), "unknown_field"),
        ("servo_cp", encode({"lease": "l"}), "missing_field"),
        ("servo_cp", encode({"lease": "l", "position": [0, 0]}), "wrong_type"),
        ("servo_cp", encode({"lease": "l", "position": [0, "0", 0.1]}), "wrong_type"),
        ("servo_cp", encode({"lease": "l", "position": [0, True, 0.1]}), "wrong_type"),
        ("servo_cp", encode({"lease": 5, "position": [0, 0, 0.1]}), "wrong_type"),
        ("servo_cp", encode({"lease": "l", "position": [0, 0, 0.1], "orientation": [0, 0, 0, 0]}), "bad_value"),
        ("servo_jp", encode({"lease": "l", "position": [0, 0, 0.1]}), "wrong_type"),
        ("state_command", encode({"lease": "l", "command": SECRET}), "bad_value"),
        ("state_command", encode({"lease": "l", "command": 7}), "bad_value"),
        ("servo_cp", b" " * (MAX_PAYLOAD_BYTES + 1), "too_large"),
        ("take", encode({"token": ["x"]}), "wrong_type"),
    ],
)
def test_a_bad_payload_is_refused_with_its_kind_and_without_echoing_it(command, payload, kind):
    with pytest.raises(MessageError) as refused:
        parse_command(command, payload)
    assert refused.value.kind == kind
    assert SECRET not in refused.value.reason and "NaN" not in refused.value.reason.split("(")[0]
    assert len(refused.value.reason) < 200


def test_an_unknown_field_is_named_only_if_it_is_a_short_name():
    with pytest.raises(MessageError) as short:
        parse_command("hold", encode({"lease": "l", "positon": 1}))
    assert "'positon'" in short.value.reason
    with pytest.raises(MessageError) as long:
        parse_command("hold", encode({"lease": "l", SECRET * 5: 1}))
    assert SECRET not in long.value.reason


def test_an_empty_query_is_an_empty_object():
    assert parse_command("take", None) == {}


def test_encode_and_decode_are_inverse_on_a_pose():
    message = {"stamp": 1.5, "position": [0.1, -0.2, math.pi], "orientation": [0.0, 0.0, 0.0, 1.0]}
    assert decode(encode(message)) == message
