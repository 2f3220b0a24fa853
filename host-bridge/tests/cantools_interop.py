#!/usr/bin/env python3
"""Checks a Rust-written candump -L log against cantools and python-can.

usage: cantools_interop.py DBC LOG EXPECTED_JSONL

EXPECTED_JSONL has one object per log line (written by tests/interop.rs):
  {"id": 256, "data": "00..", "time": 1.5, "name": "TrolleyState", "e2e": false,
   "signals": {"TrolleyX": {"rust": .., "input": .., "factor": .., "min": .., "max": .., "clamped": false}}}
Enum signals carry the value-table name as "rust"/"input".
"""
import json
import re
import subprocess
import sys

import can


def crc8_j1850(data):
    crc = 0xFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


def parse_value(text):
    v = text.strip().split(" ")[0]
    try:
        return float(v)
    except ValueError:
        return v  # choice name


def main():
    dbc, log, expected_path = sys.argv[1:4]
    expected = [json.loads(l) for l in open(expected_path) if l.strip()]
    failures = []

    # 1. cantools' own command line decoder.
    with open(log) as f:
        out = subprocess.run(
            [sys.executable, "-m", "cantools", "decode", "--single-line", dbc],
            stdin=f, capture_output=True, text=True, check=True,
        ).stdout.splitlines()
    if len(out) != len(expected):
        failures.append(f"cantools printed {len(out)} lines for {len(expected)} frames")
    checked = 0
    for i, (line, exp) in enumerate(zip(out, expected), start=1):
        m = re.match(r"^\(\S+\) \S+ \S+ :: (\w+)\((.*)\)$", line)
        if not m:
            failures.append(f"line {i}: cantools could not decode: {line}")
            continue
        name, body = m.groups()
        if name != exp["name"]:
            failures.append(f"line {i}: cantools says {name}, Rust says {exp['name']}")
            continue
        got = {}
        for part in body.split(", "):
            k, v = part.split(": ", 1)
            got[k] = parse_value(v)
        if set(got) != set(exp["signals"]):
            failures.append(f"line {i}: signal sets differ: {sorted(got)} vs {sorted(exp['signals'])}")
            continue
        for sig, e in exp["signals"].items():
            c = got[sig]
            checked += 1
            if isinstance(e["rust"], str) or isinstance(c, str):
                if c != e["rust"] or c != e["input"]:
                    failures.append(f"line {i} {sig}: cantools {c!r}, Rust {e['rust']!r}, input {e['input']!r}")
                continue
            # Same raw value on both sides: only float formatting / f32 rounding may differ.
            if abs(c - e["rust"]) > 1e-6 * max(1.0, abs(c)):
                failures.append(f"line {i} {sig}: cantools {c}, Rust decoded {e['rust']}")
            if e["clamped"]:
                if not (e["min"] - 1e-9 <= c <= e["max"] + 1e-9):
                    failures.append(f"line {i} {sig}: clamped value {c} outside [{e['min']}, {e['max']}]")
            elif abs(c - e["input"]) > e["factor"] / 2 + 1e-6 * max(1.0, abs(e["input"])):
                failures.append(f"line {i} {sig}: cantools {c} vs input {e['input']} (resolution {e['factor']})")
        if exp["e2e"]:
            data = bytes.fromhex(exp["data"])
            want = crc8_j1850(exp["id"].to_bytes(2, "little") + data[1:])
            crc = next(v for k, v in got.items() if k.endswith("Crc"))
            if int(crc) != want:
                failures.append(f"line {i}: CRC {int(crc):#04x}, independent Python CRC-8 J1850 gives {want:#04x}")

    # 2. python-can's log reader.
    msgs = list(can.CanutilsLogReader(log))
    if len(msgs) != len(expected):
        failures.append(f"python-can read {len(msgs)} frames for {len(expected)}")
    for i, (msg, exp) in enumerate(zip(msgs, expected), start=1):
        if (msg.arbitration_id, msg.is_extended_id, bytes(msg.data).hex().upper()) != (exp["id"], False, exp["data"]):
            failures.append(f"line {i}: python-can read {msg}")
        if abs(msg.timestamp - exp["time"]) > 1e-6:
            failures.append(f"line {i}: python-can timestamp {msg.timestamp} vs {exp['time']}")

    for f in failures[:40]:
        print("FAIL", f)
    print(f"interop: {len(expected)} frames, {checked} signal values compared with cantools, "
          f"{len(msgs)} frames read by python-can, {len(failures)} failures")
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
