"""The paper's published figures as data, to print and plot beside ours.

Olmer, Nordin and Banzhaf, "Evolving real-time behavioral modules for a
robot with GP", section "Performance of the system": six runs per task, the
best and the worst not counted.
"""

from __future__ import annotations

#: Table 2 rows: tournament cycles (start of the 100-cycle window).
TABLE2_CYCLES = (0, 100, 200, 300, 400, 500, 600, 700, 800, 900, 1000)
#: Table 2, "Average Collisions" during 100 tournament cycles.
TABLE2_AVERAGE = (30.25, 17.75, 13.25, 14.25, 12.75, 7.50, 10.25, 8.00, 6.00, 5.75, 6.75)
#: Table 2, "Best rate".
TABLE2_BEST = (22, 9, 4, 6, 5, 6, 7, 2, 3, 3, 3)
#: Table 2, "Worst rate".
TABLE2_WORST = (38, 20, 24, 20, 12, 9, 16, 11, 8, 11, 10)

#: Table 3 rows: tournament cycles.
TABLE3_CYCLES = TABLE2_CYCLES
#: Table 3, "Average score": seconds in the dark per 100 cycles, out of 120.
TABLE3_AVERAGE = (8, 26, 26.5, 33.25, 72.25, 28.75, 28, 44.75, 53.5, 52.25, 68.25)
#: Table 3 caption: "The maximum score is 120 points".
TABLE3_MAX = 120

#: "For every task six experiments were done, the best and the worst have not
#: been counted."
RUNS = 6
COUNTED_RUNS = 4
#: Table 2: "The learned behavior appears to be stable after 1000 cycles."
CYCLES = 1000
#: Results: "When the robot is placed into a different environment, it takes
#: about two additional minutes until it has adapted its behavior".
ADAPT_SECONDS = 120.0

#: The tasks whose tables the paper prints; wall following has none (only
#: "the number of times when the robot exits a narrow space (4 cm)").
TABLES = {
    "avoid": {"title": "Table 2: collisions during 100 tournament cycles",
              "cycles": TABLE2_CYCLES, "average": TABLE2_AVERAGE,
              "best": TABLE2_BEST, "worst": TABLE2_WORST},
    "dark": {"title": "Table 3: seconds in the dark during 100 tournament cycles (max 120)",
             "cycles": TABLE3_CYCLES, "average": TABLE3_AVERAGE, "best": None, "worst": None},
}


def table(task: str) -> dict | None:
    """The paper's table for ``task`` (None where the paper gives none)."""
    return TABLES.get(task)
