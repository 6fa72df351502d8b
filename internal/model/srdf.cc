#include "internal/model/srdf.h"

#include <tinyxml.h>

#include <cmath>
#include <functional>
#include <map>
#include <set>

#include "absl/status/status.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/strip.h"
#include "internal/common/file.h"
#include "internal/common/status_macros.h"
#include "internal/model/tinyxml_text.h"

namespace vrc::model {
namespace {

// "<group name='panda_arm'>": how messages name an element.
std::string Describe(const TiXmlElement& e) {
  std::string out = absl::StrCat("<", e.ValueStr());
  for (const char* key : {"name", "group", "link1", "link2"}) {
    if (const char* v = e.Attribute(key); v != nullptr)
      absl::StrAppend(&out, " ", key, "='", v, "'");
  }
  return absl::StrCat(out, "> (line ", e.Row(), ")");
}

class Reader {
 public:
  explicit Reader(const std::string& origin) : origin_(origin) {}

  // The attribute, which must be present and non-empty.
  absl::StatusOr<std::string> Required(const TiXmlElement& e, const char* key,
                                       const std::string& context = "") const {
    const char* v = e.Attribute(key);
    if (v == nullptr || *v == '\0') {
      return absl::InvalidArgumentError(
          absl::StrCat(origin_, ": ", context, Describe(e), " has no '", key, "' attribute"));
    }
    return std::string(v);
  }

  absl::Status Error(const std::string& what) const {
    return absl::InvalidArgumentError(absl::StrCat(origin_, ": ", what));
  }

 private:
  const std::string& origin_;
};

absl::StatusOr<SrdfGroup> ReadGroup(const TiXmlElement& g, const Reader& r) {
  SrdfGroup group;
  VRC_ASSIGN_OR_RETURN(group.name, r.Required(g, "name"));
  const std::string context = absl::StrCat(Describe(g), ": ");
  for (const TiXmlElement* c = g.FirstChildElement(); c != nullptr; c = c->NextSiblingElement()) {
    const std::string& tag = c->ValueStr();
    if (tag == "chain") {
      SrdfChain chain;
      VRC_ASSIGN_OR_RETURN(chain.base_link, r.Required(*c, "base_link", context));
      VRC_ASSIGN_OR_RETURN(chain.tip_link, r.Required(*c, "tip_link", context));
      group.chains.push_back(std::move(chain));
    } else if (tag == "joint") {
      VRC_ASSIGN_OR_RETURN(std::string name, r.Required(*c, "name", context));
      group.joints.push_back(std::move(name));
    } else if (tag == "link") {
      VRC_ASSIGN_OR_RETURN(std::string name, r.Required(*c, "name", context));
      group.links.push_back(std::move(name));
    } else if (tag == "group") {
      VRC_ASSIGN_OR_RETURN(std::string name, r.Required(*c, "name", context));
      group.subgroups.push_back(std::move(name));
    }
    // Anything else (srdfdom ignores it too, e.g. a <passive_joint> written inside the group).
  }
  return group;
}

absl::StatusOr<SrdfGroupState> ReadGroupState(const TiXmlElement& s, const Reader& r) {
  SrdfGroupState state;
  VRC_ASSIGN_OR_RETURN(state.name, r.Required(s, "name"));
  VRC_ASSIGN_OR_RETURN(state.group, r.Required(s, "group"));
  const std::string context = absl::StrCat(Describe(s), ": ");
  for (const TiXmlElement* j = s.FirstChildElement("joint"); j != nullptr;
       j = j->NextSiblingElement("joint")) {
    VRC_ASSIGN_OR_RETURN(std::string joint, r.Required(*j, "name", context));
    VRC_ASSIGN_OR_RETURN(const std::string text, r.Required(*j, "value", context));
    double value = 0;
    if (!absl::SimpleAtod(absl::StripAsciiWhitespace(text), &value) || !std::isfinite(value)) {
      return r.Error(absl::StrCat(context, Describe(*j), " value '", text,
                                  "' is not one finite number (multi-DOF joints are not "
                                  "supported)"));
    }
    state.values.emplace_back(std::move(joint), value);
  }
  return state;
}

absl::Status CheckReferences(const Srdf& srdf, const Reader& r) {
  std::map<std::string, const SrdfGroup*> by_name;
  for (const SrdfGroup& g : srdf.groups) {
    if (!by_name.emplace(g.name, &g).second) {
      return r.Error(absl::StrCat("two groups are named '", g.name, "'"));
    }
  }
  for (const SrdfGroup& g : srdf.groups) {
    for (const std::string& sub : g.subgroups) {
      if (by_name.count(sub) == 0) {
        return r.Error(
            absl::StrCat("group '", g.name, "' includes group '", sub,
                         "', which the file does not define (groups: ", srdf.GroupNames(), ")"));
      }
    }
  }
  // Subgroup cycles: depth-first with the groups on the current path.
  std::set<std::string> done, on_path;
  std::function<absl::Status(const SrdfGroup&)> visit = [&](const SrdfGroup& g) -> absl::Status {
    if (done.count(g.name) > 0) return absl::OkStatus();
    if (!on_path.insert(g.name).second) {
      return r.Error(absl::StrCat("group '", g.name, "' includes itself through its subgroups"));
    }
    for (const std::string& sub : g.subgroups) VRC_RETURN_IF_ERROR(visit(*by_name[sub]));
    on_path.erase(g.name);
    done.insert(g.name);
    return absl::OkStatus();
  };
  for (const SrdfGroup& g : srdf.groups) VRC_RETURN_IF_ERROR(visit(g));
  for (const SrdfGroupState& s : srdf.group_states) {
    if (by_name.count(s.group) == 0) {
      return r.Error(absl::StrCat("group_state '", s.name, "' is of group '", s.group,
                                  "', which the file does not define (groups: ", srdf.GroupNames(),
                                  ")"));
    }
  }
  return absl::OkStatus();
}

}  // namespace

const SrdfGroup* Srdf::FindGroup(std::string_view name) const {
  for (const SrdfGroup& g : groups) {
    if (g.name == name) return &g;
  }
  return nullptr;
}

std::string Srdf::GroupNames() const {
  std::vector<std::string> names;
  for (const SrdfGroup& g : groups) names.push_back(g.name);
  return names.empty() ? std::string("none") : absl::StrJoin(names, ", ");
}

absl::StatusOr<Srdf> ParseSrdfFile(const std::string& path) {
  VRC_ASSIGN_OR_RETURN(const std::string xml, ReadTextFile(path, "SRDF"));
  return ParseSrdfString(xml, path);
}

absl::StatusOr<Srdf> ParseSrdfString(const std::string& xml, const std::string& origin) {
  const Reader r(origin);
  TiXmlDocument doc;
  const std::string text = TinyXmlText(xml);  // see tinyxml_text.h
  doc.Parse(text.c_str(), nullptr, TIXML_ENCODING_UTF8);
  if (doc.Error()) {
    return r.Error(absl::StrCat("malformed XML at line ", doc.ErrorRow(), ", column ",
                                doc.ErrorCol(), ": ", doc.ErrorDesc()));
  }
  const TiXmlElement* root = doc.RootElement();
  if (root == nullptr || root->ValueStr() != "robot") {
    return r.Error(absl::StrCat("the root element is <", root == nullptr ? "" : root->ValueStr(),
                                ">, an SRDF's is <robot>"));
  }
  Srdf srdf;
  srdf.origin = origin;
  if (const char* name = root->Attribute("name"); name != nullptr) srdf.robot_name = name;
  for (const TiXmlElement* e = root->FirstChildElement(); e != nullptr;
       e = e->NextSiblingElement()) {
    const std::string& tag = e->ValueStr();
    if (tag == "group") {
      VRC_ASSIGN_OR_RETURN(SrdfGroup group, ReadGroup(*e, r));
      srdf.groups.push_back(std::move(group));
    } else if (tag == "group_state") {
      VRC_ASSIGN_OR_RETURN(SrdfGroupState state, ReadGroupState(*e, r));
      srdf.group_states.push_back(std::move(state));
    } else if (tag == "disable_collisions") {
      SrdfDisabledCollision pair;
      VRC_ASSIGN_OR_RETURN(pair.link1, r.Required(*e, "link1"));
      VRC_ASSIGN_OR_RETURN(pair.link2, r.Required(*e, "link2"));
      if (const char* reason = e->Attribute("reason"); reason != nullptr) pair.reason = reason;
      srdf.disabled_collisions.push_back(std::move(pair));
    } else if (tag == "passive_joint") {
      VRC_ASSIGN_OR_RETURN(std::string name, r.Required(*e, "name"));
      srdf.passive_joints.push_back(std::move(name));
    }
  }
  VRC_RETURN_IF_ERROR(CheckReferences(srdf, r));
  return srdf;
}

}  // namespace vrc::model
