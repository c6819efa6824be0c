#!/usr/bin/python3
"""Checks DESIGN.md's include rules: who may include whom.

Every project include is rooted at the repository ("pipeline/match.hpp"), so the
folder an #include reaches into is its first path component.
"""
import pathlib
import re
import sys

FORBIDDEN = {
    "common": {"config", "daemon", "drivers", "pipeline", "tools"},
    "pipeline": {"config", "daemon", "drivers", "tools"},
    "drivers": {"daemon", "pipeline", "tools"},
    "config": {"daemon", "tools"},
    "daemon": {"tools"},
}
INCLUDE = re.compile(r'^\s*#\s*include\s*"([^"]+)"')


def violations(root):
    for folder, banned in FORBIDDEN.items():
        for f in sorted((root / folder).rglob("*")):
            if f.suffix not in (".hpp", ".cpp", ".h", ".in"):
                continue
            for n, line in enumerate(f.read_text().splitlines(), 1):
                m = INCLUDE.match(line)
                if m and m.group(1).split("/")[0] in banned:
                    yield f"{f.relative_to(root)}:{n}: {folder}/ must not include {m.group(1)}"


def main():
    root = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else ".")
    bad = list(violations(root))
    for b in bad:
        print(b)
    print(f"{len(bad)} include-rule violations")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
