"""Run the plausibility check on every packaged tissue entry and compare with the stored status.

Each entry is simulated under its own source protocols at dt = 1 ms. The
stored statuses are golden values: without ``--update`` this script only
prints the difference and exits 1 if there is one; with ``--update`` it
prints the difference and writes the new statuses into the entries' JSON
files, a deliberate step to review in the diff of the commit.
``tests/test_library.py`` fails when a stored status differs from the check.
"""

import argparse
import difflib
import json
import sys
from pathlib import Path

from tissuesim import library

DATA = Path(__file__).resolve().parents[1] / "tissuesim" / "data" / "tissues"


def updated(path: Path) -> tuple[str, str]:
    """The file's text as stored and with every entry's status from a fresh check."""
    old = path.read_text()
    doc = json.loads(old)
    lib = library.entries()
    statuses = library.check([lib[raw["name"]] for raw in doc["entries"]])
    for raw in doc["entries"]:
        st = statuses[raw["name"]]
        raw["status"] = {"usable": st.usable, "reason": st.reason}
        print(f"{raw['name']:34s} {'ok ' if st.usable else 'BAD'} {st.reason}")
    return old, json.dumps(doc, indent=2) + "\n"


def main(argv: list[str] | None = None, data: Path = DATA) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument(
        "--update", action="store_true", help="write the fresh statuses (after review)"
    )
    args = parser.parse_args(argv)
    changed = 0
    for path in sorted(data.glob("*.json")):
        old, new = updated(path)
        if old == new:
            continue
        changed += 1
        sys.stdout.writelines(
            difflib.unified_diff(
                old.splitlines(keepends=True),
                new.splitlines(keepends=True),
                f"{path.name} (stored)",
                f"{path.name} (checked)",
            )
        )
        if args.update:
            path.write_text(new)
    if not changed:
        print("the stored statuses equal the check")
        return 0
    if args.update:
        print(f"updated {changed} file(s)")
        return 0
    print(f"{changed} file(s) differ from the check: not written (review, then --update)")
    return 1


if __name__ == "__main__":
    sys.exit(main())
