#include "formats/dataset.h"

#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <sstream>
#include <thread>

#include <hdf5.h>
#include <nlohmann/json.hpp>
#include <sys/wait.h>

#include "common/error.h"
#include "common/fields.h"
#include "common/memory.h"
#include "formats/atomic_file.h"

namespace grain {
namespace {

// Closes an HDF5 handle on scope exit.
class Handle {
 public:
  Handle(hid_t id, herr_t (*close)(hid_t)) : id_(id), close_(close) {}
  ~Handle() {
    if (id_ >= 0) close_(id_);
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  hid_t get() const { return id_; }
  bool ok() const { return id_ >= 0; }
  // Closes now and returns the library's result (a failed flush shows here).
  herr_t Close() {
    const herr_t result = id_ >= 0 ? close_(id_) : 0;
    id_ = -1;
    return result;
  }

 private:
  hid_t id_;
  herr_t (*close_)(hid_t);
};

// HDF5 prints its whole error stack to stderr on every failure (14 lines for a truncated
// file); grain reports one line naming the file, with the library's innermost reason.
// Called on every read and write: a thread-safe HDF5 keeps this setting per thread, and
// the executor's jobs run on threads of their own.
void SilenceHdf5() { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); }

// The innermost description on HDF5's error stack (what it found wrong), or "" when none.
std::string Hdf5Reason() {
  std::string reason;
  H5Ewalk2(
      H5E_DEFAULT, H5E_WALK_UPWARD,
      [](unsigned n, const H5E_error2_t* error, void* data) -> herr_t {
        if (n == 0 && error->desc != nullptr) *static_cast<std::string*>(data) = error->desc;
        return 0;
      },
      &reason);
  H5Eclear2(H5E_DEFAULT);
  // A failed system call's description lists its arguments; its message is what counts.
  const size_t message = reason.find("error message = '");
  if (message != std::string::npos) {
    const size_t start = message + 17, end = reason.find('\'', start);
    reason = reason.substr(start, end == std::string::npos ? std::string::npos : end - start);
  }
  return reason.empty() ? "" : " (HDF5: " + reason + ")";
}

// Every use of the HDF5 library holds this lock: the library serialises its calls anyway
// (a thread-safe build has one global lock), and ProbeSplit forks only while no other
// thread is inside it (a child that inherited the library's lock held would wait forever).
std::mutex& Hdf5Lock() {
  static std::mutex lock;
  return lock;
}

std::string GroupName(size_t index) {
  char name[24];
  std::snprintf(name, sizeof(name), "%05zu", index);
  return name;
}

void WriteArray(hid_t group, const char* name, hid_t type, const std::vector<hsize_t>& dims, const void* data,
                const std::string& path) {
  Handle space(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr), H5Sclose);
  // No modification times in the object headers: the same data give the same bytes.
  Handle properties(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
  H5Pset_obj_track_times(properties.get(), 0);
  Handle dataset(H5Dcreate2(group, name, type, space.get(), H5P_DEFAULT, properties.get(), H5P_DEFAULT), H5Dclose);
  if (!dataset.ok() || H5Dwrite(dataset.get(), type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) < 0) {
    throw UserError(path + ": cannot write dataset " + name + Hdf5Reason());
  }
}

// Reads a dataset of `rank` dimensions as `type`; returns its dims.
template <class T>
std::vector<hsize_t> ReadArray(hid_t group, const std::string& name, hid_t type, int rank, std::vector<T>* out,
                               const std::string& where) {
  if (H5Lexists(group, name.c_str(), H5P_DEFAULT) <= 0) throw UserError(where + ": no dataset '" + name + "'");
  Handle dataset(H5Dopen2(group, name.c_str(), H5P_DEFAULT), H5Dclose);
  if (!dataset.ok()) throw UserError(where + ": cannot open dataset '" + name + "'" + Hdf5Reason());
  Handle space(H5Dget_space(dataset.get()), H5Sclose);
  if (!space.ok() || H5Sget_simple_extent_ndims(space.get()) != rank) {
    throw UserError(where + ": dataset '" + name + "' should have " + std::to_string(rank) + " dimensions");
  }
  std::vector<hsize_t> dims(rank);
  H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr);
  // The element count, checked before anything is allocated: the shape is the file's word.
  double count = 1;
  for (hsize_t d : dims) count *= static_cast<double>(d);
  const double bytes = count * sizeof(T);
  CheckFitsInMemory(bytes, where + ": dataset '" + name + "' (" + FormatNumber(count) + " values)");
  // A dataset stored without filters holds its bytes in the file: fewer means it was cut
  // short or never written (HDF5 would fill the rest in silently).
  Handle creation(H5Dget_create_plist(dataset.get()), H5Pclose);
  Handle stored_type(H5Dget_type(dataset.get()), H5Tclose);
  if (!creation.ok() || !stored_type.ok()) {
    throw UserError(where + ": dataset '" + name + "' is unreadable" + Hdf5Reason());
  }
  // HDF5 converts between any numeric types, a float 0.7 to an integer 0: an integer is read
  // only from integers.
  if (H5Tget_class(type) == H5T_INTEGER && H5Tget_class(stored_type.get()) != H5T_INTEGER) {
    throw UserError(where + ": dataset '" + name + "' must hold integers (it holds another type)");
  }
  if (H5Pget_nfilters(creation.get()) == 0 && static_cast<double>(H5Dget_storage_size(dataset.get())) <
                                                  count * static_cast<double>(H5Tget_size(stored_type.get()))) {
    throw UserError(where + ": dataset '" + name + "' holds fewer bytes than its shape needs (cut short or unwritten)");
  }
  out->resize(static_cast<size_t>(count));
  if (count > 0 && H5Dread(dataset.get(), type, H5S_ALL, H5S_ALL, H5P_DEFAULT, out->data()) < 0) {
    throw UserError(where + ": cannot read dataset '" + name + "'" + Hdf5Reason());
  }
  return dims;
}

}  // namespace

void WriteSplit(const std::string& path, const std::vector<Trajectory>& trajectories) {
  const std::lock_guard<std::mutex> lock(Hdf5Lock());
  SilenceHdf5();
  // The file is built in memory (HDF5's core driver without a backing store) and written by
  // grain's atomic writer: HDF5 never writes to the disk itself, so a write that fails (a
  // full disk, a file-size limit) fails in one place, named, with nothing left open in the
  // library (a file whose close failed to flush stayed open in it, and its flush at exit
  // crashed the process) and no temporary file left behind.
  std::string image;
  {
    Handle access(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
    if (!access.ok() || H5Pset_fapl_core(access.get(), 1 << 20, 0) < 0) {
      throw UserError(path + ": cannot set up the HDF5 file in memory" + Hdf5Reason());
    }
    Handle file(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, access.get()), H5Fclose);
    if (!file.ok()) throw UserError(path + ": cannot create the HDF5 file" + Hdf5Reason());
    for (size_t index = 0; index < trajectories.size(); ++index) {
      const Trajectory& trajectory = trajectories[index];
      const size_t frames = trajectory.position.size();
      const size_t particles = trajectory.particle_type.size();
      GRAIN_CHECK(trajectory.cup_pose.size() == frames);
      Handle group_properties(H5Pcreate(H5P_GROUP_CREATE), H5Pclose);
      H5Pset_obj_track_times(group_properties.get(), 0);
      Handle group(H5Gcreate2(file.get(), GroupName(index).c_str(), H5P_DEFAULT, group_properties.get(), H5P_DEFAULT),
                   H5Gclose);
      std::vector<float> position(frames * particles * 3);
      for (size_t t = 0; t < frames; ++t) {
        GRAIN_CHECK(static_cast<size_t>(trajectory.position[t].rows()) == particles);
        std::copy(trajectory.position[t].data(), trajectory.position[t].data() + particles * 3,
                  position.begin() + static_cast<std::ptrdiff_t>(t * particles * 3));
      }
      WriteArray(group.get(), "position", H5T_NATIVE_FLOAT, {frames, particles, 3}, position.data(), path);
      WriteArray(group.get(), "particle_type", H5T_NATIVE_INT, {particles}, trajectory.particle_type.data(), path);
      WriteArray(group.get(), "cup_pose", H5T_NATIVE_FLOAT, {frames, 2}, trajectory.cup_pose.data(), path);
    }
    if (H5Fflush(file.get(), H5F_SCOPE_GLOBAL) < 0) {
      throw UserError(path + ": cannot finish the HDF5 file" + Hdf5Reason());
    }
    const ssize_t size = H5Fget_file_image(file.get(), nullptr, 0);
    if (size < 0) throw UserError(path + ": cannot finish the HDF5 file" + Hdf5Reason());
    image.resize(static_cast<size_t>(size));
    if (H5Fget_file_image(file.get(), image.data(), image.size()) != size) {
      throw UserError(path + ": cannot finish the HDF5 file" + Hdf5Reason());
    }
    if (file.Close() < 0) throw UserError(path + ": cannot finish the HDF5 file" + Hdf5Reason());
  }
  WriteFileAtomically(path, image);
}

namespace {

// 0 (sand) or 1 (rigid), and some sand: a trajectory of the cup alone trains to a loss of 0.
void RequireParticleTypes(const std::vector<int>& types, const std::string& where) {
  for (size_t i = 0; i < types.size(); ++i) {
    if (types[i] != 0 && types[i] != 1) {
      throw UserError(where + ": particle_type[" + std::to_string(i) + "] is " + std::to_string(types[i]) +
                      "; valid: 0 (sand) or 1 (rigid)");
    }
  }
  if (std::find(types.begin(), types.end(), 0) == types.end()) {
    throw UserError(where + ": particle_type holds no sand (0): every one of its " + std::to_string(types.size()) +
                    " particles is rigid");
  }
}

// The cup's pose per frame: a rotation about X in radians (within a turn either way) and a
// translation, both finite.
void RequireCupPoses(const std::vector<float>& pose, const std::string& where) {
  constexpr double kTurn = 6.283185307179586;
  for (size_t k = 0; k < pose.size(); ++k) {
    const bool rotation = k % 2 == 0;
    if (std::isfinite(pose[k]) && (!rotation || std::abs(pose[k]) <= kTurn)) continue;
    throw UserError(where + ": cup_pose[" + std::to_string(k / 2) + "][" + std::to_string(k % 2) + "] (" +
                    (rotation ? "rotation" : "translation") + ") is " + FormatNumber(pose[k]) +
                    "; valid: " + (rotation ? "a finite angle from -2 pi to 2 pi rad" : "a finite number of metres"));
  }
}

// A split's groups are 00000, 00001, ... without gaps; anything else at the top (another
// naming, a gap) would be left unread without a word.
void RequireOnlyTrajectoryGroups(hid_t file, size_t read, const std::string& path) {
  H5G_info_t info;
  if (H5Gget_info(file, &info) < 0 || info.nlinks == read) return;
  std::string other;
  for (hsize_t i = 0; i < info.nlinks && other.empty(); ++i) {
    char name[64] = {};
    if (H5Lget_name_by_idx(file, ".", H5_INDEX_NAME, H5_ITER_INC, i, name, sizeof(name), H5P_DEFAULT) < 0) break;
    bool ours = false;
    for (size_t k = 0; k < read && !ours; ++k) ours = GroupName(k) == name;
    if (!ours) other = name;
  }
  throw UserError(path + ": holds " + std::to_string(info.nlinks) + " entries at the top but " + std::to_string(read) +
                  " trajectory groups read (" + (other.empty() ? "?" : "'" + other + "'") +
                  " is not one: the groups are named 00000, 00001, ... in order, without gaps)");
}

std::vector<Trajectory> ReadSplitInProcess(const std::string& path) {
  RequireReadableFile(path, "a dataset split (HDF5)");
  SilenceHdf5();
  if (H5Fis_hdf5(path.c_str()) <= 0) throw UserError(path + ": not an HDF5 file" + Hdf5Reason());
  Handle file(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  if (!file.ok()) throw UserError(path + ": cannot open the HDF5 file" + Hdf5Reason());
  std::vector<Trajectory> trajectories;
  for (size_t index = 0;; ++index) {
    const std::string name = GroupName(index);
    if (H5Lexists(file.get(), name.c_str(), H5P_DEFAULT) <= 0) break;
    Handle group(H5Gopen2(file.get(), name.c_str(), H5P_DEFAULT), H5Gclose);
    const std::string where = path + ":/" + name;
    if (!group.ok()) throw UserError(where + ": not a readable group" + Hdf5Reason());
    Trajectory trajectory;
    std::vector<float> position, pose;
    const auto dims = ReadArray(group.get(), "position", H5T_NATIVE_FLOAT, 3, &position, where);
    if (dims[2] != 3) throw UserError(where + ": position must be [T,N,3]");
    if (dims[0] == 0 || dims[1] == 0) {
      throw UserError(where + ": position is empty (" + std::to_string(dims[0]) + " frames of " +
                      std::to_string(dims[1]) + " particles); a trajectory needs at least one of each");
    }
    const auto types = ReadArray(group.get(), "particle_type", H5T_NATIVE_INT, 1, &trajectory.particle_type, where);
    if (types[0] != dims[1]) throw UserError(where + ": particle_type has a different N than position");
    RequireParticleTypes(trajectory.particle_type, where);
    // cup_pose is grain's own; files of other tools in this layout have none.
    if (H5Lexists(group.get(), "cup_pose", H5P_DEFAULT) > 0) {
      const auto pose_dims = ReadArray(group.get(), "cup_pose", H5T_NATIVE_FLOAT, 2, &pose, where);
      if (pose_dims[0] != dims[0] || pose_dims[1] != 2) throw UserError(where + ": cup_pose must be [T,2]");
    } else {
      pose.assign(2 * dims[0], 0.0f);
    }
    const auto frames = static_cast<Eigen::Index>(dims[0]), particles = static_cast<Eigen::Index>(dims[1]);
    // User data enters here: a non-finite coordinate is the file's fault, not a broken
    // invariant further on (the graph, the metrics).
    for (size_t k = 0; k < position.size(); ++k) {
      if (!std::isfinite(position[k])) {
        const size_t per_frame = static_cast<size_t>(particles) * 3;
        throw UserError(where + ": position holds a non-finite value (" + FormatNumber(position[k]) + ") at frame " +
                        std::to_string(k / per_frame) + ", particle " + std::to_string(k % per_frame / 3));
      }
    }
    RequireCupPoses(pose, where);
    for (Eigen::Index t = 0; t < frames; ++t) {
      trajectory.position.push_back(Eigen::Map<const Positionsf>(position.data() + t * particles * 3, particles, 3));
      trajectory.cup_pose.push_back({pose[2 * t], pose[2 * t + 1]});
    }
    trajectories.push_back(std::move(trajectory));
  }
  RequireOnlyTrajectoryGroups(file.get(), trajectories.size(), path);
  return trajectories;
}

// Debian's libhdf5 (1.10.8) crashes on some corrupt files (fuzz/split_fuzzer found a SEGV
// in H5Lexists on a corrupted local heap; upstream has fixed many such faults since). A crash
// would end a whole unattended batch, so a split is read first in a child process: a crash
// there is a named error, and only a file the child read (or could not finish) is read here.
void ProbeSplit(const std::string& path) {
  std::fflush(nullptr);
  const pid_t child = fork();
  if (child < 0) return;  // no process to spare: read in this one
  if (child == 0) {
    try {
      ReadSplitInProcess(path);
    } catch (...) {
      _exit(2);  // the read here gives the same named error
    }
    _exit(0);
  }
  // A child forked from a process with other threads can block on a lock one of them held
  // at the fork (the sanitizers' allocator in GCC 12 does not guard fork; the suite under
  // ASan hit it once in a train job). A child that has not finished in 60 s is therefore
  // stopped and the file read here, as it was before this probe.
  constexpr double kSeconds = 60;
  int status = 0;
  const auto start = std::chrono::steady_clock::now();
  while (waitpid(child, &status, WNOHANG) == 0) {
    if (std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() > kSeconds) {
      kill(child, SIGKILL);
      waitpid(child, &status, 0);
      return;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  // Exit 0: read; 2: a named error, which the read here gives again. Anything else is a
  // crash (a signal, or a sanitizer's report and exit).
  if (!(WIFEXITED(status) && (WEXITSTATUS(status) == 0 || WEXITSTATUS(status) == 2))) {
    const std::string how = WIFSIGNALED(status) ? "signal " + std::to_string(WTERMSIG(status))
                                                : "exit " + std::to_string(WEXITSTATUS(status));
    throw UserError(path + ": the HDF5 library crashed reading it (" + how + "): the file is corrupt");
  }
}

}  // namespace

std::vector<Trajectory> ReadSplit(const std::string& path) {
  const std::lock_guard<std::mutex> lock(Hdf5Lock());
  ProbeSplit(path);
  return ReadSplitInProcess(path);
}

MotionStatistics MotionMoments::Statistics() const {
  MotionStatistics statistics;
  if (vel_count > 0) {
    statistics.vel_mean = vel_sum / vel_count;
    statistics.vel_std = (vel_squares / vel_count - statistics.vel_mean.cwiseAbs2()).cwiseMax(0).cwiseSqrt();
  }
  if (acc_count > 0) {
    statistics.acc_mean = acc_sum / acc_count;
    statistics.acc_std = (acc_squares / acc_count - statistics.acc_mean.cwiseAbs2()).cwiseMax(0).cwiseSqrt();
  }
  return statistics;
}

MotionStatistics ComputeMotionStatistics(const std::vector<Trajectory>& trajectories) {
  // Sums in double over every particle and frame.
  MotionMoments m;
  for (const Trajectory& trajectory : trajectories) {
    const auto& p = trajectory.position;
    for (size_t t = 1; t < p.size(); ++t) {
      const Eigen::MatrixX3d vel = (p[t] - p[t - 1]).cast<double>();
      m.vel_sum += vel.colwise().sum().transpose();
      m.vel_squares += vel.array().square().colwise().sum().matrix().transpose();
      m.vel_count += static_cast<double>(vel.rows());
      if (t + 1 < p.size()) {
        const Eigen::MatrixX3d acc = (p[t + 1] - 2 * p[t] + p[t - 1]).cast<double>();
        m.acc_sum += acc.colwise().sum().transpose();
        m.acc_squares += acc.array().square().colwise().sum().matrix().transpose();
        m.acc_count += static_cast<double>(acc.rows());
      }
    }
  }
  return m.Statistics();
}

namespace {

nlohmann::json ToJson(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

Eigen::Vector3d VectorFrom(const nlohmann::json& value, const std::string& key, const std::string& path) {
  if (!value.contains(key) || !value[key].is_array() || value[key].size() != 3) {
    throw UserError(path + ": key '" + key + "' must be a list of 3 numbers");
  }
  Eigen::Vector3d out;
  for (int d = 0; d < 3; ++d) {
    if (!value[key][d].is_number()) throw UserError(path + ": key '" + key + "' must be a list of 3 numbers");
    out(d) = value[key][d].get<double>();
    if (!std::isfinite(out(d))) throw UserError(path + ": key '" + key + "' holds a non-finite value");
  }
  return out;
}

}  // namespace

void WriteMetadata(const std::string& path, const DatasetMetadata& metadata) {
  nlohmann::ordered_json out;
  out["bounds"] = metadata.bounds;
  out["sequence_length"] = metadata.sequence_length;
  out["default_connectivity_radius"] = metadata.default_connectivity_radius;
  out["dim"] = metadata.dim;
  out["dt"] = metadata.dt;
  out["vel_mean"] = ToJson(metadata.statistics.vel_mean);
  out["vel_std"] = ToJson(metadata.statistics.vel_std);
  out["acc_mean"] = ToJson(metadata.statistics.acc_mean);
  out["acc_std"] = ToJson(metadata.statistics.acc_std);
  const nlohmann::ordered_json extra = nlohmann::ordered_json::parse(metadata.extra_json);
  for (const auto& [key, value] : extra.items()) out[key] = value;
  WriteFileAtomically(path, out.dump(1) + "\n");
}

DatasetMetadata ReadMetadata(const std::string& path) {
  RequireReadableFile(path, "a dataset's metadata.json");
  nlohmann::json value;
  try {
    value = nlohmann::json::parse(ReadWholeFile(path));
  } catch (const nlohmann::json::exception& e) {
    throw UserError(path + ": not valid JSON: " + e.what());
  }
  if (!value.is_object()) throw UserError(path + ": must be a JSON object of keys (bounds, dt, vel_mean, ...)");
  // Each key checked for its kind, so that the message names it (the JSON library's own
  // exceptions name neither the file nor the key).
  const auto number = [&](const char* key, bool integer) {
    const auto found = value.find(key);
    if (found == value.end()) throw UserError(path + ": key '" + key + "' is missing");
    if (!found->is_number() || (integer && !found->is_number_integer())) {
      throw UserError(path + ": key '" + key + "' must be " + (integer ? "an integer" : "a number") + " (got " +
                      found->dump() + ")");
    }
    return found->get<double>();
  };
  DatasetMetadata metadata;
  const auto bounds = value.find("bounds");
  if (bounds == value.end()) throw UserError(path + ": key 'bounds' is missing");
  if (!bounds->is_array() || bounds->size() != 3 ||
      !std::all_of(bounds->begin(), bounds->end(), [](const nlohmann::json& axis) {
        return axis.is_array() && axis.size() == 2 && axis[0].is_number() && axis[1].is_number();
      })) {
    throw UserError(path + ": key 'bounds' must be three [lower, upper] pairs of numbers (got " +
                    bounds->dump().substr(0, 80) + ")");
  }
  for (int d = 0; d < 3; ++d) metadata.bounds[d] = {(*bounds)[d][0].get<double>(), (*bounds)[d][1].get<double>()};
  metadata.sequence_length = static_cast<int>(number("sequence_length", true));
  metadata.default_connectivity_radius = number("default_connectivity_radius", false);
  metadata.dim = static_cast<int>(number("dim", true));
  metadata.dt = number("dt", false);
  if (const auto extra = value.find("trajectories"); extra != value.end()) {
    nlohmann::ordered_json kept;
    kept["trajectories"] = *extra;
    metadata.extra_json = kept.dump();
  }
  // The scene bounds feed the boundary features ([p - lower, upper - p] / R): reversed or
  // empty bounds put every particle outside the scene.
  for (int d = 0; d < 3; ++d) {
    const auto& [lower, upper] = metadata.bounds[d];
    if (!(std::isfinite(lower) && std::isfinite(upper) && lower < upper)) {
      throw UserError(path + ": key 'bounds' axis " + std::to_string(d) + " is [" + FormatNumber(lower) + ", " +
                      FormatNumber(upper) + "]; each axis must be [lower, upper] with lower < upper");
    }
  }
  if (!(metadata.default_connectivity_radius > 0)) {
    throw UserError(path + ": key 'default_connectivity_radius' must be > 0 (got " +
                    FormatNumber(metadata.default_connectivity_radius) + ")");
  }
  metadata.statistics.vel_mean = VectorFrom(value, "vel_mean", path);
  metadata.statistics.vel_std = VectorFrom(value, "vel_std", path);
  metadata.statistics.acc_mean = VectorFrom(value, "acc_mean", path);
  metadata.statistics.acc_std = VectorFrom(value, "acc_std", path);
  // The statistics normalise the GNS's inputs and targets: a std of 0 or less would divide
  // by it (a loss of 1e8 that trains "ok").
  for (const auto& [key, std] :
       {std::pair{"vel_std", metadata.statistics.vel_std}, std::pair{"acc_std", metadata.statistics.acc_std}}) {
    if (!(std.minCoeff() > 0)) {
      throw UserError(path + ": key '" + key + "' must hold standard deviations > 0 (got " + FormatNumber(std(0)) +
                      ", " + FormatNumber(std(1)) + ", " + FormatNumber(std(2)) + ")");
    }
  }
  if (metadata.dim != 3) throw UserError(path + ": key 'dim' is " + std::to_string(metadata.dim) + "; grain reads 3");
  if (!(std::isfinite(metadata.dt) && metadata.dt > 0)) {
    throw UserError(path + ": key 'dt' is " + FormatNumber(metadata.dt) + "; valid: seconds between frames > 0");
  }
  if (metadata.sequence_length < 1) {
    throw UserError(path + ": key 'sequence_length' is " + std::to_string(metadata.sequence_length) +
                    "; valid: frames per trajectory, 1 or more");
  }
  return metadata;
}

DatasetMetadata ReadDatasetMetadata(const std::string& folder) {
  const std::filesystem::path path = std::filesystem::path(folder) / "metadata.json";
  if (!std::filesystem::is_regular_file(path)) {
    throw UserError(folder +
                    ": not a dataset folder: it has no metadata.json (a dataset holds train.h5, "
                    "valid.h5, test.h5 and metadata.json, as `grain run` writes them)");
  }
  return ReadMetadata(path.string());
}

std::vector<Trajectory> ReadDatasetSplit(const std::string& folder, const std::string& split) {
  const DatasetMetadata metadata = ReadDatasetMetadata(folder);
  const std::string path = (std::filesystem::path(folder) / (split + ".h5")).string();
  if (!std::filesystem::is_regular_file(path)) throw UserError(folder + ": the dataset has no " + split + ".h5");
  const std::vector<Trajectory> trajectories = ReadSplit(path);
  const std::string metadata_path = (std::filesystem::path(folder) / "metadata.json").string();
  const nlohmann::json extra = nlohmann::json::parse(metadata.extra_json, nullptr, false);
  if (extra.is_object() && extra.contains("trajectories") && extra["trajectories"].is_object() &&
      extra["trajectories"].contains(split)) {
    const nlohmann::json& count = extra["trajectories"][split];
    if (!count.is_number_integer() || count.get<long long>() != static_cast<long long>(trajectories.size())) {
      throw UserError(metadata_path + ": key 'trajectories." + split + "' is " + count.dump() + " but " + path +
                      " holds " + std::to_string(trajectories.size()) + " trajectories");
    }
  }
  // The bounds are the container's walls (the boundary features'); sand spills past them and
  // the cup reaches beyond, anywhere in the simulation's domain, which the metadata does not
  // hold. So the check is for what no scene holds: a particle farther out than ten times the
  // scene's largest extent (a corrupt file, 1 km or 1e30 m off, not a spill).
  double largest = 0;
  for (int d = 0; d < 3; ++d) largest = std::max(largest, metadata.bounds[d][1] - metadata.bounds[d][0]);
  const double margin = 10 * largest;
  Eigen::Array3d lower, upper;
  for (int d = 0; d < 3; ++d) {
    lower(d) = metadata.bounds[d][0] - margin;
    upper(d) = metadata.bounds[d][1] + margin;
  }
  for (size_t k = 0; k < trajectories.size(); ++k) {
    const Trajectory& t = trajectories[k];
    const std::string where = path + ":/" + GroupName(k);
    const auto frames = static_cast<int>(t.position.size());
    if (frames != metadata.sequence_length && frames != metadata.sequence_length + 1) {
      throw UserError(where + ": " + std::to_string(frames) + " frames, but " + metadata_path +
                      "'s sequence_length is " + std::to_string(metadata.sequence_length));
    }
    for (int f = 0; f < frames; ++f) {
      const Positionsf& p = t.position[f];
      for (Eigen::Index i = 0; i < p.rows(); ++i) {
        const Eigen::Array3d x = p.row(i).cast<double>().transpose().array();
        if ((x >= lower).all() && (x <= upper).all()) continue;
        throw UserError(where + ": particle " + std::to_string(i) + " at frame " + std::to_string(f) + " is at (" +
                        FormatNumber(x(0)) + ", " + FormatNumber(x(1)) + ", " + FormatNumber(x(2)) +
                        "), far outside the scene's bounds in " + metadata_path +
                        " (valid: within them, widened by ten times the scene's largest extent)");
      }
      if (std::abs(t.cup_pose[f][1]) > margin) {
        throw UserError(where + ": cup_pose[" + std::to_string(f) + "][1] (translation) is " +
                        FormatNumber(t.cup_pose[f][1]) + " m; valid: within ten times the scene's largest extent, " +
                        FormatNumber(margin) + " m");
      }
    }
  }
  return trajectories;
}

}  // namespace grain
