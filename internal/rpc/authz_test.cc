#include "internal/rpc/authz.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace vrc::rpc {
namespace {

using ::testing::HasSubstr;

TEST(AuthzPolicyTest, AllowsByIdentityAndMethodService) {
  absl::StatusOr<AuthzPolicy> policy = AuthzPolicy::Parse(
      "rules:\n"
      "  - identities: [spiffe://vrc/planner]\n"
      "    methods: [vrc.v1.MachineBoxService/*, /vrc.v1.CollisionService/CheckBatch]\n"
      "  - identities: ['*']\n"
      "    methods: [vrc.v1.MachineBoxService/GetState]\n"
      "  - identities: [spiffe://vrc/admin]\n"
      "    methods: ['*']\n",
      "p.yaml");
  ASSERT_TRUE(policy.ok()) << policy.status();
  EXPECT_EQ(policy->rule_count(), 3);
  EXPECT_TRUE(policy->Allows("spiffe://vrc/planner", "/vrc.v1.MachineBoxService/Stop"));
  EXPECT_TRUE(policy->Allows("spiffe://vrc/planner", "/vrc.v1.CollisionService/CheckBatch"));
  EXPECT_FALSE(policy->Allows("spiffe://vrc/planner", "/vrc.v1.CollisionService/CheckAngles"));
  EXPECT_TRUE(policy->Allows("spiffe://vrc/viewer", "/vrc.v1.MachineBoxService/GetState"));
  EXPECT_FALSE(policy->Allows("spiffe://vrc/viewer", "/vrc.v1.MachineBoxService/Stop"));
  // A service prefix is the whole service name, not a string prefix.
  EXPECT_FALSE(policy->Allows("spiffe://vrc/planner", "/vrc.v1.MachineBoxServiceX/Stop"));
  EXPECT_TRUE(policy->Allows("spiffe://vrc/admin", "/anything.At/All"));
  EXPECT_FALSE(policy->Allows("spiffe://vrc/planne", "/vrc.v1.MachineBoxService/Stop"));
}

TEST(AuthzPolicyTest, BadPoliciesAreInvalidArgumentNamingFileAndRule) {
  struct Case {
    const char* text;
    const char* message;
  };
  for (const Case& c : {
           Case{"rules: [", "p.yaml: not YAML"},
           Case{"rule: []", "p.yaml: needs a 'rules' list"},
           Case{"rules: []\nextra: 1", "p.yaml: unknown key 'extra'"},
           Case{"rules: [{identities: [a], methods: [x.Y/Z], role: r}]",
                "p.yaml: rules[0]: unknown key 'role'"},
           Case{"rules: [{name: n, methods: [x.Y/Z]}]",
                "p.yaml: rules[0] (n): 'identities' must be a non-empty list"},
           Case{"rules: [{identities: [a], methods: []}]",
                "p.yaml: rules[0]: 'methods' must be a non-empty list"},
           Case{"rules: [{identities: [a], methods: [NoSlash]}]", "method 'NoSlash' is not"},
           Case{"rules: [{identities: [a], methods: [x.Y/Z*]}]", "method 'x.Y/Z*' is not"},
           Case{"rules: [{identities: [a], methods: [x.Y/Z/W]}]", "method 'x.Y/Z/W' is not"},
       }) {
    absl::StatusOr<AuthzPolicy> policy = AuthzPolicy::Parse(c.text, "p.yaml");
    ASSERT_FALSE(policy.ok()) << c.text;
    EXPECT_EQ(policy.status().code(), absl::StatusCode::kInvalidArgument) << c.text;
    EXPECT_THAT(policy.status().message(), HasSubstr(c.message)) << c.text;
  }
  EXPECT_EQ(AuthzPolicy::Load("/nonexistent/policy.yaml").status().code(),
            absl::StatusCode::kNotFound);
}

TEST(AuthorizerTest, GuardedMethodsNeedAPolicyHealthStaysOpenNoIdentityIsUnauthenticated) {
  absl::StatusOr<std::shared_ptr<Authorizer>> authorizer =
      Authorizer::Create({.name = "test",
                          .policy_path = "",
                          .guarded_methods = {"/vrc.v1.MachineBoxService/Stop"},
                          .refused_unauthenticated = nullptr,
                          .refused_permission_denied = nullptr,
                          .on_refused = nullptr});
  ASSERT_TRUE(authorizer.ok()) << authorizer.status();
  EXPECT_TRUE((*authorizer)->Decide("spiffe://vrc/x", "/vrc.v1.MachineBoxService/GetState").ok());
  grpc::Status s = (*authorizer)->Decide("spiffe://vrc/x", "/vrc.v1.MachineBoxService/Stop");
  EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_EQ(s.error_message(),
            "'spiffe://vrc/x' may not call /vrc.v1.MachineBoxService/Stop (no --authz-policy "
            "names who may)");
  EXPECT_TRUE((*authorizer)->Decide("", "/grpc.health.v1.Health/Check").ok());
  s = (*authorizer)->Decide("", "/vrc.v1.MachineBoxService/GetState");
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_THAT(s.error_message(), HasSubstr("names no identity"));
}

}  // namespace
}  // namespace vrc::rpc
