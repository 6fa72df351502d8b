rules: [{identities: [a], methods: [x.Y/Z*]}, {name: n, methods: [x.Y/Z]}]
extra: 1
