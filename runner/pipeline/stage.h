#pragma once
// The stages of a study, in the order they run (docs/architecture.md, "Data flow"). What each
// reads, builds and needs is one table: runner/stage_table.h.
#include <cstddef>
#include <iterator>
#include <utility>

#include "common/fields.h"

namespace grain {

enum class Stage { kSimulate, kDataset, kBaseline, kTrain, kEvaluate, kPlan, kExecute, kRender };
inline constexpr size_t kStageCount = 8;

template <>
struct EnumNames<Stage> {
  // Also the stage's folder in the store and its name on the command line.
  static constexpr std::pair<Stage, const char*> kNames[] = {
      {Stage::kSimulate, "simulate"}, {Stage::kDataset, "dataset"},   {Stage::kBaseline, "baseline"},
      {Stage::kTrain, "train"},       {Stage::kEvaluate, "evaluate"}, {Stage::kPlan, "plan"},
      {Stage::kExecute, "execute"},   {Stage::kRender, "render"}};
};
static_assert(std::size(EnumNames<Stage>::kNames) == kStageCount);

}  // namespace grain
