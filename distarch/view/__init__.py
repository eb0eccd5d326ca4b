"""The live view: ``distarch view`` and ``distarch run --view``.

An observer process joins a deployment's Zenoh network, subscribes to the clock's
``observe`` key only (:mod:`distarch.runtime.observe`; it is no host: no token, no
hello, no part in any cycle) and serves what it receives on a Foxglove WebSocket
(foxglove-sdk, ``pip install distarch[view]``): the run record's channels with the
record's schemas, and the scene in Foxglove's own (:mod:`distarch.record.scene`).

* :mod:`.server`: the Foxglove WebSocket server, its channels, what a client that
  subscribes late is sent (the run's opening and its last cycles);
* :mod:`.observer`: the Zenoh side: subscribe, check, decode, hand over;
* :mod:`.main`: the process (``distarch view``).
"""
