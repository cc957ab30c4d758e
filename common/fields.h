#pragma once
// How option structs describe their fields, once, for every reader, writer and check.
//
// An options struct (CONTRIBUTING.md, habit 2) has in-class defaults, `bool IsValid(std::string* why)`
// and a static member template listing its fields:
//
//   template <class Self, class Visitor>
//   static void Fields(Self& self, Visitor& v) {
//     v.Field("blur", self.blur, "final blur radius (m)", Bounds::Positive());
//     v.Section("sinkhorn", self.sinkhorn, "Sinkhorn divergence");  // nested options
//   }
//
// The YAML reader and writer (runner/config.h) and FieldsValid below are visitors, so the
// schema, its documentation and its ranges live in one place: the struct. So does whether a
// field enters the address of the jobs it configures (Hash below, HashedConfigText in
// runner/pipeline/config.h):
//
//     v.Field("checkpoint_every", self.checkpoint_every, "...", Bounds::AtLeast(0) | Hash::Never());
//     v.Field("noise_target", self.noise_target, "...", Hash::OmitWhen(self.noise_target == defaults.noise_target));
//
// A closed vocabulary is an enum, bound by name. Its names are declared once, beside it:
//
//   enum class Loss { kGranular, kGranularRigid };
//   template <>
//   struct EnumNames<Loss> {
//     static constexpr std::pair<Loss, const char*> kNames[] = {{Loss::kGranular, "granular"}, ...};
//   };
//
// and a field of that type reads and writes those names; a name not in the list is an
// error that lists the valid ones (EnumChoices).
#include <cmath>
#include <limits>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

namespace grain {

template <class E>
struct EnumNames;  // specialised for each enum bound as a field: kNames, (value, name) pairs

// The name of `value` ("?" for a value without one).
template <class E>
std::string ToString(E value) {
  for (const auto& [v, name] : EnumNames<E>::kNames) {
    if (v == value) return name;
  }
  return "?";
}

// The value named `text`; false (and *value unchanged) when no value has that name.
template <class E>
bool EnumFromString(const std::string& text, E* value) {
  for (const auto& [v, name] : EnumNames<E>::kNames) {
    if (text == name) {
      *value = v;
      return true;
    }
  }
  return false;
}

// The valid names as a phrase: "a or b", "a, b or c".
template <class E>
std::string EnumChoices() {
  std::string out;
  const size_t n = std::size(EnumNames<E>::kNames);
  for (size_t i = 0; i < n; ++i) {
    out += (i == 0 ? "" : i + 1 == n ? " or " : ", ") + std::string(EnumNames<E>::kNames[i].second);
  }
  return out;
}

// How a field enters the address of a job it configures (the hashed text of its section).
// Always, by default. Never: it cannot change a result (how often a state is saved, how a
// model is rolled out, which the rollouts' own jobs hash). OmitWhen(condition): left out
// while it changes nothing, at its default or while the option it qualifies is off, so that
// a new option leaves the addresses of the configs from before it where they were. The
// condition is computed in Fields from the field's own struct.
struct Hash {
  bool omit = false;
  static Hash Always() { return {}; }
  static Hash Never() { return {true}; }
  static Hash OmitWhen(bool condition) { return {condition}; }
};

// The valid values of a numeric field, and its Hash.
struct Bounds {
  Bounds() = default;
  Bounds(Hash policy) : hash(policy) {}  // NOLINT(google-explicit-constructor): any bounds, this Hash

  double min = -std::numeric_limits<double>::infinity();
  double max = std::numeric_limits<double>::infinity();
  bool min_open = false;        // min itself is not valid
  bool max_open = false;        // max itself is not valid
  std::vector<double> choices;  // when not empty, the only valid values
  Hash hash;                    // how the field enters a job's address

  bool Contains(double value) const;  // false for NaN and infinities
  // A phrase that completes "must be ...": "> 0", "in (0, 1)", "one of 1, 2".
  std::string Describe() const;

  static Bounds Any() { return {}; }
  static Bounds Positive() { return Make(0, kInf, true, false); }
  static Bounds AtLeast(double low) { return Make(low, kInf, false, false); }
  static Bounds Closed(double low, double high) { return Make(low, high, false, false); }
  static Bounds Open(double low, double high) { return Make(low, high, true, true); }
  static Bounds OneOf(std::vector<double> values) {
    Bounds bounds;
    bounds.choices = std::move(values);
    return bounds;
  }

 private:
  static constexpr double kInf = std::numeric_limits<double>::infinity();
  static Bounds Make(double low, double high, bool low_open, bool high_open) {
    Bounds bounds;
    bounds.min = low, bounds.max = high, bounds.min_open = low_open, bounds.max_open = high_open;
    return bounds;
  }
};

// The bounds with `policy` as their Hash: Bounds::AtLeast(0) | Hash::Never().
inline Bounds operator|(Bounds bounds, Hash policy) {
  bounds.hash = policy;
  return bounds;
}

// Formats a number the way it reads back exactly (shortest round-trip form).
std::string FormatNumber(double value);

namespace fields_internal {

// Visitor that checks bounds and nested IsValid, keeping the first failure.
class BoundsChecker {
 public:
  template <class T>
  void Field(const char* key, const T& value, const char* /*doc*/, const Bounds& bounds = Bounds::Any()) {
    if constexpr (std::is_arithmetic_v<T> && !std::is_same_v<T, bool>) {
      if (!ok_ || bounds.Contains(static_cast<double>(value))) return;
      ok_ = false;
      why_ = std::string(key) + " must be " + bounds.Describe() + " (got " + FormatNumber(static_cast<double>(value)) +
             ")";
    }
  }
  template <class S>
  void Section(const char* key, const S& section, const char* /*doc*/) {
    if (!ok_) return;
    std::string inner;
    if (!section.IsValid(&inner)) {
      ok_ = false;
      why_ = std::string(key) + "." + inner;
    }
  }
  bool ok() const { return ok_; }
  const std::string& why() const { return why_; }

 private:
  bool ok_ = true;
  std::string why_;
};

}  // namespace fields_internal

// True when every field of `options` is inside its bounds and every nested section is
// valid; otherwise *why (if given) says which key, its bounds and its value.
template <class Options>
bool FieldsValid(const Options& options, std::string* why) {
  fields_internal::BoundsChecker checker;
  Options::Fields(options, checker);
  if (!checker.ok() && why != nullptr) *why = checker.why();
  return checker.ok();
}

}  // namespace grain
