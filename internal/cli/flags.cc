#include "internal/cli/flags.h"

#include <cmath>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"

namespace vrc::cli {
namespace {

template <class... Ts>
struct Overloaded : Ts... {
  using Ts::operator()...;
};
template <class... Ts>
Overloaded(Ts...) -> Overloaded<Ts...>;

std::string DefaultText(const std::variant<std::string*, bool*, int*, uint64_t*, double*,
                                           std::vector<std::string>*>& target) {
  return std::visit(
      Overloaded{[](std::string* v) { return absl::StrCat("\"", *v, "\""); },
                 [](bool* v) { return std::string(*v ? "true" : "false"); },
                 [](int* v) { return absl::StrCat(*v); },
                 [](uint64_t* v) { return absl::StrCat(*v); },
                 [](double* v) { return absl::StrCat(*v); },
                 [](std::vector<std::string>*) { return std::string("(repeatable)"); }},
      target);
}

}  // namespace

void FlagSet::Add(std::string name, std::string* value, std::string help) {
  flags_.push_back(Flag{std::move(name), value, std::move(help), DefaultText(value)});
}
void FlagSet::Add(std::string name, bool* value, std::string help) {
  flags_.push_back(Flag{std::move(name), value, std::move(help), DefaultText(value)});
}
void FlagSet::Add(std::string name, int* value, std::string help) {
  flags_.push_back(Flag{std::move(name), value, std::move(help), DefaultText(value)});
}
void FlagSet::Add(std::string name, uint64_t* value, std::string help) {
  flags_.push_back(Flag{std::move(name), value, std::move(help), DefaultText(value)});
}
void FlagSet::Add(std::string name, double* value, std::string help) {
  flags_.push_back(Flag{std::move(name), value, std::move(help), DefaultText(value)});
}
void FlagSet::Add(std::string name, std::vector<std::string>* value, std::string help) {
  flags_.push_back(Flag{std::move(name), value, std::move(help), DefaultText(value)});
}

FlagSet::Flag* FlagSet::Find(absl::string_view name) {
  for (Flag& f : flags_) {
    if (f.name == name) return &f;
  }
  return nullptr;
}

bool FlagSet::WasSet(absl::string_view name) const {
  for (const Flag& f : flags_) {
    if (f.name == name) return f.set;
  }
  return false;
}

absl::Status FlagSet::Assign(Flag& flag, absl::string_view value) {
  flag.set = true;
  const auto bad = [&](absl::string_view kind) {
    return absl::InvalidArgumentError(
        absl::StrCat("--", flag.name, ": '", value, "' is not ", kind));
  };
  return std::visit(
      Overloaded{
          [&](std::string* v) {
            *v = std::string(value);
            return absl::OkStatus();
          },
          [&](bool* v) {
            if (value == "true" || value == "1" || value == "yes") {
              *v = true;
            } else if (value == "false" || value == "0" || value == "no") {
              *v = false;
            } else {
              return bad("true or false");
            }
            return absl::OkStatus();
          },
          [&](int* v) { return absl::SimpleAtoi(value, v) ? absl::OkStatus() : bad("an integer"); },
          [&](uint64_t* v) {
            return absl::SimpleAtoi(value, v) ? absl::OkStatus() : bad("a non-negative integer");
          },
          [&](double* v) {
            return absl::SimpleAtod(value, v) && std::isfinite(*v) ? absl::OkStatus()
                                                                   : bad("a finite number");
          },
          [&](std::vector<std::string>* v) {
            v->emplace_back(value);
            return absl::OkStatus();
          }},
      flag.target);
}

absl::Status FlagSet::ExpectNoPositional() const {
  if (positional_.empty()) return absl::OkStatus();
  return absl::InvalidArgumentError(
      absl::StrCat("unexpected argument '", positional_.front(), "'"));
}

absl::Status FlagSet::Parse(const std::vector<std::string>& args) {
  for (size_t i = 0; i < args.size(); ++i) {
    absl::string_view arg = args[i];
    if (arg == "--") {
      positional_.insert(positional_.end(), args.begin() + static_cast<std::ptrdiff_t>(i) + 1,
                         args.end());
      return absl::OkStatus();
    }
    if (!absl::ConsumePrefix(&arg, "--")) {
      positional_.emplace_back(arg);
      continue;
    }
    absl::string_view name = arg, value;
    bool has_value = false;
    if (const size_t eq = arg.find('='); eq != absl::string_view::npos) {
      name = arg.substr(0, eq);
      value = arg.substr(eq + 1);
      has_value = true;
    }
    if (name == "help" || name == "h") {
      help_requested_ = true;
      continue;
    }
    Flag* flag = Find(name);
    if (flag == nullptr) {
      return absl::InvalidArgumentError(absl::StrCat("unknown flag --", name, " (see --help)"));
    }
    if (!has_value) {
      if (std::holds_alternative<bool*>(flag->target)) {
        value = "true";
      } else if (i + 1 < args.size()) {
        value = args[++i];
      } else {
        return absl::InvalidArgumentError(absl::StrCat("--", name, " needs a value"));
      }
    }
    if (absl::Status s = Assign(*flag, value); !s.ok()) return s;
  }
  return absl::OkStatus();
}

std::string FlagSet::Help() const {
  std::string out = absl::StrCat("usage: ", usage_, "\n\nflags:\n");
  for (const Flag& f : flags_) {
    absl::StrAppend(&out, "  --", f.name, "\n      ", f.help, " (default: ", f.default_text, ")\n");
  }
  absl::StrAppend(&out, "  --help\n      show this text\n");
  return out;
}

absl::StatusOr<std::vector<double>> ParseNumberList(absl::string_view text,
                                                    absl::string_view what) {
  std::vector<double> out;
  for (absl::string_view item : absl::StrSplit(text, ',')) {
    item = absl::StripAsciiWhitespace(item);
    double v = 0;
    if (!absl::SimpleAtod(item, &v) || !std::isfinite(v)) {
      return absl::InvalidArgumentError(
          absl::StrCat(what, ": '", item, "' is not a finite number (in '", text, "')"));
    }
    out.push_back(v);
  }
  if (out.empty() || text.empty())
    return absl::InvalidArgumentError(absl::StrCat(what, " is empty"));
  return out;
}

}  // namespace vrc::cli
