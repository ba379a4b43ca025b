"""A minimal Foxglove WebSocket client (protocol of foxglove-sdk's server): read the advertised channels,
subscribe, collect the binary message frames."""
from __future__ import annotations

import asyncio
import json
import struct
import time

SUBPROTOCOL = 'foxglove.sdk.v1'
MESSAGE_DATA = 0x01  #: binary opcode: uint32 subscription id, uint64 log time (ns), payload


async def _collect(url: str, wanted: dict[str, int], timeout: float) -> tuple[dict, dict[str, list[bytes]]]:
    import websockets

    channels: dict[int, dict] = {}
    subscribed: dict[int, str] = {}  # subscription id -> topic
    got: dict[str, list[bytes]] = {t: [] for t in wanted}
    deadline = time.monotonic() + timeout
    async with websockets.connect(url, subprotocols=[SUBPROTOCOL], max_size=None) as ws:
        while time.monotonic() < deadline and any(len(got[t]) < n for t, n in wanted.items()):
            try:
                frame = await asyncio.wait_for(ws.recv(), timeout=max(0.01, deadline - time.monotonic()))
            except (TimeoutError, websockets.ConnectionClosed):
                break  # the run (and its server) ended
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg.get('op') == 'advertise':
                    new = []
                    for ch in msg['channels']:
                        channels[ch['id']] = ch
                        if ch['topic'] in wanted and ch['topic'] not in subscribed.values():
                            sub_id = len(subscribed) + 1
                            subscribed[sub_id] = ch['topic']
                            new.append({'id': sub_id, 'channelId': ch['id']})
                    if new:
                        await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': new}))
            elif frame and frame[0] == MESSAGE_DATA:
                sub_id, _log_time = struct.unpack_from('<IQ', frame, 1)
                topic = subscribed.get(sub_id)
                if topic is not None:
                    got[topic].append(bytes(frame[13:]))
    return {ch['topic']: ch for ch in channels.values()}, got


def collect(url: str, wanted: dict[str, int], timeout: float) -> tuple[dict, dict[str, list[bytes]]]:
    """(advertised channels by topic, topic -> payloads) once ``wanted[topic]`` payloads of each have arrived or
    ``timeout`` s have passed; connection refused is retried until the deadline."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            return asyncio.run(_collect(url, wanted, max(0.1, deadline - time.monotonic())))
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)
