"""Regenerate ``summaries_seed0.json``: the summary of every built-in scenario at seed 0.

    .venv/bin/python tests/data/make_summaries.py

``tests/test_golden.py`` compares today's summaries with this file. Regenerate it only for a
deliberate change of what a run computes, and say in the commit which keys changed and why.
"""

import json
import sys
from pathlib import Path

import neuroedge as ne


def main() -> None:
    out = {}
    for name in ne.builtin_names():
        out[name] = ne.run(name).summary
        print(name, flush=True)
    path = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).with_name(
        "summaries_seed0.json")
    path.write_text(json.dumps(out, indent=1, sort_keys=True, default=float) + "\n")


if __name__ == "__main__":
    main()
