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
    since: dict[int, tuple[float, int]] = {}  # subscription id -> (when, channel id) while nothing came on it
    got: dict[str, list[bytes]] = {t: [] for t in wanted}
    deadline = time.monotonic() + timeout
    async with websockets.connect(url, subprotocols=[SUBPROTOCOL], max_size=None) as ws:
        async def subscribe(topic: str, channel_id: int) -> None:
            sub_id = max(subscribed, default=0) + 1
            subscribed[sub_id] = topic
            since[sub_id] = (time.monotonic(), channel_id)
            await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [{'id': sub_id, 'channelId': channel_id}]}))

        while time.monotonic() < deadline and any(len(got[t]) < n for t, n in wanted.items()):
            # a subscription sent right after the connect is sometimes not honoured by the server (a channel of the
            # first advertisement then never delivers): one that brought nothing in 1 s is made again
            for sub_id, (when, channel_id) in list(since.items()):
                if time.monotonic() - when > 1.0:
                    topic = subscribed.pop(sub_id)
                    del since[sub_id]
                    await ws.send(json.dumps({'op': 'unsubscribe', 'subscriptionIds': [sub_id]}))
                    await subscribe(topic, channel_id)
            try:
                frame = await asyncio.wait_for(ws.recv(), timeout=max(0.01, min(0.5, deadline - time.monotonic())))
            except TimeoutError:
                continue
            except websockets.ConnectionClosed:
                break  # the run (and its server) ended
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg.get('op') == 'advertise':
                    for ch in msg['channels']:
                        channels[ch['id']] = ch
                        if ch['topic'] in wanted and ch['topic'] not in subscribed.values():
                            await subscribe(ch['topic'], ch['id'])
            elif frame and frame[0] == MESSAGE_DATA:
                sub_id, _log_time = struct.unpack_from('<IQ', frame, 1)
                topic = subscribed.get(sub_id)
                if topic is not None:
                    got[topic].append(bytes(frame[13:]))
                    since.pop(sub_id, None)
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
