#!/usr/bin/env python3
"""A Foxglove WebSocket client written from the protocol's documentation, with the `websockets`
package: it subscribes to every channel the server advertises and decodes what comes with
`mcap-ros2-support`, from the schema each advertisement carries. It prints JSON: per topic, the
messages received and decoded and what the first one held.

    python3 scripts/foxglove_client.py ws://127.0.0.1:8765 [--seconds 60]
                                       [--want /vantage/scan,/vantage/command] [--stall S]
                                       [--only /tf,/vantage/scan/info]

It ends once every wanted topic has decoded a message (or after --seconds, or when the server
closes). It decodes the first message of each topic and receives the rest (--decode all: every
one; Python takes a core for a while on each 300k-point cloud; --decode none: receives and
counts only, as `vantage bench` runs it, so that Python's decoding is not what is measured). With --stall S it
subscribes and then reads nothing for S seconds, as a slow or frozen client would, before it
reads on: the server must neither block the pipeline nor fall over. With --only it subscribes
to those topics alone (a viewer showing the robot's frames, not its clouds).
"""

import argparse
import asyncio
import json
import struct
import sys
import time

import websockets
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 0x01


def describe(topic, msg):
    """What a person checks in a decoded message."""
    kind = type(msg).__name__
    out = {"type": kind}
    if hasattr(msg, "point_step") and hasattr(msg, "fields"):
        out.update(
            width=msg.width,
            height=msg.height,
            point_step=msg.point_step,
            data_bytes=len(msg.data),
            fields=[f.name for f in msg.fields],
            frame_id=msg.header.frame_id,
        )
    elif hasattr(msg, "transforms"):
        out["children"] = [t.child_frame_id for t in msg.transforms]
    elif hasattr(msg, "markers"):
        out["markers"] = len(msg.markers)
    elif hasattr(msg, "hypotheses"):
        out["hypotheses"] = len(msg.hypotheses)
    elif hasattr(msg, "kind") and hasattr(msg, "why"):
        out.update(kind=msg.kind, why=msg.why)
    elif hasattr(msg, "registrations"):
        out["registrations"] = len(msg.registrations)
    return out


async def run(url, seconds, want, stall, decode, only=()):
    deadline = time.monotonic() + seconds
    # The server may still be starting.
    while True:
        try:
            ws = await websockets.connect(url, subprotocols=[SUBPROTOCOL], max_size=None)
            break
        except OSError:
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.2)
    factory = DecoderFactory()
    subscriptions = {}  # subscription id -> (topic, decoder)
    topics = {}
    errors = []
    next_id = 1
    async with ws:
        stalled = False
        while time.monotonic() < deadline:
            if want and all(topics.get(t, {}).get("decoded", 0) > 0 for t in want):
                break
            try:
                raw = await asyncio.wait_for(ws.recv(), timeout=deadline - time.monotonic())
            except (asyncio.TimeoutError, websockets.ConnectionClosed):
                break
            if isinstance(raw, str):
                msg = json.loads(raw)
                if msg.get("op") != "advertise":
                    continue
                subs = []
                for ch in msg["channels"]:
                    if only and ch["topic"] not in only:
                        continue
                    schema = Schema(
                        id=ch["id"],
                        name=ch["schemaName"],
                        encoding=ch["schemaEncoding"],
                        data=ch["schema"].encode(),
                    )
                    decoder = factory.decoder_for(ch["encoding"], schema)
                    subscriptions[next_id] = (ch["topic"], decoder)
                    topics.setdefault(ch["topic"], {
                        "schema": ch["schemaName"], "encoding": ch["encoding"],
                        "received": 0, "decoded": 0,
                    })
                    subs.append({"id": next_id, "channelId": ch["id"]})
                    next_id += 1
                await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                if stall and not stalled:
                    stalled = True
                    await asyncio.sleep(stall)
                continue
            if raw[0] != MESSAGE_DATA:
                continue
            sub, _stamp = struct.unpack_from("<IQ", raw, 1)
            topic, decoder = subscriptions[sub]
            t = topics[topic]
            t["received"] += 1
            t["bytes"] = t.get("bytes", 0) + len(raw) - 13
            # Decoding a 300k-point cloud in Python takes a core for a while: the first of each
            # topic proves the schema and encoding; the rest are received and counted, as a
            # viewer in native code would take them (--decode-all decodes every one).
            if decode == "none" or (t["decoded"] > 0 and decode == "first"):
                continue
            try:
                decoded = decoder(raw[13:])
            except Exception as e:  # noqa: BLE001 - every failure is reported, none hidden
                errors.append(f"{topic}: {e}")
                continue
            t["decoded"] += 1
            t.setdefault("first", describe(topic, decoded))
    return {"topics": topics, "errors": errors}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("url")
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--want", default="")
    ap.add_argument("--stall", type=float, default=0.0)
    ap.add_argument("--only", default="", help="subscribe to these topics alone (comma-separated)")
    ap.add_argument("--decode", choices=["first", "all", "none"], default="first",
                    help="which messages of each topic to decode (default: the first)")
    args = ap.parse_args()
    want = [t for t in args.want.split(",") if t]
    only = [t for t in args.only.split(",") if t]
    result = asyncio.run(run(args.url, args.seconds, want, args.stall, args.decode, only))
    json.dump(result, sys.stdout, indent=1)
    print()
    missing = [t for t in want if result["topics"].get(t, {}).get("decoded", 0) == 0]
    if missing or result["errors"]:
        print(f"not decoded: {missing}; errors: {result['errors'][:5]}", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
