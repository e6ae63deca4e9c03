#!/usr/bin/env python3
"""Compare two campaign JSONs (`ecam campaign --json`) case by case.

    tools/compare-campaigns.py OLD.json NEW.json

For every run (model, protection, scenario, case) it compares the outcome fields (success,
driver collision, what was hit, end time, steps, charge, grid values, replay command) and the
per-run summaries, prints how many runs differ in each, and exits 1 when any outcome differs.
"""

import json
import sys

FIELDS = ["success", "driver_collision", "collided_with", "t_end", "steps", "q_driver", "params", "replay"]


def key(c):
    return (c["model"], c["protection"], c["scenario"], c["case"])


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    a, b = (json.load(open(p)) for p in sys.argv[1:3])
    old, new = ({key(c): c for c in x["cases"]} for x in (a, b))
    print(f"runs: {len(old)} and {len(new)}; the same runs: {set(old) == set(new)}")
    differ = False
    for f in FIELDS:
        d = [k for k in old if k in new and old[k].get(f) != new[k].get(f)]
        differ |= bool(d)
        print(f"{f}: {len(d)} runs differ" + (f", e.g. {d[:5]}" if d else ""))
    same_runs = a["runs"] == b["runs"]
    print(f"summaries per model and protection equal: {same_runs}")
    sys.exit(1 if differ or not same_runs or set(old) != set(new) else 0)


if __name__ == "__main__":
    main()
