"""Table 6.1's rows: each true fruit against its own reconstructed fruit, never another's."""

import math

from scenarios.runners.field_mock_eval import table_6_1


def _fruit(index, centre, volume_m3=1.7e-3):
    fit = {"ok": True, "volume_m3": volume_m3, "centre_m": centre,
           "semi_axes_m": [0.09, 0.05, 0.05]}
    return {"index": index, "keyframes": [1, 2], "model": {"msac": fit}}


def _result(*centres):
    return {"fruit_centres_m": [list(c) for c in centres],
            "fruits": [_fruit(i, list(c)) for i, c in enumerate(centres)]}


def _truth(centre):
    return {"centre_m": centre, "semi_axes_m": [0.089, 0.051, 0.051],
            "volume_m3": 4 / 3 * math.pi * 0.089 * 0.051 * 0.051}


def test_a_truth_without_a_fit_in_its_extent_gets_none_not_the_nearest():
    table = table_6_1(_result((2.0, 0.0, 0.5), (0.02, 0.0, 0.5)),
                      [_truth([0.0, 0.0, 0.5]), _truth([1.0, 0.0, 0.5])])
    a, b = table["A"], table["B"]
    assert a["matched_fruit"] == 1 and a["model.msac"]["ok"]
    assert abs(a["centre_distance_m"] - 0.02) < 1e-12
    assert b["matched_fruit"] is None and not b["model.msac"]["ok"]
    assert b["model.msac"]["reason"] == ("no fitted fruit within this fruit's extent (nearest "
                                         "0.98 m)")
    assert abs(b["centre_distance_m"] - 0.98) < 1e-12


def test_one_fit_serves_one_truth():
    table = table_6_1(_result((0.02, 0.0, 0.5)), [_truth([0.0, 0.0, 0.5]),
                                                  _truth([0.03, 0.0, 0.5])])
    matched = [table[n]["matched_fruit"] for n in "AB"]
    assert matched == [None, 0]  # B is the nearer (1 cm against 2 cm)
    none = table_6_1({"fruits": []}, [_truth([0.0, 0.0, 0.5])])["A"]
    assert none["model.msac"] == {"ok": False, "reason": "no fruit fitted"}
