#pragma once
// Datasets of trajectories, laid out as LagrangeBench reads them (docs/architecture.md, "The store and the records"):
// one HDF5 file per split with a group per trajectory, "/00000/position" float32 [T,N,3],
// "/00000/particle_type" int32 [N] (0 sand, 1 rigid) and "/00000/cup_pose" float32 [T,2],
// plus a metadata.json in the DeepMind/GNS schema.
#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/positions.h"

namespace grain {

// T frames of all particles (docs/architecture.md, "Core types").
struct Trajectory {
  std::vector<Positionsf> position;            // [T] of [N,3] m
  std::vector<int> particle_type;              // [N] 0 sand, 1 rigid
  std::vector<std::array<float, 2>> cup_pose;  // [T] (rotation rad, translation m)
};

// Writes `trajectories` as one split. Writes a temporary file and renames it into place.
// Throws UserError when the file cannot be written.
void WriteSplit(const std::string& path, const std::vector<Trajectory>& trajectories);

// Reads a split written by WriteSplit (or by any tool in the same layout; a missing
// cup_pose reads as zeros). Throws UserError naming the file and the group for a missing
// or malformed dataset.
std::vector<Trajectory> ReadSplit(const std::string& path);

// Velocity and acceleration statistics in frames (position differences), over every
// particle and frame of `trajectories`: vel = p[t] - p[t-1], acc = p[t+1] - 2 p[t] + p[t-1].
struct MotionStatistics {
  Eigen::Vector3d vel_mean = Eigen::Vector3d::Zero(), vel_std = Eigen::Vector3d::Zero();
  Eigen::Vector3d acc_mean = Eigen::Vector3d::Zero(), acc_std = Eigen::Vector3d::Zero();
};
MotionStatistics ComputeMotionStatistics(const std::vector<Trajectory>& trajectories);
// Sums (in double) of velocities and accelerations and of their squares per axis, and
// their counts: Statistics() gives the means and population stds (zeros where no sample).
struct MotionMoments {
  Eigen::Vector3d vel_sum = Eigen::Vector3d::Zero(), vel_squares = Eigen::Vector3d::Zero();
  Eigen::Vector3d acc_sum = Eigen::Vector3d::Zero(), acc_squares = Eigen::Vector3d::Zero();
  double vel_count = 0, acc_count = 0;
  MotionStatistics Statistics() const;
};

// metadata.json of a dataset in the DeepMind/GNS schema.
struct DatasetMetadata {
  std::array<std::array<double, 2>, 3> bounds{};  // m, [[x0,x1],[y0,y1],[z0,z1]] of the scene
  int sequence_length = 0;                        // frames per trajectory
  double default_connectivity_radius = 0.015;     // m (paper Sec. IV-B)
  int dim = 3;
  double dt = 0.01;               // s between frames
  MotionStatistics statistics;    // of the training split, in frames
  std::string extra_json = "{}";  // more keys (provenance, counts), a JSON object
};
// Written atomically; throws UserError when it cannot be written.
void WriteMetadata(const std::string& path, const DatasetMetadata& metadata);
// Throws UserError naming the file and key when a key is missing or malformed (dim other
// than 3, a dt or sequence_length not above 0 included).
DatasetMetadata ReadMetadata(const std::string& path);

// A dataset folder as a study's dataset stage writes it (metadata.json and <split>.h5):
// its metadata, and one split checked against it. Every trajectory has sequence_length
// frames (or one more, DeepMind's count of steps), every position and cup translation lies
// within the bounds widened by ten times the scene's largest extent (sand spills past the
// container and the cup reaches beyond it; a particle farther out is a corrupt file), and
// metadata's "trajectories" counts, where given, are the split's. UserError naming the folder, the file, the trajectory
// and the value otherwise.
DatasetMetadata ReadDatasetMetadata(const std::string& folder);
std::vector<Trajectory> ReadDatasetSplit(const std::string& folder, const std::string& split);

}  // namespace grain
