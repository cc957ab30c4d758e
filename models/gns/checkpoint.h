#pragma once
// GNS checkpoints (docs/architecture.md, "The store and the records"): safetensors with one F32 tensor per parameter,
// named "<mlp>.linear<l>.weight|bias" and "<mlp>.norm.weight|bias" for the MLPs
// node_encoder, edge_encoder, processor.<k>.edge, processor.<k>.node and decoder (the
// names tests/oracle/gns_torch.py maps onto PyTorch modules), and in the metadata:
//   grain.format         "gns-checkpoint-2" (with a grain.digest, formats/safetensors.h,
//                        required on reading; "gns-checkpoint-1", before digests, is read too)
//   grain.model          the ModelConfig as JSON
//   grain.network        the network's shape as JSON (widths, K)
//   grain.normalisation  bounds and velocity/acceleration statistics (JSON, per frame)
//   grain.cup            the scene's cup (CupConfig as JSON), which the cup features and the
//                        contact constraint read (absent in checkpoints from before them: the
//                        default cup)
// plus any extra entries the caller gives (provenance, the training config).
#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "formats/dataset.h"
#include "formats/safetensors.h"
#include "models/gns/model_config.h"
#include "models/gns/rollout.h"

namespace grain {

// The network shape of a model config (node input width from C and control inputs).
NetworkShape ShapeOf(const ModelConfig& config);

// A fresh model for a dataset: weights from `seed`, inputs normalised by its metadata; `cup`
// is the scene's cup, whose shape the cup features and the contact constraint read.
LearnedSimulator MakeLearnedSimulator(const ModelConfig& config, const DatasetMetadata& metadata, uint64_t seed,
                                      const CupConfig& cup = CupConfig{});

// A network's tensors, named as above after `prefix` ("" in a checkpoint), into `out`; and
// back into `network`, which has the shape wanted (UserError naming `path` and the tensor
// when one is missing, misshapen or holds a value that is not finite).
void AddNetworkTensors(const NetworkParameters<float>& network, const std::string& prefix, Checkpoint* out);
void ReadNetworkTensors(const Checkpoint& in, const std::string& prefix, const std::string& path,
                        NetworkParameters<float>* network);
// A reader takes every tensor of a file or refuses it: UserError naming `path` and the first
// tensor that is none of `parts`' (each network's names after its prefix).
void RequireOnlyTensors(const Checkpoint& in,
                        const std::vector<std::pair<std::string, const NetworkParameters<float>*>>& parts,
                        const std::string& path);

void SaveCheckpoint(const std::string& path, const LearnedSimulator& model, const ModelConfig& config,
                    const std::map<std::string, std::string>& extra_metadata = {});

struct LoadedCheckpoint {
  LearnedSimulator model;
  ModelConfig config;
  std::map<std::string, std::string> metadata;  // every entry, the grain.* ones included
};

// Throws UserError naming the file and the problem: not a GNS checkpoint, a damaged file (its
// grain.digest), a missing, misshapen, extra or non-finite tensor, a key of grain.model or
// grain.cup this grain does not know, grain.network contradicting grain.model, a
// normalisation that is not finite, a std not above 0 or a lower bound not below its upper.
// A version-1 file (no digest) is read with those checks and a note on stderr.
LoadedCheckpoint LoadCheckpoint(const std::string& path);

// Throws UserError naming the checkpoint, the first scene.cup key whose value differs and
// both values when the checkpoint (with its grain.cup) was trained with another cup than
// `scene`, the cup of `scene_source` (e.g. "the study configs/smoke.yaml").
void RequireSameCup(const LoadedCheckpoint& loaded, const CupConfig& scene, const std::string& path,
                    const std::string& scene_source);

// Throws UserError naming the checkpoint, the first key whose value differs and both
// values when `checkpoint` is not the model `wanted` describes.
void RequireSameModel(const ModelConfig& checkpoint, const ModelConfig& wanted, const std::string& path);

// The config as a JSON object, and back (keys as in YAML; a missing key keeps its default).
std::string ModelConfigJson(const ModelConfig& config);
ModelConfig ModelConfigFromJson(const std::string& json, const std::string& where);

}  // namespace grain
