#!/usr/bin/env python3
"""A Foxglove WebSocket client of `octo monitor --foxglove`: what a Foxglove app sees.

    live_view.py ws://127.0.0.1:PORT [--messages N] [--timeout-s S]

Connects with the `websockets` package (subprotocol `foxglove.sdk.v1`), receives the server's
serverInfo and its channel advertisements, checks that the flight log's channels are advertised
(/measurement, /controller/virtual_input, /fdd/fault_estimate, /allocator/motor_command, /tf,
/scene), subscribes to the first five and receives binary message frames (opcode 0x01, u32
subscription id, u64 timestamp, payload) until each has sent N messages, decodes every payload
with the protobuf schema its channel advertised (a base64 FileDescriptorSet, loaded with
google.protobuf's descriptor_pool and message_factory), and checks that /measurement's
header.frame increases: the vehicle is flying.

Exit 0 when every check passes, 1 on a failed check (printed on stderr as `MISMATCH: ...`),
2 when the server cannot be reached or speaks another protocol. --timeout-s bounds the whole
session (a server that stops sending fails the run, it does not hang it).
"""

from __future__ import annotations

import argparse
import asyncio
import base64
import json
import struct
import sys

import websockets
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from websockets.asyncio.client import connect

SUBPROTOCOL = "foxglove.sdk.v1"
ADVERTISED = [
    "/measurement",
    "/controller/virtual_input",
    "/fdd/fault_estimate",
    "/allocator/motor_command",
    "/tf",
    "/scene",
]
SUBSCRIBED = ADVERTISED[:5]
MESSAGE_DATA = 0x01


class Mismatch(Exception):
    """A failed check."""


class Unreachable(Exception):
    """No Foxglove server there (exit 2)."""


def message_class(channel: dict):
    """The protobuf class of an advertised channel, built from its schema alone."""
    if channel.get("encoding") != "protobuf" or channel.get("schemaEncoding") != "protobuf":
        raise Mismatch(
            f"{channel['topic']}: encoding {channel.get('encoding')!r}, schema encoding "
            f"{channel.get('schemaEncoding')!r}, not protobuf"
        )
    fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
    pool = descriptor_pool.DescriptorPool()
    pending = {f.name: f for f in fds.file}

    def add(fd):
        for dep in fd.dependency:
            if dep in pending:
                add(pending.pop(dep))
        pool.Add(fd)

    while pending:
        add(pending.popitem()[1])
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))


async def session(url: str, want: int, progress: dict) -> dict:
    """The session; `progress` tells how far it got (for the report of a timeout)."""
    try:
        ws = await connect(url, subprotocols=[SUBPROTOCOL], max_size=None, open_timeout=10)
    except (OSError, TimeoutError, websockets.exceptions.WebSocketException) as e:
        raise Unreachable(f"cannot connect to {url}: {e}") from e
    async with ws:
        if ws.subprotocol != SUBPROTOCOL:
            raise Unreachable(f"the server chose subprotocol {ws.subprotocol!r}, not {SUBPROTOCOL}")
        server_info = None
        channels: dict[str, dict] = {}
        progress["channels"] = channels
        # serverInfo first, then the advertisements (one message or several).
        while server_info is None or not all(t in channels for t in ADVERTISED):
            raw = await ws.recv()
            if isinstance(raw, bytes):
                continue  # binary frames before any subscription: none expected, ignored
            msg = json.loads(raw)
            op = msg.get("op")
            if op == "serverInfo":
                server_info = msg
            elif op == "advertise":
                if server_info is None:
                    raise Mismatch("advertise came before serverInfo")
                for c in msg["channels"]:
                    channels[c["topic"]] = c
            elif op == "unadvertise":
                gone = set(msg.get("channelIds", []))
                for t in [t for t, c in channels.items() if c["id"] in gone]:
                    del channels[t]
        classes = {t: message_class(channels[t]) for t in SUBSCRIBED}
        subscriptions = {i + 1: t for i, t in enumerate(SUBSCRIBED)}
        await ws.send(json.dumps({
            "op": "subscribe",
            "subscriptions": [{"id": i, "channelId": channels[t]["id"]} for i, t in subscriptions.items()],
        }))
        received = {t: 0 for t in SUBSCRIBED}
        progress["received"] = received
        decoded = {t: [] for t in SUBSCRIBED}
        stamps = {t: [] for t in SUBSCRIBED}
        while min(received.values()) < want:
            raw = await ws.recv()
            if not isinstance(raw, bytes):
                continue  # status, further advertisements, ...
            if len(raw) < 1 + 4 + 8 or raw[0] != MESSAGE_DATA:
                continue  # other binary ops (time, ...)
            sub, stamp = struct.unpack_from("<IQ", raw, 1)
            topic = subscriptions.get(sub)
            if topic is None:
                raise Mismatch(f"a message for subscription {sub}, which was never made")
            m = classes[topic]()
            m.ParseFromString(raw[13:])  # raises on a payload that is not its schema's
            received[topic] += 1
            stamps[topic].append(stamp)
            if len(decoded[topic]) < want:
                decoded[topic].append(m)
        await ws.send(json.dumps({"op": "unsubscribe", "subscriptionIds": list(subscriptions)}))
        return {
            "server": server_info,
            "channels": channels,
            "received": received,
            "decoded": decoded,
            "stamps": stamps,
        }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("url", help="ws://127.0.0.1:PORT, as `octo monitor --foxglove` printed it")
    ap.add_argument("--messages", type=int, default=20, help="messages to receive on each subscription")
    ap.add_argument("--timeout-s", type=float, default=60.0, help="bound on the whole session")
    args = ap.parse_args()
    progress: dict = {}
    try:
        s = asyncio.run(asyncio.wait_for(session(args.url, args.messages, progress), args.timeout_s))
    except Unreachable as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except Mismatch as e:
        print(f"MISMATCH: {e}", file=sys.stderr)
        return 1
    except (TimeoutError, asyncio.TimeoutError):
        if "received" in progress:
            what = f"messages received per subscription: {progress['received']} (wanted {args.messages} each)"
        else:
            missing = [t for t in ADVERTISED if t not in progress.get("channels", {})]
            what = f"channels never advertised: {missing}"
        print(f"MISMATCH: the session did not complete within {args.timeout_s} s; {what}", file=sys.stderr)
        return 1
    except websockets.exceptions.ConnectionClosed as e:
        print(f"MISMATCH: the server closed the connection: {e}", file=sys.stderr)
        return 1

    failures = []
    print(f"server {s['server'].get('name')!r}, {len(s['channels'])} channels advertised:")
    for topic, c in sorted(s["channels"].items(), key=lambda tc: tc[1]["id"]):
        print(f"  {c['id']:>3} {topic:<28} {c.get('schemaName', '')}")
    for topic, n in s["received"].items():
        print(f"  received {n} messages on {topic}")
    frames = [m.header.frame for m in s["decoded"]["/measurement"]]
    print(f"/measurement frames {frames[0]} .. {frames[-1]} ({len(frames)} decoded)")
    if any(b <= a for a, b in zip(frames, frames[1:])):
        failures.append(f"/measurement header.frame does not increase: {frames}")
    for topic in ("/controller/virtual_input", "/fdd/fault_estimate", "/allocator/motor_command"):
        fr = [m.header.frame for m in s["decoded"][topic]]
        if any(b < a for a, b in zip(fr, fr[1:])):
            failures.append(f"{topic} header.frame goes back: {fr}")
    tf = s["decoded"]["/tf"]
    if not all(len(m.transforms) > 0 and m.transforms[0].child_frame_id for m in tf):
        failures.append("/tf: a FrameTransforms without a transform")
    for f in failures:
        print(f"MISMATCH: {f}", file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
