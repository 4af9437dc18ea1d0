"""The benches' interleaved timing: every call takes its turn in each round, a slow one only in its rounds."""

from toolkit.core import timing
from toolkit.core.timing import interleaved_best_ms


def test_calls_alternate_round_by_round_and_the_best_of_each_is_kept(monkeypatch):
    order = []
    durations = {"a": [5, 3, 4], "b": [1, 2, 1]}
    now = [0.0]

    def call(name):
        def fn():
            order.append(name)
            if len(order) > 2:  # after the warm-up call of each, each call takes its scripted time
                now[0] += durations[name].pop(0)
        return fn

    monkeypatch.setattr(timing.time, "perf_counter", lambda: now[0])
    best = interleaved_best_ms({"a": call("a"), "b": call("b")}, repeat=3)
    assert order == ["a", "b", "a", "b", "a", "b", "a", "b"]
    assert best == {"a": 3000.0, "b": 1000.0}


def test_a_slow_call_takes_part_in_its_first_rounds_only():
    counts = {"fast": 0, "slow": 0}

    def counter(name):
        def fn():
            counts[name] += 1
        return fn

    best = interleaved_best_ms({"fast": counter("fast"), "slow": counter("slow")}, repeat=5, rounds={"slow": 2})
    assert counts == {"fast": 6, "slow": 3}  # one warm-up each, then 5 and 2 rounds
    assert all(ms >= 0 for ms in best.values())
