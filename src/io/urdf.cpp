// URDF serial chains of scrubplan::io (see scrubplan/io/urdf.hpp), read with tinyxml2.
#include "scrubplan/io/urdf.hpp"

#include <tinyxml2.h>

#include <array>
#include <charconv>
#include <cmath>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <system_error>
#include <tuple>
#include <utility>

#include "scrubplan/frames/pose.hpp"
#include "scrubplan/io/csv.hpp"

namespace scrubplan::io {
namespace {

using R = Result<UrdfChain>;
using tinyxml2::XMLElement;

std::string quote(std::string_view s) {
  std::string q(s.substr(0, 40));
  for (char& c : q) {
    if (static_cast<unsigned char>(c) < 0x20) c = ' ';
  }
  return "'" + q + (s.size() > 40 ? "...'" : "'");
}

std::string where(const std::string& src, const XMLElement* e) {
  return src + ":" + std::to_string(e->GetLineNum());
}

bool blank(char c) {
  return c == ' ' || c == '\t' || c == '\r' || c == '\n';
}

/// Exactly `n` finite decimal numbers separated by blanks, or nothing.
template <std::size_t N>
std::optional<std::array<double, N>> numbers(std::string_view text) {
  std::array<double, N> out{};
  std::size_t k = 0;
  std::size_t i = 0;
  while (true) {
    while (i < text.size() && blank(text[i])) ++i;
    if (i == text.size()) break;
    std::size_t j = i;
    while (j < text.size() && !blank(text[j])) ++j;
    if (k == N) return std::nullopt;
    std::string_view tok = text.substr(i, j - i);
    if (tok.front() == '+') tok.remove_prefix(1);
    double v = 0;
    const char* last = tok.data() + tok.size();
    const auto r = std::from_chars(tok.data(), last, v);
    if (tok.empty() || r.ec != std::errc() || r.ptr != last || !std::isfinite(v)) {
      return std::nullopt;
    }
    out[k++] = v;
    i = j;
  }
  if (k != N) return std::nullopt;
  return out;
}

struct JointInfo {
  const XMLElement* element = nullptr;
  std::string name, type, parent, child;
};

// The links and joints of <robot>: every joint's parent and child links known, each link with at
// most one parent joint. nullopt, or the failure.
struct JointGraph {
  std::set<std::string> links;
  std::map<std::string, JointInfo> by_child;  // child link → its parent joint
  std::set<std::string> joint_names, parents;
};

std::optional<R> read_graph(const XMLElement* robot, const std::string& src, JointGraph& g) {
  auto& links = g.links;
  auto& by_child = g.by_child;
  auto& joint_names = g.joint_names;
  auto& parents = g.parents;
  for (const XMLElement* l = robot->FirstChildElement("link"); l != nullptr;
       l = l->NextSiblingElement("link")) {
    const char* name = l->Attribute("name");
    if (name == nullptr || *name == '\0')
      return R::failure(where(src, l) + ": <link> without a name");
    if (!links.insert(name).second) {
      return R::failure(where(src, l) + ": duplicate link " + quote(name));
    }
  }
  if (links.empty()) return R::failure(src + ": no <link> in <robot>");

  for (const XMLElement* j = robot->FirstChildElement("joint"); j != nullptr;
       j = j->NextSiblingElement("joint")) {
    JointInfo info;
    info.element = j;
    const char* name = j->Attribute("name");
    if (name == nullptr || *name == '\0') {
      return R::failure(where(src, j) + ": <joint> without a name");
    }
    info.name = name;
    const std::string at = where(src, j) + ": joint " + quote(info.name);
    if (!joint_names.insert(info.name).second) return R::failure(at + " defined twice");
    const char* type = j->Attribute("type");
    if (type == nullptr) return R::failure(at + " has no type");
    info.type = type;
    const XMLElement* p = j->FirstChildElement("parent");
    const XMLElement* c = j->FirstChildElement("child");
    const char* pl = p != nullptr ? p->Attribute("link") : nullptr;
    const char* cl = c != nullptr ? c->Attribute("link") : nullptr;
    if (pl == nullptr || cl == nullptr) {
      return R::failure(at + " needs <parent link=...> and <child link=...>");
    }
    info.parent = pl;
    info.child = cl;
    if (links.count(info.parent) == 0) return R::failure(at + ": unknown parent link " + quote(pl));
    if (links.count(info.child) == 0) return R::failure(at + ": unknown child link " + quote(cl));
    if (info.parent == info.child)
      return R::failure(at + ": link " + quote(pl) + " is its own parent");
    if (by_child.count(info.child) != 0) {
      return R::failure(at + ": link " + quote(cl) + " already has parent joint " +
                        quote(by_child[info.child].name));
    }
    parents.insert(info.parent);
    by_child.emplace(info.child, std::move(info));
  }

  return std::nullopt;
}

// The chain's base (the option, else the unique root) and tip (the option, else the unique
// leaf). nullopt, or the failure.
std::optional<R> chain_ends(const std::string& src, const UrdfOptions& options, const JointGraph& g,
                            std::string& base, std::string& tip) {
  const auto& links = g.links;
  const auto& by_child = g.by_child;
  const auto& parents = g.parents;
  base = options.base_link;
  if (base.empty()) {
    std::vector<std::string> roots;
    for (const std::string& l : links) {
      if (by_child.count(l) == 0) roots.push_back(l);
    }
    if (roots.size() != 1) {
      return R::failure(src + ": " + std::to_string(roots.size()) +
                        " root links (links without a parent joint); choose base_link" +
                        (roots.empty() ? " (the joints form a cycle)" : ""));
    }
    base = roots.front();
  } else if (links.count(base) == 0) {
    return R::failure(src + ": base link " + quote(base) + " is not in the file");
  }
  tip = options.tip_link;
  if (tip.empty()) {
    std::vector<std::string> leaves;
    for (const std::string& l : links) {
      if (parents.count(l) == 0) leaves.push_back(l);
    }
    if (leaves.size() != 1) {
      return R::failure(src + ": " + std::to_string(leaves.size()) +
                        " leaf links; choose tip_link");
    }
    tip = leaves.front();
  } else if (links.count(tip) == 0) {
    return R::failure(src + ": tip link " + quote(tip) + " is not in the file");
  }

  return std::nullopt;
}

// One joint of the chain, base to tip: a fixed joint folds its origin into `pending`; a
// revolute or continuous one is appended to `joints` (origin, axis, limits). nullopt, or the
// failure.
std::optional<R> chain_joint(const JointInfo& info, const std::string& src, Pose3d& pending,
                             std::vector<RevoluteJoint<double>>& joints) {
  const double inf = std::numeric_limits<double>::infinity();
  const XMLElement* j = info.element;
  const std::string at = where(src, j) + ": joint " + quote(info.name);
  const bool moving = info.type == "revolute" || info.type == "continuous";
  if (!moving && info.type != "fixed") {
    return R::failure(at + ": type " + quote(info.type) +
                      " is not supported on a serial chain (revolute, continuous, fixed)");
  }
  if (j->FirstChildElement("mimic") != nullptr) {
    return R::failure(at + ": <mimic> joints are not supported");
  }
  Pose3d origin = Pose3d::Identity();
  if (const XMLElement* o = j->FirstChildElement("origin"); o != nullptr) {
    const char* xyz = o->Attribute("xyz");
    const char* rpy = o->Attribute("rpy");
    const auto p = numbers<3>(xyz != nullptr ? xyz : "0 0 0");
    const auto a = numbers<3>(rpy != nullptr ? rpy : "0 0 0");
    if (!p) return R::failure(at + ": <origin xyz> " + quote(xyz) + " is not three finite numbers");
    if (!a) return R::failure(at + ": <origin rpy> " + quote(rpy) + " is not three finite numbers");
    origin = pose_from_xyz_rpy<double>((*p)[0], (*p)[1], (*p)[2], (*a)[0], (*a)[1], (*a)[2]);
  }
  if (!moving) {
    pending = pending * origin;
    return std::nullopt;
  }
  RevoluteJoint<double> rj;
  rj.name = info.name;
  rj.parent_T_joint = pending * origin;
  pending = Pose3d::Identity();
  rj.axis = Eigen::Vector3d::UnitX();  // the URDF default
  if (const XMLElement* ax = j->FirstChildElement("axis"); ax != nullptr) {
    const char* xyz = ax->Attribute("xyz");
    const auto v = numbers<3>(xyz != nullptr ? xyz : "");
    if (!v)
      return R::failure(at + ": <axis xyz> " + quote(xyz != nullptr ? xyz : "") +
                        " is not three finite numbers");
    const Eigen::Vector3d a((*v)[0], (*v)[1], (*v)[2]);
    const double n = a.norm();
    if (!(n > 1e-12) || !std::isfinite(n)) {
      return R::failure(at + ": <axis xyz> " + quote(xyz) + " is zero");
    }
    rj.axis = a / n;
  }
  const XMLElement* lim = j->FirstChildElement("limit");
  const auto attr = [&](const char* key, double fallback, bool required,
                        double& value) -> std::string {
    const char* t = lim != nullptr ? lim->Attribute(key) : nullptr;
    if (t == nullptr) {
      if (required) return at + ": <limit> needs '" + key + "'";
      value = fallback;
      return {};
    }
    const auto v = numbers<1>(t);
    if (!v) return at + ": <limit " + key + "> " + quote(t) + " is not a finite number";
    value = (*v)[0];
    return {};
  };
  if (info.type == "revolute") {
    if (lim == nullptr) return R::failure(at + ": a revolute joint needs a <limit>");
    for (const auto& [key, slot, fallback, required] :
         {std::tuple<const char*, double*, double, bool>{"lower", &rj.limits.lower, 0.0, false},
          {"upper", &rj.limits.upper, 0.0, false},
          {"velocity", &rj.limits.max_speed, 0.0, true}}) {
      if (auto e = attr(key, fallback, required, *slot); !e.empty()) return R::failure(e);
    }
    if (rj.limits.lower > rj.limits.upper) {
      std::ostringstream os;
      os.precision(17);
      os << at << ": <limit> lower " << rj.limits.lower << " above upper " << rj.limits.upper;
      return R::failure(os.str());
    }
  } else {
    rj.limits.lower = -inf;
    rj.limits.upper = inf;
    if (auto e = attr("velocity", inf, false, rj.limits.max_speed); !e.empty()) {
      return R::failure(e);
    }
  }
  if (!(rj.limits.max_speed > 0)) {
    std::ostringstream os;
    os.precision(17);
    os << at << ": <limit velocity> must be > 0, got " << rj.limits.max_speed;
    return R::failure(os.str());
  }
  joints.push_back(std::move(rj));
  return std::nullopt;
}

}  // namespace

Result<UrdfChain> parse_urdf(std::string_view text, std::string_view source,
                             const UrdfOptions& options) {
  const std::string src(source);
  if (text.size() > kMaxTextFileBytes) return R::failure(src + ": file too large");
  tinyxml2::XMLDocument doc;
  if (doc.Parse(text.data(), text.size()) != tinyxml2::XML_SUCCESS) {
    const char* why = doc.ErrorStr();
    return R::failure(src + ": not valid XML (" + std::string(why != nullptr ? why : "?") + ")");
  }
  const XMLElement* robot = doc.FirstChildElement("robot");
  if (robot == nullptr) {
    const XMLElement* root = doc.FirstChildElement();
    return R::failure(src + ": no <robot> element (first element " +
                      (root != nullptr ? "<" + std::string(root->Name()) + ">" : "none") + ")");
  }
  UrdfChain out;
  out.robot_name = robot->Attribute("name") != nullptr ? robot->Attribute("name") : "";

  JointGraph g;
  if (auto e = read_graph(robot, src, g)) return std::move(*e);
  std::string base, tip;
  if (auto e = chain_ends(src, options, g, base, tip)) return std::move(*e);
  const auto& by_child = g.by_child;
  // Walk up from the tip to the base.
  std::vector<const JointInfo*> path;
  std::vector<std::string> names{tip};
  std::set<std::string> seen{tip};
  for (std::string l = tip; l != base;) {
    const auto it = by_child.find(l);
    if (it == by_child.end()) {
      return R::failure(src + ": tip link " + quote(tip) + " is not below base link " +
                        quote(base));
    }
    path.push_back(&it->second);
    l = it->second.parent;
    if (!seen.insert(l).second) return R::failure(src + ": the joints form a cycle at " + quote(l));
    names.push_back(l);
  }
  out.links.assign(names.rbegin(), names.rend());

  std::vector<RevoluteJoint<double>> joints;
  Pose3d pending = Pose3d::Identity();
  for (auto it = path.rbegin(); it != path.rend(); ++it) {
    if (auto e = chain_joint(**it, src, pending, joints)) return std::move(*e);
  }
  if (joints.empty()) {
    return R::failure(src + ": no revolute or continuous joint between " + quote(base) + " and " +
                      quote(tip));
  }
  try {
    out.chain = SerialChain<double>(std::move(joints), pending, base, tip);
  } catch (const Error& e) {
    return R::failure(src + ": " + e.what());
  }
  return R::success(std::move(out));
}

Result<UrdfChain> read_urdf(const std::string& path, const UrdfOptions& options) {
  auto text = read_text_file(path);
  if (!text) return R::failure(text.error());
  return parse_urdf(text.value(), path, options);
}

}  // namespace scrubplan::io
