"""A second OS process for the Zenoh transport tests (run with ``sys.executable``).

It opens a :class:`ZenohTransport` connected to the test's endpoint, subscribes
``<prefix>/ping`` (echoed to ``<prefix>/pong``) and ``<prefix>/cmd``, and only then
declares its liveliness token ``<prefix>/alive/peer`` (subscribers first, token
last: the readiness rule of the transport module). Commands on ``<prefix>/cmd``:

- ``raise``: an uncaught exception escapes ``asyncio.run``;
- ``exit``: ``sys.exit(3)``;
- ``return``: the script simply ends;
- ``count``: publish how many pings it got, on ``<prefix>/count``.

With ``--no-close`` the script never closes its transport (a careless user): the
process must still exit promptly. ``--max-life`` bounds its life in any case, so
a broken test cannot leave it behind.
"""

from __future__ import annotations

import argparse
import asyncio
import sys

from distarch.runtime.zenoh_transport import ZenohSettings, ZenohTransport


async def _serve(t: ZenohTransport, prefix: str) -> None:
    commands: asyncio.Queue[bytes] = asyncio.Queue()
    pings = 0

    def on_ping(key: str, payload: bytes) -> None:
        nonlocal pings
        pings += 1
        t.publish(f"{prefix}/pong", payload)

    t.subscribe(f"{prefix}/ping", on_ping)
    t.subscribe(f"{prefix}/cmd", lambda key, payload: commands.put_nowait(payload))
    t.declare_token(f"{prefix}/alive/peer")
    while True:
        cmd = await commands.get()
        if cmd == b"raise":
            raise RuntimeError("deliberate uncaught exception in _peer.py")
        if cmd == b"exit":
            sys.exit(3)
        if cmd == b"return":
            return
        if cmd == b"count":
            t.publish(f"{prefix}/count", str(pings).encode())


async def _main(args: argparse.Namespace) -> None:
    settings = ZenohSettings(
        connect=(args.connect,), lease_ms=args.lease_ms, batch=not args.no_batch
    )
    t = ZenohTransport(settings, name="peer")
    await t.start()
    if args.no_close:
        await asyncio.wait_for(_serve(t, args.prefix), args.max_life)
        return
    try:
        await asyncio.wait_for(_serve(t, args.prefix), args.max_life)
    finally:
        await t.close()


def main() -> None:
    """Parse arguments and run the peer."""
    p = argparse.ArgumentParser()
    p.add_argument("--connect", required=True)
    p.add_argument("--prefix", required=True)
    p.add_argument("--lease-ms", type=int, default=1000)
    p.add_argument("--max-life", type=float, default=30.0)
    p.add_argument("--no-close", action="store_true")
    p.add_argument("--no-batch", action="store_true")
    asyncio.run(_main(p.parse_args()))


if __name__ == "__main__":
    main()
