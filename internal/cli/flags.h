// A small command-line flag parser for the vrc programs. Flags are spelt with dashes as users of
// robot tools expect (--goal-joints, --metrics-listen), which Abseil's flags cannot express.
//
//   FlagSet flags("hmi plan [flags]");
//   flags.Add("seed", &seed, "random seed of the planner");
//   absl::Status s = flags.Parse(args);  // "--seed=3", "--seed 3", "--json"
//
// Errors: INVALID_ARGUMENT naming the flag: unknown flag, missing value, a value of the wrong type
// ("--seed: 'x' is not an integer"). --help sets help_requested() and is not an error.
#pragma once

#include <cstdint>
#include <string>
#include <variant>
#include <vector>
#include "absl/strings/string_view.h"

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace vrc::cli {

class FlagSet {
 public:
  explicit FlagSet(std::string usage) : usage_(std::move(usage)) {}

  void Add(std::string name, std::string* value, std::string help);
  void Add(std::string name, bool* value, std::string help);
  void Add(std::string name, int* value, std::string help);
  void Add(std::string name, uint64_t* value, std::string help);
  void Add(std::string name, double* value, std::string help);
  // A repeatable flag: every occurrence is appended.
  void Add(std::string name, std::vector<std::string>* value, std::string help);

  // Parses args (without the program and subcommand names). Arguments that are not flags are
  // collected in positional(). "--" ends flag parsing.
  absl::Status Parse(const std::vector<std::string>& args);
  bool help_requested() const { return help_requested_; }
  bool WasSet(absl::string_view name) const;
  const std::vector<std::string>& positional() const { return positional_; }
  // For programs that take flags only: INVALID_ARGUMENT "unexpected argument 'X'" naming the first
  // positional argument, else OK.
  absl::Status ExpectNoPositional() const;
  // Usage line and every flag with its default and help text.
  std::string Help() const;

 private:
  using Target =
      std::variant<std::string*, bool*, int*, uint64_t*, double*, std::vector<std::string>*>;
  struct Flag {
    std::string name;
    Target target;
    std::string help;
    std::string default_text;
    bool set = false;
  };
  Flag* Find(absl::string_view name);
  absl::Status Assign(Flag& flag, absl::string_view value);

  std::string usage_;
  std::vector<Flag> flags_;
  std::vector<std::string> positional_;
  bool help_requested_ = false;
};

// "0.1,0.2,-3" -> numbers. INVALID_ARGUMENT naming `what` and the bad item for anything that is
// not a finite number, or for an empty list.
absl::StatusOr<std::vector<double>> ParseNumberList(absl::string_view text, absl::string_view what);

}  // namespace vrc::cli
