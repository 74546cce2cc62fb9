# The default scene: one ring blob dropped into the closed 10 m x 7.5 m arena.
# Units: m, kg, s, N. Every key is documented in squishy_env/physics/scene.py.
dt: 0.016666666666666666    # s per step (1/60)
substeps: 10                # integrator substeps per step
integrator: semi_implicit_euler  # the cheapest that meets the accuracy criterion: docs/accuracy_cost.md
gravity: [0.0, -9.81]       # m/s^2
restitution_threshold: 0.5  # m/s: slower impacts do not bounce
arena: {width: 10.0, height: 7.5, wall_thickness: 1.0, restitution: 0.2, friction: 0.6}
bodies:
  - name: squishy
    builder: ring_blob
    center: [5.0, 5.5]      # m
    radius: 0.5             # m
    points: 24              # rim points (plus one hub point)
    mass: 1.0               # kg, spread evenly over the points
    stiffness: 600.0        # N/m per spring
    damping: 1.5            # N s/m per spring
    restitution: 0.3
    friction: 0.6
