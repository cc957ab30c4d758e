#pragma once
// Typed access to the keys of grain's JSON records (records.cc, summaries.cc; not part of
// formats' interface): every failure is a UserError naming the file and the key path.
#include <cstdint>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/error.h"
#include "formats/atomic_file.h"
#include "formats/records.h"

namespace grain::record_json {

using json = nlohmann::ordered_json;

// Typed access to a record's keys: every failure names the file and the key path.
class Reader {
 public:
  Reader(const json& value, std::string file, std::string path)
      : value_(value), file_(std::move(file)), path_(std::move(path)) {}

  Reader At(const std::string& key) const {
    if (!value_.is_object()) Fail("an object");
    if (!value_.contains(key)) {
      throw UserError(file_ + ": key '" + Join(key) +
                      "' is missing (the file is not a record grain writes, or an older one)");
    }
    return Reader(value_.at(key), file_, Join(key));
  }
  bool Has(const std::string& key) const { return value_.is_object() && value_.contains(key); }
  std::string String() const {
    if (!value_.is_string()) Fail("a string");
    return value_.get<std::string>();
  }
  std::string StringOr(const std::string& key, const std::string& otherwise) const {
    return Has(key) ? At(key).String() : otherwise;
  }
  double Number() const {
    if (!value_.is_number()) Fail("a number");
    return value_.get<double>();
  }
  int Int() const {
    if (!value_.is_number_integer()) Fail("an integer");
    return value_.get<int>();
  }
  int IntOr(const std::string& key, int otherwise) const { return Has(key) ? At(key).Int() : otherwise; }
  std::vector<Reader> Items() const {
    if (!value_.is_array()) Fail("an array");
    std::vector<Reader> out;
    for (size_t k = 0; k < value_.size(); ++k)
      out.emplace_back(value_[k], file_, path_ + "[" + std::to_string(k) + "]");
    return out;
  }
  std::vector<std::string> Strings() const {
    std::vector<std::string> out;
    for (const Reader& item : Items()) out.push_back(item.String());
    return out;
  }
  // A number that may be null (NaN), a count, a seed, and an array of numbers or nulls.
  double NumberOrNull() const { return value_.is_null() ? std::numeric_limits<double>::quiet_NaN() : Number(); }
  long long Long() const {
    if (!value_.is_number_integer()) Fail("an integer");
    return value_.get<long long>();
  }
  uint64_t Unsigned() const {
    if (!value_.is_number_unsigned()) Fail("an integer of at least 0");
    return value_.get<uint64_t>();
  }
  std::vector<double> Numbers() const {
    std::vector<double> out;
    for (const Reader& item : Items()) out.push_back(item.NumberOrNull());
    return out;
  }
  // The keys of an object, in the order written.
  std::vector<std::string> Keys() const {
    if (!value_.is_object()) Fail("an object");
    std::vector<std::string> out;
    for (const auto& [key, unused] : value_.items()) out.push_back(key);
    return out;
  }
  const json& value() const { return value_; }
  // Throws the UserError naming the file and this key: it "must be `expected`".
  [[noreturn]] void Fail(const std::string& expected) const {
    throw UserError(file_ + ": key '" + (path_.empty() ? std::string("(top level)") : path_) + "' must be " + expected +
                    ", not " + value_.dump().substr(0, 60));
  }

 private:
  std::string Join(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }

  const json& value_;
  std::string file_, path_;
};

// The JSON of `file`; a UserError naming it (and `what` it should be) when it is missing or
// not JSON.
inline json ParseFile(const std::string& file, const std::string& what) {
  RequireReadableFile(file, what);
  try {
    return json::parse(ReadWholeFile(file));
  } catch (const json::exception& e) {
    throw UserError(file + ": not valid JSON (" + what + "): " + e.what());
  }
}

// Provenance as written (keys in alphabetical order once dumped through nlohmann::json) and
// as read (absent keys empty); a summary's header (records.cc).
json ProvenanceObject(const Provenance& provenance);
Provenance ProvenanceOf(const Reader& r);
SummaryHeader HeaderOf(const Reader& r, const std::string& summary_path);

}  // namespace grain::record_json
