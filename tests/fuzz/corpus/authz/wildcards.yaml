rules:
  - identities: [spiffe://vrc/planner]
    methods: [vrc.v1.MachineBoxService/*, /vrc.v1.CollisionService/CheckBatch]
  - identities: ['*']
    methods: [vrc.v1.MachineBoxService/GetState]
  - identities: [spiffe://vrc/admin]
    methods: ['*']
spiffe://vrc/planner /vrc.v1.MachineBoxService/Stop