#!/usr/bin/env bash
# CTest docs_paper_claims_current: the claim-by-claim table in docs/validation.md is what
# tools/paper-claims computes now from the committed matrix exports it names (the folders are
# read from the table's BEGIN marker, so the test follows the document).
# usage: check-paper-claims-current.sh SOURCE_DIR
set -euo pipefail
cd "$1"
marker=$(grep -m1 -o '<!-- BEGIN paper-claims [^>]*-->' docs/validation.md) || {
  echo "docs/validation.md has no '<!-- BEGIN paper-claims ... -->' block"; exit 1; }
args=${marker#<!-- BEGIN paper-claims }
args=${args% -->}
# shellcheck disable=SC2086  # the marker holds the tool's options, one word each
/usr/bin/python3 tools/paper-claims $args --check docs/validation.md
