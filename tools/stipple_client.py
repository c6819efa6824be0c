#!/usr/bin/python3
"""Minimal stippled subscriber: pyzmq + numpy only.

Prints each cloud's rig, seq, count and bounding box. The record layout comes from
the header itself (common/wire/WIRE_FORMAT.md), so this keeps working when fields
are added.

    /usr/bin/python3 tools/stipple_client.py tcp://127.0.0.1:5556 [--count K]
"""
import argparse
import json
import sys

import numpy
import zmq


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("endpoints", nargs="+", help="ZeroMQ endpoints of stippled publishers")
    ap.add_argument("--count", type=int, default=0, help="exit after this many clouds (0: forever)")
    ap.add_argument("--timeout", type=float, default=0, help="exit 1 if nothing arrives for this many seconds")
    args = ap.parse_args()

    sub = zmq.Context.instance().socket(zmq.SUB)
    sub.setsockopt(zmq.LINGER, 0)
    sub.setsockopt(zmq.SUBSCRIBE, b"stipple/samples/")
    if args.timeout > 0:
        sub.setsockopt(zmq.RCVTIMEO, int(args.timeout * 1000))
    for ep in args.endpoints:
        sub.connect(ep)

    received = 0
    while args.count == 0 or received < args.count:
        try:
            topic, head, body = sub.recv_multipart()
        except zmq.Again:
            print(f"no cloud for {args.timeout} s; {received} received, exiting", file=sys.stderr)
            return 1
        meta = json.loads(head)
        cloud = numpy.frombuffer(body, dtype=numpy.dtype([tuple(f) for f in meta["fields"]]))
        if len(cloud):
            lo = [float(cloud[k].min()) for k in ("x", "y", "z")]
            hi = [float(cloud[k].max()) for k in ("x", "y", "z")]
            box = "x {:.3f}..{:.3f} y {:.3f}..{:.3f} z {:.3f}..{:.3f} m".format(lo[0], hi[0], lo[1], hi[1], lo[2], hi[2])
        else:
            box = "empty"
        print(f"{meta['rig']} seq {meta['seq']} capture {meta['capture_id']}: count {len(cloud)}"
              f" (budget {meta['budget']}), {box}", flush=True)
        received += 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
