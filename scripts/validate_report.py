#!/usr/bin/env python3
"""Validates hyplan plan reports against docs/report.schema.json (JSON Schema 2020-12).

    python3 scripts/validate_report.py DIR/report.json [MORE.json ...]

Exit code 0 when every report is valid; 1 with the first violation of each invalid one on stderr;
2 when a file cannot be read or the jsonschema module is missing (Debian: python3-jsonschema).
"""
import json
import pathlib
import sys

try:
    import jsonschema
except ImportError:
    print("validate_report: the jsonschema module is missing (apt install python3-jsonschema)", file=sys.stderr)
    sys.exit(2)

SCHEMA = pathlib.Path(__file__).resolve().parent.parent / "docs" / "report.schema.json"


def main(paths):
    if not paths:
        print(__doc__, file=sys.stderr)
        return 2
    schema = json.loads(SCHEMA.read_text())
    validator = jsonschema.Draft202012Validator(schema)
    bad = 0
    for p in paths:
        try:
            report = json.loads(pathlib.Path(p).read_text())
        except (OSError, ValueError) as e:
            print(f"{p}: cannot read a JSON report: {e}", file=sys.stderr)
            return 2
        errors = sorted(validator.iter_errors(report), key=lambda e: list(e.absolute_path))
        if errors:
            e = errors[0]
            where = "/".join(str(x) for x in e.absolute_path) or "(root)"
            print(f"{p}: {len(errors)} violation(s) of the report schema; first at {where}: {e.message}",
                  file=sys.stderr)
            bad += 1
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
