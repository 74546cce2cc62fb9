# The article's demo, corrected: eight spring boxes (4 points, 4 edges + 2 diagonals)
# of 0.45 to 1.0 m dropped into the 10 m x 7.5 m arena, colliding with each other.
# Boxes that land on and push each other get crushed: shape matching and an area floor
# bring a flattened box back (docs/stability.md, F6 and F7); without them random agents
# in SquishyDrop-v0 turn a box inside out in about 1 episode in 900
# (`python benchmarks/random_agents.py --scene boxes --plain`).
dt: 0.016666666666666666
substeps: 8
gravity: [0.0, -9.81]
arena: {width: 10.0, height: 7.5, restitution: 0.3, friction: 0.4}
bodies:
  - {name: box0, builder: rectangle, center: [1.0, 5.0], size: [0.8, 0.8], mass: 4.0, stiffness: 2000.0, damping: 5.0, shape_stiffness: 2000.0, area_floor: 0.3}
  - {name: box1, builder: rectangle, center: [2.3, 6.0], size: [0.45, 0.45], mass: 4.0, stiffness: 2000.0, damping: 5.0, shape_stiffness: 2000.0, area_floor: 0.3}
  - {name: box2, builder: rectangle, center: [3.5, 4.5], size: [1.0, 0.6], mass: 4.0, stiffness: 2000.0, damping: 5.0, shape_stiffness: 2000.0, area_floor: 0.3, angle: 0.3}
  - {name: box3, builder: rectangle, center: [4.8, 6.2], size: [0.6, 0.6], mass: 4.0, stiffness: 2000.0, damping: 5.0, shape_stiffness: 2000.0, area_floor: 0.3}
  - {name: box4, builder: rectangle, center: [5.2, 4.8], size: [0.5, 0.9], mass: 4.0, stiffness: 2000.0, damping: 5.0, shape_stiffness: 2000.0, area_floor: 0.3}
  - {name: box5, builder: rectangle, center: [6.6, 5.6], size: [0.7, 0.5], mass: 4.0, stiffness: 2000.0, damping: 5.0, shape_stiffness: 2000.0, area_floor: 0.3, angle: -0.4}
  - {name: box6, builder: rectangle, center: [7.9, 4.2], size: [0.9, 0.9], mass: 4.0, stiffness: 2000.0, damping: 5.0, shape_stiffness: 2000.0, area_floor: 0.3}
  - {name: box7, builder: rectangle, center: [8.8, 6.4], size: [0.55, 0.55], mass: 4.0, stiffness: 2000.0, damping: 5.0, shape_stiffness: 2000.0, area_floor: 0.3}
