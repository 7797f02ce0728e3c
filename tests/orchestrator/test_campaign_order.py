"""The process pool's trial order (orchestrator/campaign.py LongestFirst): every
group's first trial in trial order, then the group whose finished trials took
longest on average, so that the short trials run last."""
from cfmmr.orchestrator.campaign import LongestFirst, Trial


def _trials(spec: dict[str, int]) -> list[Trial]:
    return [Trial(f"{g}-trial{k}", "s.toml", seed=k, group=g) for g, n in spec.items() for k in range(1, n + 1)]


def test_first_of_each_group_then_longest_mean_first():
    order = LongestFirst(_trials({"A": 3, "B": 2, "C": 2}))
    first = [order.pop().key for _ in range(3)]
    assert first == ["A-trial1", "B-trial1", "C-trial1"]
    for key, wall in (("A-trial1", 1.0), ("B-trial1", 5.0), ("C-trial1", 3.0)):
        order.observe(Trial(key, "s.toml", group=key[0]), wall)
    assert order.pop().key == "B-trial2"          # mean 5 s
    assert order.pop().key == "C-trial2"          # mean 3 s (B has none left)
    # A's mean rises above nothing left elsewhere: its trials in trial order
    assert [order.pop().key, order.pop().key] == ["A-trial2", "A-trial3"]
    assert not order


def test_a_group_without_a_measured_trial_goes_before_measured_ones():
    order = LongestFirst(_trials({"A": 2, "B": 2}))
    a1, b1 = order.pop(), order.pop()
    order.observe(a1, 2.0)
    order.observe(b1, None)                      # a failed trial reports no wall time
    # B has no measure yet (treated as the longest), then A
    assert [order.pop().key, order.pop().key] == ["B-trial2", "A-trial2"]


def test_ties_keep_trial_order():
    order = LongestFirst(_trials({"A": 2, "B": 2}))
    for t in (order.pop(), order.pop()):
        order.observe(t, 1.5)
    assert [order.pop().key, order.pop().key] == ["A-trial2", "B-trial2"]
