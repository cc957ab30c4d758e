#pragma once
// The documents of a YAML text, counted from their markers: a line "---" after content
// starts another, content after a line "..." is another. yaml-cpp 0.7's LoadAll never
// returns on some malformed text (a stray ',' at the top level yields empty documents
// without end, allocating until the machine runs out), so the readers of one-document files
// (a study, compare's tolerances) count them with this instead.
#include <string>

namespace grain {

int CountYamlDocuments(const std::string& text);

}  // namespace grain
