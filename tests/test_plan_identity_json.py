"""plan.json's bytes: ``dumps_indented`` writes exactly what
``json.dumps(json_safe(x), indent=1, allow_nan=False)`` writes (planner/core/plan_identity.py),
for every kind of value a plan holds and for the errors it refuses."""

from __future__ import annotations

import json

import numpy as np
import pytest

from planner.core.plan_identity import dumps_indented, json_safe, plan_bytes


def _reference(x) -> str:
    return json.dumps(json_safe(x), indent=1, allow_nan=False)


def _random_value(rng: np.random.Generator, depth: int = 0):
    kind = int(rng.integers(0, 12 if depth < 4 else 7))
    floats = [0.1, -0.0, 1e-300, 1.5e300, float("nan"), float("inf"), -float("inf"), 2.0 / 3.0]
    if kind == 0:
        return float(rng.normal()) * 10.0 ** int(rng.integers(-12, 12))
    if kind == 1:
        return floats[int(rng.integers(len(floats)))]
    if kind == 2:
        return int(rng.integers(-10**12, 10**12))
    if kind == 3:
        return [None, True, False][int(rng.integers(3))]
    if kind == 4:
        return ["", "entry_bar", 'quote " and \\ back', "</script>", "µm ±1 °", "tab\tnew\nline", "\u2603"][
            int(rng.integers(7))]
    if kind == 5:
        return np.float64(rng.normal())
    if kind == 6:
        return []
    if kind == 7:  # a float array as a list, some non-finite
        v = rng.normal(size=int(rng.integers(1, 9))).tolist()
        if rng.random() < 0.3:
            v[0] = float("nan")
        return v
    if kind == 8:
        return rng.integers(-5, 5, size=int(rng.integers(1, 6))).tolist()
    if kind == 9:
        return tuple(_random_value(rng, depth + 1) for _ in range(int(rng.integers(0, 4))))
    if kind == 10:
        return [_random_value(rng, depth + 1) for _ in range(int(rng.integers(0, 5)))]
    keys = ["a", "knots", "min_clearance_mm", 3, 2.5, True, None, "ü"]
    picks = rng.integers(0, len(keys), size=int(rng.integers(0, 5)))
    return {keys[int(i)]: _random_value(rng, depth + 1) for i in picks}


@pytest.mark.parametrize("seed", range(40))
def test_same_text_as_json_dumps(seed):
    rng = np.random.default_rng(seed)
    value = {"plan": [_random_value(rng) for _ in range(6)], "Q": rng.normal(size=(5, 9)).tolist(),
             "t": [0.0, 0.1, float("inf")], "counts": [[1, 2], [3, 4]], "mixed": [1, 2.0, None]}
    assert dumps_indented(value) == _reference(value)
    assert plan_bytes(value) == (_reference(value) + "\n").encode()


@pytest.mark.parametrize("bad", [{"a": np.arange(3)}, [np.int64(1)], {(1, 2): 0}, {float("nan"): 1}, {"s": {1, 2}}])
def test_same_refusals(bad):
    with pytest.raises((TypeError, ValueError)) as ours:
        dumps_indented(bad)
    with pytest.raises((TypeError, ValueError)) as theirs:
        _reference(bad)
    assert ours.type is theirs.type
