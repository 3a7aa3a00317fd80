"""The per-epoch progress line's durations."""

import pytest

from jedi.callbacks.progress import format_duration


@pytest.mark.parametrize(("seconds", "text"), [(0.4, "0s"), (59.6, "1m00s"), (61, "1m01s"), (3599, "59m59s"),
                                                (3600, "1h00m"), (11 * 3600 + 17 * 60 + 5, "11h17m")])
def test_durations_read_like_a_clock(seconds, text):
    assert format_duration(seconds) == text
