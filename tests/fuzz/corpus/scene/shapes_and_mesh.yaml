objects:
  - {name: post, type: cylinder, radius: 0.05, length: 0.4, pose: {xyz: [0.4, 0, 0.2], rpy: [0, 0.1, 0]}}
  - {name: ball, type: sphere, radius: 0.1}
  - {name: part, type: mesh, file: part.stl, scale: [0.001, 0.001, 0.001]}
attached:
  - {name: carried, link: tool, type: sphere, radius: 0.03, touch_links: [tool, link_6]}
