#include "toa_imu_localization/ros/param_reader.h"

#include <cmath>
#include <sstream>

namespace til {
namespace ros_layer {

namespace {
const char* typeName(XmlRpc::XmlRpcValue::Type t) {
  switch (t) {
    case XmlRpc::XmlRpcValue::TypeBoolean: return "bool";
    case XmlRpc::XmlRpcValue::TypeInt: return "int";
    case XmlRpc::XmlRpcValue::TypeDouble: return "double";
    case XmlRpc::XmlRpcValue::TypeString: return "string";
    case XmlRpc::XmlRpcValue::TypeArray: return "list";
    case XmlRpc::XmlRpcValue::TypeStruct: return "dict";
    default: return "other";
  }
}
bool asDouble(XmlRpc::XmlRpcValue& v, double* d) {
  if (v.getType() == XmlRpc::XmlRpcValue::TypeDouble) return *d = double(v), true;
  if (v.getType() == XmlRpc::XmlRpcValue::TypeInt) return *d = int(v), true;
  return false;
}
}  // namespace

void ParamReader::read(const ParamTable& t) {
  for (const auto& kv : t.fields()) {
    const std::string& key = kv.first;
    std::visit(
        [&](auto&& f) {
          using F = std::decay_t<decltype(f)>;
          if constexpr (std::is_same_v<F, Vec3*>) {
            std::vector<double> x{f->x(), f->y(), f->z()};
            getFixed(key, &x, 3);
            *f = Vec3(x[0], x[1], x[2]);
          } else if constexpr (std::is_same_v<F, std::uint64_t*>) {
            int v = int(*f);
            get(key, &v);
            if (v < 0) problem(key + ": must be >= 0");
            else *f = std::uint64_t(v);
          } else if constexpr (std::is_same_v<F, ParamTable::Number>) {
            double v = f.get();
            get(key, &v);
            f.set(v);
          } else {
            get(key, f);
          }
        },
        kv.second);
  }
}

bool ParamReader::fetch(const std::string& key, XmlRpc::XmlRpcValue* v) {
  asked_.insert(key);
  if (!nh_.hasParam(key)) return false;
  return nh_.getParam(key, *v);
}

void ParamReader::get(const std::string& key, double* out) {
  XmlRpc::XmlRpcValue v;
  if (!fetch(key, &v)) return;
  double d;
  if (!asDouble(v, &d)) return problem(key + ": expected a number, got a " + typeName(v.getType()));
  if (!std::isfinite(d)) return problem(key + ": must be finite");
  *out = d;
}

// A scalar of exactly one XmlRpc type (int, bool, string): anything else is a problem naming what was given.
template <class T>
static bool typed(ParamReader& r, XmlRpc::XmlRpcValue& v, XmlRpc::XmlRpcValue::Type want, const std::string& key,
                  const char* expected, T* out) {
  if (v.getType() != want) return r.problem(key + ": expected " + expected + ", got a " + typeName(v.getType())), false;
  *out = static_cast<T>(v);
  return true;
}

void ParamReader::get(const std::string& key, int* out) {
  XmlRpc::XmlRpcValue v;
  if (fetch(key, &v)) typed(*this, v, XmlRpc::XmlRpcValue::TypeInt, key, "an integer", out);
}

void ParamReader::get(const std::string& key, bool* out) {
  XmlRpc::XmlRpcValue v;
  if (fetch(key, &v)) typed(*this, v, XmlRpc::XmlRpcValue::TypeBoolean, key, "true/false", out);
}

void ParamReader::get(const std::string& key, std::string* out) {
  XmlRpc::XmlRpcValue v;
  if (fetch(key, &v)) typed(*this, v, XmlRpc::XmlRpcValue::TypeString, key, "a string", out);
}

// A list whose every element converts (convert(element, &value) false: the element's problem).
template <class T, class Convert>
static void list(ParamReader& r, XmlRpc::XmlRpcValue& v, const std::string& key, const char* what, const char* each,
                 Convert convert, std::vector<T>* out) {
  if (v.getType() != XmlRpc::XmlRpcValue::TypeArray)
    return r.problem(key + ": expected a list of " + what + ", got a " + typeName(v.getType()));
  std::vector<T> x(size_t(v.size()));
  for (int i = 0; i < v.size(); ++i)
    if (!convert(v[i], &x[size_t(i)])) return r.problem(key + ": element " + std::to_string(i) + " is not " + each);
  *out = x;
}

void ParamReader::get(const std::string& key, std::vector<double>* out) {
  XmlRpc::XmlRpcValue v;
  if (!fetch(key, &v)) return;
  list(*this, v, key, "numbers", "a finite number", [](XmlRpc::XmlRpcValue& e, double* d) { return asDouble(e, d) && std::isfinite(*d); }, out);
}

void ParamReader::get(const std::string& key, std::vector<int>* out) {
  XmlRpc::XmlRpcValue v;
  if (!fetch(key, &v)) return;
  list(*this, v, key, "integers", "an integer", [](XmlRpc::XmlRpcValue& e, int* i) {
    return e.getType() == XmlRpc::XmlRpcValue::TypeInt && (*i = int(e), true);
  }, out);
}

void ParamReader::getFixed(const std::string& key, std::vector<double>* out, size_t n) {
  std::vector<double> r = *out;
  const size_t before = problems_.size();
  get(key, &r);
  if (problems_.size() != before) return;
  if (r.size() != n) return problem(key + ": expected " + std::to_string(n) + " numbers, got " + std::to_string(r.size()));
  *out = r;
}

void ParamReader::checkUnknown() {
  std::vector<std::string> names;
  nh_.getParamNames(names);
  const std::string ns = nh_.getNamespace() == "/" ? "/" : nh_.getNamespace() + "/";
  std::set<std::string> seen;
  for (const auto& n : names) {
    if (n.compare(0, ns.size(), ns) != 0) continue;
    std::string rest = n.substr(ns.size());
    // Nested dictionaries: only the top-level key matters.
    const auto slash = rest.find('/');
    if (slash != std::string::npos) rest = rest.substr(0, slash);
    if (rest.empty() || seen.count(rest) || asked_.count(rest)) continue;
    // A settings file shared with scripts/offline_run --config (config/util_uwb.yaml) keeps offline_run's own keys
    // under offline_run: they are not the node's.
    if (rest == "offline_run") continue;
    seen.insert(rest);
    problem(rest + ": unknown parameter (misspelt?)");
  }
}

std::string ParamReader::report() const {
  std::ostringstream os;
  os << problems_.size() << " bad parameter(s) under " << nh_.getNamespace() << ":";
  for (const auto& p : problems_) os << "\n  - " << p;
  return os.str();
}

}  // namespace ros_layer
}  // namespace til
