"""ThrottledWarnings: one line per key and period, every call counted."""

from softarm_control.ros.throttled import ThrottledWarnings


class Lines:
    def __init__(self) -> None:
        self.lines: list[str] = []

    def warning(self, message: str) -> None:
        self.lines.append(message)


def test_one_line_per_key_within_the_period_and_every_call_counted():
    log = Lines()
    w = ThrottledWarnings(log, period_s=3600.0)
    assert w.warn('a', 'first a')
    assert not w.warn('a', 'second a')          # same key within the period: silent
    assert w.warn('b', 'first b')               # another key is not silenced by 'a'
    assert w.ignoring('joint_states', ValueError('position: NaN'))
    assert log.lines == ['first a', 'first b', 'ignoring joint_states: position: NaN']
    assert w.counts == {'a': 2, 'b': 1, 'joint_states': 1} and w.total == 4


def test_period_zero_logs_every_call():
    log = Lines()
    w = ThrottledWarnings(log, period_s=0.0)
    for _ in range(3):
        w.warn('a', 'again')
    assert log.lines == ['again'] * 3
