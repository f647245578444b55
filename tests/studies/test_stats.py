"""A study's statistics against values known by hand."""

from __future__ import annotations

import math

from finegrain.studies.stats import median_interval, sign_test, summarize, wilson


def test_wilson_and_the_sign_test_give_the_textbook_values():
    low, high = wilson(8, 10)
    assert (round(low, 3), round(high, 3)) == (0.490, 0.943)
    assert all(math.isnan(x) for x in wilson(0, 0))
    assert sign_test(4, 0) == 0.125 and sign_test(0, 0) == 1.0 and math.isclose(sign_test(9, 1), 0.021484375)
    lo, hi = median_interval([10.0, 11.0, 12.0, 13.0, 50.0])
    assert 10.0 <= lo <= 12.0 <= hi <= 50.0 and median_interval([1.0, 2.0, 3.0]) == median_interval([1.0, 2.0, 3.0])


def row(n, network, seed, reached, end, collisions=0, time_s=30.0, arbitration="fusion", stuck_reason=None):
    return {"row": n, "network": network, "version": network * 3, "arbitration": arbitration, "scenario": "random",
            "difficulty": "hard", "faults": "", "seed": seed, "reached_goal": reached, "end": end, "error": "",
            "collisions": collisions, "time_s": time_s, "path_length_m": 80.0, "stuck_reason": stuck_reason}


def test_cells_and_the_paired_comparison():
    rows = [row(i, "a", i, True, "goal", time_s=20.0 + i) for i in range(6)]
    rows += [row(6 + i, "b", i, i < 2, "goal" if i < 2 else "stuck", stuck_reason="standstill") for i in range(6)]
    rows[3]["collisions"] = 2
    s = summarize(rows)
    a, b = s["cells"]
    assert (a["episodes"], a["reached"], a["collision_episodes"], a["median_time_s"]) == (6, 6, 1, 22.5)
    assert b["ends"] == {"goal": 2, "stuck: standstill": 4} and b["success_rate"] == 2 / 6
    [p] = s["paired"]
    assert (p["differs_in"], p["a_won"], p["b_won"], p["a_won_seeds"]) == ("network", 4, 0, [2, 3, 4, 5])
    assert p["p_value"] == 0.125 and p["changed_seeds"] == [2, 3, 4, 5] and p["changed_rows"][0] == [2, 8]


def test_the_study_plot_is_a_png_of_every_cell(tmp_path):
    import matplotlib.image

    from finegrain.studies.plot import plot

    rows = [row(i, "a", i, True, "goal") for i in range(3)] + [row(3 + i, "b", i, False, "stuck") for i in range(3)]
    plot(summarize(rows), tmp_path / "s.png", "two networks")
    height, width, _ = matplotlib.image.imread(tmp_path / "s.png").shape
    assert width >= 400 and height >= 300
