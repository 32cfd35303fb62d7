#!/usr/bin/env python3
"""From `vantage run` started to the graph ready (the first scan on the wire) and to the first
command, for any build of vantage: the same figures as `vantage bench`'s startup rows, so that
an older build (one without the cache of derived data) can be measured beside a newer one.

    python3 scripts/startup.py target/release/vantage [--runs 3] [--cache DIR|off]

Needs the `mcap` package (pip install mcap). Times are CLOCK_MONOTONIC, as the processes stamp
their messages.
"""

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

from mcap.reader import make_reader


def first_times(log, start_ns):
    first = {}
    with open(log, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages():
            if channel.topic in ("/vantage/scan", "/vantage/command"):
                t = first.get(channel.topic)
                if t is None or message.publish_time < t:
                    first[channel.topic] = message.publish_time
    return tuple(
        (first[t] - start_ns) / 1e6 if t in first else float("nan")
        for t in ("/vantage/scan", "/vantage/command")
    )


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("vantage")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--cache", help="VANTAGE_CACHE for the runs (default: as set)")
    args = ap.parse_args()
    env = dict(os.environ)
    if args.cache:
        env["VANTAGE_CACHE"] = args.cache
    ready, command = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.runs):
            log = os.path.join(tmp, f"run{k}.mcap")
            start = time.monotonic_ns()
            done = subprocess.run(
                [args.vantage, "run", "--scene", "scene1", "--prefix",
                 f"vantage-startup-py-{os.getpid()}-{k}", "--record", log],
                env=env, stdin=subprocess.DEVNULL, capture_output=True, text=True)
            if done.returncode != 0:
                sys.exit(f"{args.vantage} run failed:\n{done.stderr}")
            r, c = first_times(log, start)
            ready.append(r)
            command.append(c)
            print(f"run {k + 1}: graph ready {r:.0f} ms, first command {c:.0f} ms")
    print(f"median of {args.runs}: graph ready {statistics.median(ready):.0f} ms, "
          f"first command {statistics.median(command):.0f} ms")


if __name__ == "__main__":
    main()
