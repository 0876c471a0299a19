# Demo scene: the LEAP hand on a Franka (CoDex's embodiment) at a table with five everyday objects.
name: demo_table
instruction: put the apple in the bowl
robot:
  name: franka_leap
  base_pos: [-0.5, 0.0, 0.0]
objects:
  - {name: apple, asset: everyday/apple, pos: [0.05, 0.12, 0.0]}
  - {name: bowl, asset: everyday/bowl, pos: [0.12, -0.12, 0.0]}
  - {name: mug, asset: everyday/mug, pos: [0.25, 0.2, 0.0], quat: [0.924, 0.0, 0.0, 0.383]}
  - {name: bottle, asset: everyday/bottle, pos: [0.3, -0.28, 0.0]}
  - {name: cube, asset: primitive/box, size: [0.05, 0.05, 0.05], pos: [-0.05, -0.25, 0.0], rgba: [0.2, 0.5, 0.9, 1.0]}
