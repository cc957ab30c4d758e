#include "formats/benchmark_results.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "formats/json_reader.h"

namespace grain {
namespace {

namespace fs = std::filesystem;

double NanosecondsPer(const std::string& unit, const record_json::Reader& where) {
  if (unit == "ns") return 1;
  if (unit == "us") return 1e3;
  if (unit == "ms") return 1e6;
  if (unit == "s") return 1e9;
  where.Fail("a time unit: ns, us, ms or s");
}

void AddOnce(std::vector<std::string>* list, const std::string& value) {
  if (!value.empty() && std::find(list->begin(), list->end(), value) == list->end()) list->push_back(value);
}

void ReadFile(const std::string& file, BenchmarkResults* out) {
  const record_json::json root = record_json::ParseFile(file, "Google Benchmark's JSON output");
  const record_json::Reader r(root, file, "");
  if (!r.Has("benchmarks")) {
    throw UserError(file +
                    ": not Google Benchmark's JSON output (no 'benchmarks' key; write it with "
                    "--benchmark_out=FILE --benchmark_out_format=json)");
  }
  if (r.Has("context")) {
    const record_json::Reader context = r.At("context");
    AddOnce(&out->hosts, context.StringOr("host_name", ""));
    AddOnce(&out->executables, context.StringOr("executable", ""));
  }
  int repetitions = 0, aggregates = 0;
  for (const record_json::Reader& b : r.At("benchmarks").Items()) {
    const std::string type = b.StringOr("run_type", "iteration");
    if (type == "aggregate") {
      ++aggregates;
      continue;
    }
    if (type != "iteration") b.At("run_type").Fail("\"iteration\" or \"aggregate\"");
    const std::string name = b.Has("run_name") ? b.At("run_name").String() : b.At("name").String();
    if (name.empty()) b.At(b.Has("run_name") ? "run_name" : "name").Fail("a benchmark's name, not empty");
    BenchmarkSeries& s = out->series[name];
    // One name, one benchmark: two families (two registrations) of one name would pool
    // their repetitions into one sample.
    if (b.Has("family_index")) {
      const long long family = b.At("family_index").Long();
      if (s.family >= 0 && s.family != family) {
        throw UserError(file + ": benchmark '" + name + "' is the name of two benchmarks (family_index " +
                        std::to_string(s.family) + " and " + std::to_string(family) +
                        "): their repetitions would be pooled as one sample; give each its own name");
      }
      s.family = family;
    }
    // A number, not necessarily an integer: a benchmark's own counter named "threads" comes
    // after the key of Google Benchmark in the same object, as 1.0, and JSON keeps the last.
    int threads = 1;
    if (b.Has("threads")) {
      const double value = b.At("threads").Number();
      if (!(value >= 1 && value == std::floor(value) && value < 1e6)) b.At("threads").Fail("a thread count");
      threads = static_cast<int>(value);
    }
    if (!s.real_ns.empty() || !s.error.empty()) {
      if (threads != s.threads) {
        throw UserError(file + ": benchmark '" + name + "' ran on " + std::to_string(threads) +
                        " threads here and on " + std::to_string(s.threads) + " in another repetition");
      }
    }
    s.threads = threads;
    ++repetitions;
    if (b.Has("error_occurred") && b.At("error_occurred").value().is_boolean() &&
        b.At("error_occurred").value().get<bool>()) {
      s.error = b.StringOr("error_message", "an error");
      continue;
    }
    // Google Benchmark writes both for every run: a unit taken on trust would scale a
    // sample by 1,000 without a word.
    const double scale = NanosecondsPer(b.At("time_unit").String(), b.At("time_unit"));
    if (b.At("iterations").Long() < 1)
      b.At("iterations").Fail("a count of at least 1 (a run of no iterations has no time)");
    const double real = b.At("real_time").Number() * scale, cpu = b.At("cpu_time").Number() * scale;
    if (!(std::isfinite(real) && real > 0 && std::isfinite(cpu) && cpu >= 0)) {
      b.At("real_time").Fail("a time above 0 (with cpu_time at least 0)");
    }
    s.real_ns.push_back(real);
    s.cpu_ns.push_back(cpu);
    s.label = b.StringOr("label", s.label);
  }
  if (repetitions == 0 && aggregates > 0) {
    throw UserError(file +
                    ": holds aggregates only (mean, median, stddev): run the benchmarks without "
                    "--benchmark_report_aggregates_only, so that every repetition is kept to compare");
  }
  if (repetitions == 0) {
    throw UserError(file + ": holds no benchmark runs (did --benchmark_filter match none?)");
  }
  out->files.push_back(file);
}

}  // namespace

bool IsBenchmarkOutput(const std::string& path) {
  std::error_code error;
  if (fs::is_regular_file(path, error)) return fs::path(path).extension() == ".json";
  if (!fs::is_directory(path, error) || fs::exists(fs::path(path) / "run.json", error)) return false;
  // A folder of other JSON (a store's job, say) is neither: it is then read as a study, and
  // refused as one.
  for (const auto& entry : fs::directory_iterator(path, error)) {
    if (!entry.is_regular_file(error) || entry.path().extension() != ".json") continue;
    const record_json::json root = record_json::json::parse(ReadWholeFile(entry.path().string()), nullptr, false);
    if (root.is_object() && root.contains("benchmarks")) return true;
  }
  return false;
}

BenchmarkResults ReadBenchmarkResults(const std::string& path) {
  BenchmarkResults out;
  out.path = path;
  std::error_code error;
  std::vector<std::string> files;
  if (fs::is_directory(path, error)) {
    for (const auto& entry : fs::directory_iterator(path, error)) {
      std::error_code unreadable;
      if (entry.path().extension() == ".json" && entry.is_regular_file(unreadable)) {
        files.push_back(entry.path().string());
      }
    }
    std::sort(files.begin(), files.end());
    if (files.empty()) {
      throw UserError(path +
                      ": a folder without .json files (give Google Benchmark's JSON output, a folder of "
                      "it, or a study folder)");
    }
  } else {
    files.push_back(path);
  }
  for (const std::string& file : files) ReadFile(file, &out);
  return out;
}

}  // namespace grain
