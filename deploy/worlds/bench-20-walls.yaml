# Benchmark world for `python -m sim.bench`: 20 wall segments in all (the 4 arena walls
# and 16 interior ones), a few solid objects and visible targets. Not an experiment.
name: bench-20-walls
seed: 7
arena: {width: 10.0, height: 8.0, wall_thickness: 0.1}
walls:
  - {from: [2.0, 0.0], to: [2.0, 2.5]}
  - {from: [2.0, 3.5], to: [2.0, 6.0]}
  - {from: [0.0, 6.0], to: [1.2, 6.0]}
  - {from: [4.0, 8.0], to: [4.0, 5.5]}
  - {from: [4.0, 4.5], to: [4.0, 2.0]}
  - {from: [4.0, 2.0], to: [6.0, 2.0]}
  - {from: [6.0, 2.0], to: [6.0, 0.8]}
  - {from: [5.0, 6.5], to: [7.0, 6.5]}
  - {from: [7.0, 6.5], to: [7.0, 4.0]}
  - {from: [5.2, 4.0], to: [6.2, 4.0]}
  - {from: [8.0, 8.0], to: [8.0, 7.0]}
  - {from: [8.0, 5.5], to: [10.0, 5.5]}
  - {from: [8.0, 0.0], to: [8.0, 3.0]}
  - {from: [8.0, 3.0], to: [9.0, 3.0]}
  - {from: [2.8, 7.0], to: [3.3, 6.5]}
  - {from: [6.8, 1.0], to: [7.3, 1.5]}
targets:
  - {name: red, color: red, x: 9.0, y: 1.5}
  - {name: blue, color: blue, x: 5.5, y: 7.3}
objects:
  - {name: green, color: green, x: 3.0, y: 4.0, radius: 0.2}
  - {name: orange, color: orange, x: 5.0, y: 3.0, radius: 0.2}
  - {name: purple, color: purple, x: 9.0, y: 4.3, radius: 0.2}
robot: {x: 1.0, y: 3.0, yaw_deg: 0.0}
