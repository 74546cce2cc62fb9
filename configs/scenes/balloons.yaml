# Two pressure rings (balloons: rim springs plus gas pressure) and a ring blob, on a
# ramp and a peg. Shows the pressure effect and static polygons.
dt: 0.016666666666666666
substeps: 8
gravity: [0.0, -9.81]
# Air drag on every point (N s/m): a rim-only ring's ovalisation changes no edge length
# to first order, so its springs' damping never reaches it; without drag the balloons
# wobble for minutes (docs/contacts.md).
drag: 0.03
arena: {width: 10.0, height: 7.5}
statics:
  - {name: ramp, polygon: [[0.0, 0.0], [4.0, 0.0], [0.0, 2.0]], friction: 0.3}
  - {name: peg, box: {center: [6.0, 2.0], size: [0.3, 0.3], angle: 0.785}}
bodies:
  - {name: balloon_a, builder: pressure_ring, center: [1.2, 4.5], radius: 0.5, points: 20, mass: 0.5, stiffness: 800.0, damping: 1.0, pressure: 40.0}
  - {name: balloon_b, builder: pressure_ring, center: [6.1, 4.0], radius: 0.4, points: 16, mass: 0.4, stiffness: 800.0, damping: 1.0, pressure: 40.0}
  - {name: blob, builder: ring_blob, center: [3.0, 6.0], radius: 0.45, points: 20, mass: 1.0, stiffness: 600.0, damping: 1.5}
