"""The runtime's protocol, as pure decisions: no asyncio, no Zenoh, no clock.

* :mod:`.kinds`: the one table of message kinds (who publishes each, who receives
  it, in which act mode); keys' documentation, hosts' subscriptions, the sender
  check and the access-control policy are all derived from it.
* :mod:`.inbox`: what a host files and what it refuses (the sender is the key,
  epochs, the cycle window, bounds per sender).
"""
