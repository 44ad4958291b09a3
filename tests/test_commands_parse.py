"""Command payloads: what is accepted, and refusals that name the field and the range."""

import pytest

from crawld.daemon.commands import CommandError, parse
from crawld.config import CommandConfig

LIM = CommandConfig()


@pytest.mark.parametrize("field, raw, value", [
    ("speed", b"1.5", 1.5),
    ("speed", b' {"value": 0.5} ', 0.5),
    ("speed", b"0", 0.0),
    ("turn", b"-0.5", -0.5),
    ("turn", b'{"value": 1}', 1.0),
    ("gait", b"trot", "trot"),
    ("gait", b'{"value": "crawl"}', "crawl"),
    ("mode", b"start", "start"),
    ("mode", b"rest\n", "rest"),
])
def test_valid_payloads_plain_or_json(field, raw, value):
    assert parse(field, raw, LIM) == value


@pytest.mark.parametrize("field, raw, needle", [
    ("speed", b"-1", "speed: expected 0 (hold still) or a number in [0.3, 1.6]"),
    ("speed", b"nan", "speed: expected 0 (hold still) or a number in [0.3, 1.6]"),
    ("speed", b"inf", "speed: expected 0 (hold still) or a number in [0.3, 1.6]"),
    ("speed", b"abc", "speed: expected 0 (hold still) or a number in [0.3, 1.6]"),
    ("speed", b'{"value": true}', "speed: expected 0 (hold still) or a number"),
    ("speed", b'{"value": [1]}', "speed: expected 0 (hold still) or a number"),
    ("speed", b'{"v": 1}', 'exactly {"value": ...}'),
    ("speed", b"{broken", "malformed JSON"),
    ("speed", b"", "speed: empty payload"),
    ("speed", b"\xff\xfe\x00", "not UTF-8"),
    ("speed", b"1\x00", "printable"),
    ("speed", b"1" * 300, "longer than"),
    ("turn", b"2", "turn: expected a number in [-1, 1]"),
    ("gait", b"moonwalk", "gait: expected one of crawl, trot, pace, bound, walk"),
    ("mode", b"explode", "mode: expected one of start, stop, rest"),
])
def test_refusals_name_the_field_and_the_allowed_range(field, raw, needle):
    with pytest.raises(CommandError) as e:
        parse(field, raw, LIM)
    assert needle in str(e.value)


def test_speed_zero_holds_still_even_below_the_stable_range():
    lim = CommandConfig(speed_min=0.5, speed_max=1.5)
    assert parse("speed", b"0", lim) == 0.0
    assert parse("speed", b"0.5", lim) == 0.5
    with pytest.raises(CommandError, match=r"0 \(hold still\) or a number in \[0.5, 1.5\]"):
        parse("speed", b"0.2", lim)


def test_speed_range_follows_config():
    lim = CommandConfig(speed_min=0.5, speed_max=1.5)
    with pytest.raises(CommandError, match=r"\[0.5, 1.5\]"):
        parse("speed", b"1.8", lim)
