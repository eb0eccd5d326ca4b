"""The runtime: moves the pure core's inputs and outputs between processes (over Zenoh)."""
