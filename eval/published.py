"""The seed's published results, as data (DESIGN §8).

Each study maps to ``{"section", "line", "setup", "claims"}``. ``line`` is the
seed line (1-based, in ``shared/seeds/000_f966f3196548d182.txt``) where the
section starts; ``setup`` and ``claims`` are lists of entries
``{"claim": text, "line": L}`` with ``text`` copied verbatim from seed line
``L``. A sentence that the text extraction split around a figure carries
``"continues": L2``: its text is the end of line ``L`` joined by one space to
the start of line ``L2``.

A numeric claim adds

- ``policy``: our policy name for the seed's method ("Proposed" is ``del``
  in Ch. 4 and ``heuristic`` in Ch. 2; "connected"/"flock" is ``flock``);
- ``stat``: ``mean``, ``median``, ``std`` (of mission time, s), ``mean_diff``
  (mean of ``policy`` minus mean of ``minus``, s) or ``median_ratio``
  (median of ``policy`` over median of ``over``; ``value`` is then a
  ``(low, high)`` range, not seconds);
- ``metric``: ``mission_time`` unless stated (``coverage_time``);
- ``faults`` / ``n_robots``: the cell it describes; absent means the seed
  pooled over it ("across all robot team sizes");
- ``value``: seconds (or the ratio range).

The seed states no numbers for Ch. 2.5 or Ch. 3.8 except the 14-18 % range.
"""

from __future__ import annotations

from typing import Any

SEED = "000_f966f3196548d182.txt"

_TABLE_4_1 = "Table 4.1: Average mission times by simulated failure scenarios."


def _table_4_1() -> list[dict[str, Any]]:
    """Table 4.1 (L1260-1266): *average* (mean) mission time by fault count, pooled sizes."""
    rows = [
        (1264, "ideal", "Ideal\t27.968s\t30.432s\t32.884s", (27.968, 30.432, 32.884)),
        (1265, "del", "Proposed\t40.158s\t48.63s\t53.097s", (40.158, 48.63, 53.097)),
        (1266, "flock", "Flock\t113.4s\t156.79s\t179.31s", (113.4, 156.79, 179.31)),
    ]
    return [{"claim": text, "line": line, "policy": policy, "faults": faults,
             "stat": "mean", "value": value}
            for line, policy, text, values in rows
            for faults, value in enumerate(values)]


PUBLISHED: dict[str, dict[str, Any]] = {
    "explore": {
        "section": "Ch. 2.5",
        "line": 597,
        "setup": [
            {"claim": "Simulations were performed on 20 randomly generated cluttered environments "
                      "with convex and non-convex obstacles to demonstrate the robustness of the "
                      "approach.", "line": 599},
            {"claim": "Figure 2.8: Method comparison. (a) shows exploration completion time and "
                      "(b) shows task completion time across methods with 3, 5, and 8 robots.",
             "line": 613},
        ],
        "claims": [
            {"claim": "Our proposed approach outperforms the others in both median exploration "
                      "time and median task completion time.", "line": 610},
            {"claim": "In addition, the spread of the results is greatly decreased for task "
                      "completion when compared to the other methods.", "line": 610,
             "continues": 615},
            {"claim": "The rendezvous method performs worse on task completion since agents "
                      "complete tasks alone until the other agents have completed their "
                      "respective partitions.", "line": 615},
            {"claim": "Exploration in the rendezvous method showcases improvement over the "
                      "connected swarm method, but performs approximately 14% to 18% slower "
                      "coverage than our proposed method.", "line": 615,
             "policy": "rendezvous", "over": "heuristic", "stat": "median_ratio",
             "metric": "coverage_time", "value": (1.14, 1.18)},
        ],
    },
    "coverage": {
        "section": "Ch. 3.8",
        "line": 837,
        "setup": [
            {"claim": "Simulations were performed on 15 random $50\\text{m} \\times 50\\text{m}$ "
                      "environments with 5-15 initially unknown obstacles and a maximum of seven "
                      "tasks.", "line": 839},
            {"claim": "We compare the results between: 1) no failures, 2) one failure by one "
                      "robot, and 3) one failure by each robot at random times.", "line": 839},
        ],
        "claims": [
            {"claim": "As shown in Fig. 3.7, the proposed method outperforms the fully connected "
                      "method in all scenarios.", "line": 845},
            {"claim": "Additionally, the median coverage time for the proposed method is similar "
                      "to the ideal method, even with the communication limitation.", "line": 845},
        ],
    },
    "single_task": {
        "section": "Ch. 4.6.1",
        "line": 1185,
        "setup": [
            {"claim": "This scenario was implemented using two, three, five, and eight robot "
                      "teams in 15 varying environments.", "line": 1191},
        ],
        "claims": [
            {"claim": "The proposed method decreases the variance in the mission time with a two "
                      "robot team, but is outperformed by the flock method since the robots "
                      "remain together and can become lucky, finding the task and completing the "
                      "mission.", "line": 1196},
            {"claim": "However, as the robot teams become larger, the flock method is outclassed "
                      "by more efficient coverage of the environment, represented by the ideal "
                      "and proposed case.", "line": 1196},
            {"claim": "We also notice that the variance in mission times of the proposed and "
                      "ideal methods are similar with a standard deviation of 11s and 14s, "
                      "respectively across all robot team sizes.", "line": 1196,
             "policy": "del", "stat": "std", "value": 11.0},
            {"claim": "We also notice that the variance in mission times of the proposed and "
                      "ideal methods are similar with a standard deviation of 11s and 14s, "
                      "respectively across all robot team sizes.", "line": 1196,
             "policy": "ideal", "stat": "std", "value": 14.0},
            {"claim": "In comparison, the standard deviation of the flock method is 48s.",
             "line": 1196, "policy": "flock", "stat": "std", "value": 48.0},
            {"claim": "Additionally, though initially outperformed with a team size of two "
                      "robots, the proposed method on average outperforms the flock method by "
                      "13s.", "line": 1196, "continues": 1201,
             "policy": "flock", "minus": "del", "stat": "mean_diff", "value": 13.0},
            {"claim": "The ideal method also is 11s faster on average than the proposed method.",
             "line": 1201, "policy": "del", "minus": "ideal", "stat": "mean_diff",
             "value": 11.0},
        ],
    },
    "multi_task": {
        "section": "Ch. 4.6.2",
        "line": 1218,
        "setup": [
            {"claim": "Case Study II was also implemented using two, three, five, and eight "
                      "robot teams in 15 varying environments.", "line": 1227},
        ],
        "claims": [
            {"claim": "On average, the proposed method performed only 16s slower than the ideal "
                      "method, even considering the communication limitation.", "line": 1229,
             "policy": "del", "minus": "ideal", "stat": "mean_diff", "value": 16.0},
            {"claim": "Additionally, the proposed method was 35s faster than the flock method.",
             "line": 1229, "policy": "flock", "minus": "del", "stat": "mean_diff",
             "value": 35.0},
            {"claim": "Though the variance for the proposed method was higher than the flock and "
                      "ideal methods, its worst case mission time is approximately as good as "
                      "the median performance of the flock method.", "line": 1229,
             "continues": 1234},
            {"claim": "The proposed framework is shown to decrease mission time drastically when "
                      "compared to the always connected flock and perform similarly to the ideal "
                      "method as team size increased.", "line": 1232},
        ],
    },
    "hetero": {
        "section": "Ch. 4.6.3",
        "line": 1240,
        "setup": [
            {"claim": "Within our simulations, each scenario was run with zero, one, and two "
                      "failures that can happen to any robot at any time, causing the affected "
                      "robot to track its second or third empathy particle.", "line": 1249},
        ],
        "claims": [
            {"claim": "As shown in Fig. 4.15 and in Table 4.1, the proposed method outperforms "
                      "the flock method in all scenarios.", "line": 1258},
            {"claim": "Additionally, the average coverage time for the proposed method is "
                      "similar to the ideal method, even with the communication limitation for "
                      "the simulated failure scenarios.", "line": 1258, "continues": 1271},
            {"claim": _TABLE_4_1, "line": 1260},
            *_table_4_1(),
        ],
    },
    "mtsp": {
        "section": "Ch. 5.4",
        "line": 1508,
        "setup": [
            {"claim": "The square environment used for the simulations has dimensions of "
                      "30×30 , 30×30 , 90×90 , and 150×150 [m], and for each scenario, a total "
                      "of 10, 10, 30, and 50 tasks were generated.", "line": 1510},
            {"claim": "In our proposed approach, each robot propagates three particles.",
             "line": 1512},
            {"claim": "The maximum communication range is 5 [m] from the center of the robot.",
             "line": 1512},
            {"claim": "We let δ equal 30% to increase the number of interactions between robots "
                      "from (5.8) such that the makespan of our solution can be up to 30% longer "
                      "than the baseline heuristic solution.", "line": 1517},
        ],
        "claims": [
            {"claim": "As shown in Fig. 5.7, our approach outperforms the baseline heuristic by "
                      "a significant margin in all scenarios, and we note that the margin "
                      "increases as the number of failures increases between Fig. 5.7(a) and "
                      "Fig. 5.7(b).", "line": 1517},
            {"claim": "Note – We emphasize that the margin of improvement is smaller as the "
                      "teams become larger because information sharing becomes more inefficient "
                      "as interactions between all robots become sparse.", "line": 1519},
        ],
    },
}


def claim_source(claim: dict[str, Any], seed_lines: list[str]) -> str:
    """The seed text a claim quotes: line ``L`` (and ``continues``), whitespace-joined."""
    text = seed_lines[claim["line"] - 1].strip()
    if "continues" in claim:
        text += " " + seed_lines[claim["continues"] - 1].strip()
    return text
