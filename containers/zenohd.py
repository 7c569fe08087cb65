"""A Zenoh router in router mode, with zenohd's `-l ENDPOINT` and `--no-multicast-scouting`."""

import argparse
import json
import signal
import threading

import zenoh

p = argparse.ArgumentParser()
p.add_argument("-l", "--listen", action="append", default=[])
p.add_argument("--no-multicast-scouting", action="store_true")
args = p.parse_args()
c = zenoh.Config()
c.insert_json5("mode", '"router"')
c.insert_json5("listen/endpoints", json.dumps(args.listen or ["tcp/0.0.0.0:7447"]))
c.insert_json5("scouting/multicast/enabled", json.dumps(not args.no_multicast_scouting))
stop = threading.Event()
signal.signal(signal.SIGTERM, lambda *_: stop.set())
signal.signal(signal.SIGINT, lambda *_: stop.set())
with zenoh.open(c) as session:
    print(f"router {session.zid()} listening on {args.listen}", flush=True)
    stop.wait()
