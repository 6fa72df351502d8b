objects:
  - {name: a, type: box, size: [1, -1, .inf]}
  - {name: a, type: mesh, file: /nonexistent.stl}
  - {name: b, type: torus}
  - {name: c, type: box, size: [1, 1], pose: {xyz: [0, 0], rpy: [.nan, 0, 0]}}
extra: 1
