"""The runtime's protocol, as pure decisions: no asyncio, no Zenoh, no clock reads.

Each object takes messages (or what came of them) and the time as a number, and
returns what to publish and when to wake; :mod:`distarch.runtime.host` moves them.

* :mod:`.kinds`: the one table of message kinds (who publishes each, who receives
  it, in which act mode); keys' documentation, hosts' subscriptions and whom they
  wait for, the sender check and the access-control policy are derived from it.
* :mod:`.inbox`: what a host files and what it refuses (the sender is the key,
  epochs, the cycle window, bounds per sender).
* :mod:`.members`: membership (tokens, epochs, gone, joined, rejoin anew, proof of
  life, the clock lost).
* :mod:`.clock`: the cycle's time (a phase complete or past its deadline, asking
  again, a tick due, the stop).
* :mod:`.resend`: lost messages (kept copies, answers, "none").
* :mod:`.device`: a device host's (stale commands, which commands reach the gate,
  the watchdog).
"""
