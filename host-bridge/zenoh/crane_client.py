#!/usr/bin/env python3
"""A centre's cabs from a script over Zenoh (Python eclipse-zenoh): what a user's script
does, and what the tests run.

    crane_client.py watch ENDPOINT SECONDS [--config FILE]
        subscribes to crane/*/state; prints per cab: samples, first and last t, frozen.
    crane_client.py cmd ENDPOINT CAB JSON [--config FILE]
        queries crane/CAB/cmd with the command; prints the replies.

Prints one JSON object on stdout; {"connected": false, "error": ...} when the session
cannot be opened (a router that refuses it, say).
"""
import json
import sys
import threading
import time

import zenoh


def session(endpoint, config):
    conf = zenoh.Config.from_file(config) if config else zenoh.Config()
    if not config:
        conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(conf)


def watch(s, seconds):
    seen = {}
    lock = threading.Lock()

    def on(sample):
        v = json.loads(sample.payload.to_string())
        with lock:
            c = seen.setdefault(v["cab"], {"samples": 0, "first_t": v["t"], "key": str(sample.key_expr)})
            c["samples"] += 1
            c["last_t"] = v["t"]
            c["frozen"] = v.get("frozen")

    sub = s.declare_subscriber("crane/*/state", on)
    t0 = time.monotonic()
    time.sleep(seconds)
    wall = time.monotonic() - t0
    sub.undeclare()
    with lock:
        for c in seen.values():
            c["rate_hz"] = c["samples"] / wall
        return {"connected": True, "cabs": seen, "wall_s": wall}


def cmd(s, cab, body):
    replies = []
    for r in s.get("crane/%s/cmd" % cab, payload=body, timeout=5.0):
        if r.ok is not None:
            replies.append(json.loads(r.ok.payload.to_string()))
        else:
            replies.append({"reply_error": r.err.payload.to_string()})
    return {"connected": True, "replies": replies}


def main(argv):
    config = None
    if "--config" in argv:
        i = argv.index("--config")
        config = argv[i + 1]
        del argv[i:i + 2]
    what, endpoint = argv[1], argv[2]
    try:
        s = session(endpoint, config)
    except Exception as e:  # the router refused us: that is the answer
        print(json.dumps({"connected": False, "error": str(e)}))
        return 0
    try:
        if what == "watch":
            out = watch(s, float(argv[3]))
        elif what == "cmd":
            out = cmd(s, argv[3], argv[4])
        else:
            raise SystemExit("unknown command %r" % what)
    finally:
        s.close()
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
