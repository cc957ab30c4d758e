#pragma once
// The HTML report of a study (issue 6): one self-contained file that opens offline, built
// from the study's run.json and its stages' summaries (never from logs), with Vega-Lite
// charts (the libraries inlined) and the rendered images and videos embedded.
#include <string>

namespace grain {

// Writes `study_folder`/report.html from `study_folder`/run.json. `web_assets` holds the
// npm packages vega, vega-lite and vega-embed (scripts/setup.sh). Throws UserError for a
// folder without run.json or missing assets.
void WriteStudyReport(const std::string& study_folder, const std::string& web_assets);

// Where setup.sh installs the chart libraries (GRAIN_WEB_ASSETS overrides).
std::string DefaultWebAssets();

}  // namespace grain
