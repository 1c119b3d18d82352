#!/usr/bin/python3
"""Every code block of a doc marked <!-- snippet: PATH [MARKER] --> must be the region of PATH
between its two MARKER comment lines, so the docs show code the tests compile and run.
   check-doc-snippets.py SOURCE_DIR DOC..."""
import re, sys

root = sys.argv[1]
bad = 0
count = 0
for doc in sys.argv[2:]:
    text = open(f"{root}/{doc}").read()
    for m in re.finditer(r"<!-- snippet: (\S+) \[([\w-]+)\] -->\n```\w*\n(.*?)```", text, re.S):
        path, marker, block = m.groups()
        src = open(f"{root}/{path}").read()
        parts = re.split(rf"^(?://|#) \[{re.escape(marker)}\]\n", src, flags=re.M)
        count += 1
        if len(parts) != 3:
            print(f"{doc}: {path} has no pair of [{marker}] marker lines")
            bad += 1
        elif parts[1] != block:
            print(f"{doc}: the [{marker}] block differs from {path}; copy the region again")
            bad += 1
if count == 0:
    print("no snippets found")
    bad += 1
print(f"{count} snippets checked, {bad} stale")
sys.exit(1 if bad else 0)
