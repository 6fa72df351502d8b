# vrc authorization policy (--authz-policy, see internal/rpc/authz.h and the README's Security
# section): allow rules only, a call no rule allows is refused with PERMISSION_DENIED naming the
# identity and the method. Health and reflection stay open to every client of the CA. The
# identities are the URI SANs of scripts/make-certs.sh's certificates. One file for every
# service: each server only ever sees the methods it serves.
rules:
  - name: the planner checks collisions on the pods and commands the machine box
    identities: [spiffe://vrc/planner]
    methods: [vrc.v1.CollisionService/*, vrc.v1.MachineBoxService/*]
  - name: an operator plans and executes through the planner, and reads the pods and the box
    identities: [spiffe://vrc/operator]
    methods:
      - vrc.v1.PlannerService/*
      - vrc.v1.PlannerService/Execute
      - vrc.v1.CollisionService/GetModelInfo
      - vrc.v1.MachineBoxService/GetState
  - name: a viewer reads state and plans, never moves (no PlannerService/Execute)
    identities: [spiffe://vrc/viewer]
    methods:
      - vrc.v1.PlannerService/Plan
      - vrc.v1.PlannerService/PlanStream
      - vrc.v1.PlannerService/GetPlannerInfo
      - vrc.v1.CollisionService/GetModelInfo
      - vrc.v1.MachineBoxService/GetState
