# bench/peers_dora.py: the arbitration cycle (tick, bids, award, acks) of one
# coordinator (mutex) node and three behavior nodes, Python nodes over dora-rs.
# Cycles, warm-up and the output file come from the environment (BENCH_DORA_*),
# which `dora run` passes on to every node.
nodes:
  - id: coordinator
    path: coordinator.py
    inputs:
      bid_0: b0/bid
      bid_1: b1/bid
      bid_2: b2/bid
      ack_0: b0/ack
      ack_1: b1/ack
      ack_2: b2/ack
    outputs:
      - tick
      - award
  - id: b0
    path: behavior.py
    env: {BENCH_DORA_INDEX: "0"}
    inputs: {tick: coordinator/tick, award: coordinator/award}
    outputs: [bid, ack]
  - id: b1
    path: behavior.py
    env: {BENCH_DORA_INDEX: "1"}
    inputs: {tick: coordinator/tick, award: coordinator/award}
    outputs: [bid, ack]
  - id: b2
    path: behavior.py
    env: {BENCH_DORA_INDEX: "2"}
    inputs: {tick: coordinator/tick, award: coordinator/award}
    outputs: [bid, ack]
