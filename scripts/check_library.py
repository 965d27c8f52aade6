"""Run the plausibility check on every packaged tissue entry and store its status.

Each entry is simulated under its own source protocols at dt = 1 ms; the
result (usable or not, with the reason) is written into the entry's JSON file.
``tests/test_library.py`` fails when a stored status differs from the check.
"""

import argparse
import json
from pathlib import Path

from tissuesim import library

DATA = Path(__file__).resolve().parents[1] / "tissuesim" / "data" / "tissues"


def main() -> None:
    argparse.ArgumentParser(description=__doc__).parse_args()
    for path in sorted(DATA.glob("*.json")):
        doc = json.loads(path.read_text())
        lib = library.entries()
        statuses = library.check([lib[raw["name"]] for raw in doc["entries"]])
        for raw in doc["entries"]:
            st = statuses[raw["name"]]
            raw["status"] = {"usable": st.usable, "reason": st.reason}
            print(f"{raw['name']:34s} {'ok ' if st.usable else 'BAD'} {st.reason}")
        path.write_text(json.dumps(doc, indent=2) + "\n")


if __name__ == "__main__":
    main()
