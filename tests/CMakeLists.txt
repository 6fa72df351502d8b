vrc_test(hmi_plan_test SRCS hmi_plan_test.cc
  DEPS vrc::collision vrc::scene vrc::model vrc::planning vrc::testing nlohmann_json::nlohmann_json)
add_dependencies(hmi_plan_test hmi vrc_robot_data vrc_data)

vrc_test(remote_checker_test SRCS remote_checker_test.cc
  DEPS vrc::remote_collision vrc::cli vrc::planning vrc::testing)
add_dependencies(remote_checker_test collisiond vrc_robot_data vrc_data)

# Every CollisionChecker (in-process and each remote variant on 1 and 2 pods) against the contract.
vrc_test(checker_conformance_test SRCS checker_conformance_test.cc
  DEPS vrc::remote_collision vrc::cli vrc::collision vrc::testing)
add_dependencies(checker_conformance_test collisiond vrc_robot_data vrc_data)

# The real planner driven by the real hmi (--planner against --local).
vrc_test(planner_e2e_test SRCS planner_e2e_test.cc
  DEPS vrc::testing vrc::cli vrc::collision vrc::scene vrc::model nlohmann_json::nlohmann_json)
add_dependencies(planner_e2e_test planner hmi vrc_robot_data vrc_data)

# Overload: collisiond and the planner shed what they cannot serve at once (RESOURCE_EXHAUSTED),
# serve the rest right, stay within memory; several concurrency levels, a row each.
vrc_test(overload_test SRCS overload_test.cc
  DEPS vrc::testing vrc::cli vrc::collision vrc::metrics_client vrc::proto gRPC::grpc++)
add_dependencies(overload_test collisiond planner vrc_robot_data vrc_data)

# Network faults (testing::FaultProxy) between planner and pod and between client and machine box.
vrc_test(network_fault_test SRCS network_fault_test.cc
  DEPS vrc::testing vrc::cli vrc::collision nlohmann_json::nlohmann_json vrc::proto gRPC::grpc++)
add_dependencies(network_fault_test collisiond planner machinebox hmi vrc_robot_data vrc_data)

vrc_test(collisiond_test SRCS collisiond_test.cc
  DEPS vrc::rpc vrc::collision vrc::scene vrc::model vrc::reflection_client_proto vrc::testing
       vrc::metrics_client)
add_dependencies(collisiond_test collisiond vrc_robot_data vrc_data)
# collisiond's scene bounds and long builds (a few seconds of FCL builds).
vrc_test(collisiond_scenes_test SRCS collisiond_scenes_test.cc
  DEPS vrc::rpc vrc::scene vrc::testing vrc::metrics_client)
add_dependencies(collisiond_scenes_test collisiond vrc_robot_data vrc_data)
add_dependencies(planner_e2e_test collisiond)

# The real machinebox on the virtual bus, driven over gRPC and by `hmi execute`.
vrc_test(machinebox_test SRCS machinebox_test.cc
  DEPS vrc::testing vrc::canbus vrc::machinebox_client vrc::metrics_client vrc::proto gRPC::grpc++
       absl::time)
add_dependencies(machinebox_test machinebox hmi vrc_robot_data vrc_data)

# vrcbench setpoints against the real machinebox: one short run, its JSON.
vrc_test(vrcbench_setpoints_test SRCS vrcbench_setpoints_test.cc
  DEPS vrc::testing nlohmann_json::nlohmann_json)
add_dependencies(vrcbench_setpoints_test vrcbench machinebox vrc_robot_data vrc_data)

# The whole chain: hmi move -> planner (--machinebox, collisions on a collisiond pod) ->
# machinebox on the virtual bus; the candump log's SETMOVE frames checked against the plan.
vrc_test(chain_e2e_test SRCS chain_e2e_test.cc
  DEPS vrc::testing vrc::canbus vrc::drives vrc::proto gRPC::grpc++ nlohmann_json::nlohmann_json)
add_dependencies(chain_e2e_test collisiond planner machinebox hmi vrc_robot_data vrc_data)

# Deployment files (deploy/): kustomize overlays rendered and schema-validated, compose config,
# promtool checks and rule tests, dashboard queries against the exported metric names. Offline.
add_test(NAME deploy_manifests
  COMMAND bash ${PROJECT_SOURCE_DIR}/tests/deploy/validate.sh ${PROJECT_BINARY_DIR})
set_tests_properties(deploy_manifests PROPERTIES TIMEOUT 120 LABELS deploy)

# Every `buf curl` line of README.md run against the real services (plaintext and mutual TLS),
# each answer checked against the README's `#=>` lines (tests/readme_calls_test.py says how).
add_test(NAME readme_calls
  COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tests/readme_calls_test.py ${PROJECT_SOURCE_DIR}
          ${PROJECT_BINARY_DIR})
set_tests_properties(readme_calls PROPERTIES TIMEOUT 180)

# vrcbench elasticity against a real Prometheus and real collisiond pods (1 and 2): its JSON,
# Prometheus's count against the bench's, the plot, bad flags. Skips without prometheus.
vrc_test(vrcbench_elasticity_test SRCS vrcbench_elasticity_test.cc
  DEPS vrc::testing nlohmann_json::nlohmann_json)
add_dependencies(vrcbench_elasticity_test vrcbench collisiond vrc_robot_data vrc_data)

# vrcbench robots (issue 15): two robots planning at once through a real planner on a real
# `collisiond --robot none` pod, read back from a real Prometheus (skips that part without one).
vrc_test(vrcbench_robots_test SRCS vrcbench_robots_test.cc
  DEPS vrc::testing nlohmann_json::nlohmann_json)
add_dependencies(vrcbench_robots_test vrcbench collisiond planner vrc_robot_data vrc_data)

# hmi status on a pool of `collisiond --robot none` pods behind a planner of two robots (the
# deployments' shape): healthy, not a model mismatch.
vrc_test(hmi_status_any_robot_test SRCS hmi_status_any_robot_test.cc
  DEPS vrc::testing nlohmann_json::nlohmann_json)
add_dependencies(hmi_status_any_robot_test hmi collisiond planner vrc_robot_data vrc_data)

# Availability under abuse (issue 16): the real servers under a small descriptor limit (prlimit).
vrc_test(abuse_test SRCS abuse_test.cc
  DEPS vrc::testing vrc::metrics_client vrc::scene vrc::proto gRPC::grpc++ absl::strings)
add_dependencies(abuse_test collisiond machinebox vrc_robot_data vrc_data)

# Mutual TLS, identities and roles (issue 14): the real servers with certificates of
# scripts/make-certs.sh (openssl), made into a temporary directory.
vrc_test(tls_test SRCS tls_test.cc
  DEPS vrc::testing vrc::rpc vrc::metrics_client vrc::proto gRPC::grpc++ absl::strings
       nlohmann_json::nlohmann_json)
add_dependencies(tls_test collisiond planner machinebox hmi)

# MotionBenchMaker's problems (MoveIt YAML) through the real hmi, --local and --planner.
vrc_test(mbm_plan_test SRCS mbm_plan_test.cc
  DEPS vrc::testing vrc::collision vrc::moveit_scene vrc::model nlohmann_json::nlohmann_json)
add_dependencies(mbm_plan_test planner hmi vrc_robot_data vrc_data)

# vrcbench mbm on two shared MotionBenchMaker problems: its JSON rows and OMPL log.
vrc_test(vrcbench_mbm_test SRCS vrcbench_mbm_test.cc
  DEPS vrc::testing nlohmann_json::nlohmann_json absl::strings)
add_dependencies(vrcbench_mbm_test vrcbench vrc_robot_data vrc_data)

# One planner for two robots (planner --robots): hmi plan/move/status --robot-name, each robot's
# machine box on its own virtual bus receiving only its robot's setpoints; the example list.
vrc_test(robots_e2e_test SRCS robots_e2e_test.cc
  DEPS vrc::testing vrc::canbus vrc::drives vrc::proto gRPC::grpc++ nlohmann_json::nlohmann_json)
add_dependencies(robots_e2e_test collisiond planner machinebox hmi vrc_robot_data vrc_data)

# Pods started with no robot serving the bundled arm, the Panda and a robot written in the test.
vrc_test(collisiond_models_test SRCS collisiond_models_test.cc
  DEPS vrc::remote_collision vrc::cli vrc::collision vrc::rpc vrc::testing vrc::metrics_client)
add_dependencies(collisiond_models_test collisiond planner hmi vrc_robot_data vrc_data)

# Property tests (rapidcheck, 100 random cases per property): conversions round-trip, batch
# verdicts equal single verdicts, a refused trajectory sends no motion frame. A few seconds.
vrc_test(property_test SRCS property_test.cc
  DEPS vrc::rpc vrc::plan_convert vrc::collision vrc::machine vrc::drives vrc::canbus vrc::testing
       rapidcheck_gtest rapidcheck)
add_dependencies(property_test vrc_robot_data vrc_data)

# Fuzz targets and their corpora (tests/fuzz/CMakeLists.txt): replayed here, fuzzed with
# -DVRC_FUZZ=ON (scripts/fuzz.sh).
add_subdirectory(fuzz)

# scripts/demo-two-arms.sh: both arms' pick and place at once in the shared cell (one planner, one
# pod --robot none, two boxes on virtual buses); passes when every move executed.
add_test(NAME demo_two_arms
  COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/demo-two-arms.sh ${PROJECT_BINARY_DIR}/bin)
set_tests_properties(demo_two_arms PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE LABELS demo
  ENVIRONMENT VRC_DEMO_OUT=${PROJECT_BINARY_DIR}/demo-two-arms)
