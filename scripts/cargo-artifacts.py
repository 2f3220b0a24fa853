"""Reads cargo's --message-format=json on stdin; for each NAME:KIND argument (KIND `bin` or
`test`: a binary, or an integration test) prints `NAME:KIND=PATH` of its executable.

    cargo test --no-run --message-format=json | python3 scripts/cargo-artifacts.py host-bridge:bin socketcan:test
"""
import json
import sys

wanted = set(sys.argv[1:])
for line in sys.stdin:
    try:
        m = json.loads(line)
    except ValueError:
        continue
    if m.get("reason") != "compiler-artifact" or not m.get("executable"):
        continue
    t = m["target"]
    # A bin's own unit-test harness is a bin too, built with the test flag: not the binary.
    kind = "test" if "test" in t["kind"] else "bin" if "bin" in t["kind"] and not m["profile"]["test"] else None
    key = f"{t['name']}:{kind}"
    if key in wanted:
        print(f"{key}={m['executable']}")
