objects: [{name: x, type: box, size: [0.1, 0.1, 0.1], pose: {xyz: [0, 0, 0]}}]
attached: []
