# YCB object pipeline (crossdex.objects.ObjectsCfg); see docs/objects.md.
objects: all                 # default set for crossdex objects: all | ycb5 | comma-separated names

decompose:
  method: coacd              # coacd | hull (a single convex hull: fast, for tests)
  max_pieces: 16             # CoACD max_convex_hull; any excess is merged (smallest piece first)
  max_hull_vertices: 64      # per piece: keep 64 hull vertices, axis extremes first, then farthest-outside
  repair: true               # drop the zero-volume sliver components of 12 meshes -> all watertight
  convex_volume_ratio: 1.06  # hull volume <= 1.06 x mesh volume -> a single hull, no CoACD (0: off)
  threshold: 0.08            # CoACD concavity threshold (0.05: finer and slower)
  preprocess_mode: auto      # manifold remeshing only for non-manifold input (none after repair)
  preprocess_resolution: 50
  resolution: 1000           # surface samples for the concavity metric (CoACD default 2000)
  mcts_nodes: 10             # CoACD default 20
  mcts_iterations: 50        # CoACD default 150
  mcts_max_depth: 2          # CoACD default 3
  merge: true
  seed: 0

mass:
  mode: fixed                # fixed: every object mass_kg (the paper's 0.1 kg) | density: density x volume
  mass_kg: 0.1
  density_kg_m3: 400.0       # used by mode: density

mjcf:
  body_name: object
  friction: [1.0, 0.005, 0.0001]   # sliding, torsional, rolling
  condim: 3
  contype: 1
  conaffinity: 1
  collision_group: 3
  visual_group: 2
  visual: true               # full mesh.stl as a non-colliding render geom
  maxhullvert: -1            # MuJoCo hull cap per piece (-1: none; pieces have <= 64 vertices)
  rgba: [0.8, 0.55, 0.3, 1.0]

points:
  n: 4096
  seed: 0
