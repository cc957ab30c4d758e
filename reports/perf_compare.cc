#include "reports/perf_compare.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "reports/report_files.h"

namespace grain {
namespace {

std::string Format(const char* format, double value) {
  char text[64];
  std::snprintf(text, sizeof(text), format, value);
  return text;
}

// A time in `unit` ("ns" or "s") at a readable scale.
std::string FormatTime(double value, const std::string& unit) {
  const double seconds = unit == "ns" ? value * 1e-9 : value;
  const double magnitude = std::abs(seconds);
  if (magnitude >= 1) return Format("%.4g s", seconds);
  if (magnitude >= 1e-3) return Format("%.4g ms", seconds * 1e3);
  if (magnitude >= 1e-6) return Format("%.4g us", seconds * 1e6);
  return Format("%.4g ns", seconds * 1e9);
}

// The samples of one row as two strips of dots, base above new, with each median marked.
std::string ChartSvg(const PerfChange& c, const std::string& unit) {
  double low = c.base.front(), high = low;
  for (const std::vector<double>* s : {&c.base, &c.now}) {
    for (double v : *s) low = std::min(low, v), high = std::max(high, v);
  }
  const double pad = std::max((high - low) * 0.05, std::abs(high) * 1e-6 + 1e-300);
  low -= pad, high += pad;
  const double left = 40, width = 380;
  const auto x = [&](double v) { return left + width * (v - low) / (high - low); };
  std::string svg = "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"470\" height=\"70\" role=\"img\"><title>" +
                    EscapeHtml(c.name) + ": samples, base (top) and new (bottom)</title>";
  const auto strip = [&](const std::vector<double>& values, double y, const char* colour, const char* label,
                         double median) {
    svg += Format("<text x=\"2\" y=\"%.0f\" font-size=\"11\">", y + 4) + label + "</text>";
    for (double v : values) {
      svg += Format("<circle cx=\"%.1f\" ", x(v)) + Format("cy=\"%.0f\" r=\"3\" fill-opacity=\"0.5\" fill=\"", y) +
             colour + "\"/>";
    }
    svg += Format("<line x1=\"%.1f\" ", x(median)) + Format("x2=\"%.1f\" ", x(median)) + Format("y1=\"%.0f\" ", y - 8) +
           Format("y2=\"%.0f\" stroke=\"", y + 8) + colour + "\" stroke-width=\"2\"/>";
  };
  strip(c.base, 18, "#555", "base", c.median_base);
  strip(c.now, 42, c.verdict == PerfVerdict::kSlower && !c.information ? "#c00" : "#06c", "new", c.median_now);
  svg += Format("<text x=\"%.0f\" y=\"66\" font-size=\"10\">", left) + EscapeHtml(FormatTime(low, unit)) +
         Format("</text><text x=\"%.0f\" y=\"66\" font-size=\"10\" text-anchor=\"end\">", left + width) +
         EscapeHtml(FormatTime(high, unit)) + "</text></svg>";
  return svg;
}

}  // namespace

std::string ToString(PerfVerdict verdict) {
  switch (verdict) {
    case PerfVerdict::kNoChange:
      return "no change";
    case PerfVerdict::kSlower:
      return "slower";
    case PerfVerdict::kFaster:
      return "faster";
    case PerfVerdict::kTooFewSamples:
      return "too few samples";
    case PerfVerdict::kOneSideOnly:
      return "one side only";
    case PerfVerdict::kFailed:
      return "failed";
  }
  return "?";
}

double SmallestPossibleP(size_t n1, size_t n2) {
  if (n1 == 0 || n2 == 0) return 1;
  const double log_total = std::lgamma(n1 + n2 + 1.0) - std::lgamma(n1 + 1.0) - std::lgamma(n2 + 1.0);
  return std::min(1.0, 2 * std::exp(-log_total));
}

PerfChange ComparePerf(const std::string& name, const std::vector<double>& base, const std::vector<double>& now,
                       const PerfOptions& options) {
  PerfChange c;
  c.name = name;
  c.base = base;
  c.now = now;
  if (base.empty() || now.empty()) {
    c.verdict = PerfVerdict::kOneSideOnly;
    c.note = base.empty() ? "in the new results only" : "in the base results only";
    if (!base.empty()) c.median_base = stats::Median(base);
    if (!now.empty()) c.median_now = stats::Median(now);
    return c;
  }
  c.median_base = stats::Median(base);
  c.median_now = stats::Median(now);
  const stats::UTest test = stats::MannWhitneyU(base, now);
  c.p = test.p;
  // A relative change needs base times above 0 (CPU time can be 0 for a benchmark that waits).
  if (*std::min_element(base.begin(), base.end()) <= 0) {
    c.note = "a base time of 0: no relative change, no verdict";
    c.verdict = PerfVerdict::kNoChange;
    return c;
  }
  c.relative = c.median_now / c.median_base - 1;
  c.has_relative = true;
  c.interval = stats::BootstrapRelativeChange(base, now, options.resamples, 0.95, options.seed);
  if (test.smallest_p >= options.alpha) {
    c.verdict = PerfVerdict::kTooFewSamples;
    c.note = std::to_string(base.size()) + " and " + std::to_string(now.size()) + " samples" +
             (test.exact ? "" : " (with their ties)") + " cannot give p < " + Format("%g", options.alpha);
  } else if (c.p < options.alpha && c.relative > options.min_effect) {
    c.verdict = PerfVerdict::kSlower;
  } else if (c.p < options.alpha && c.relative < -options.min_effect) {
    c.verdict = PerfVerdict::kFaster;
  }
  return c;
}

std::string PerfSectionHtml(const std::string& title, const std::vector<PerfChange>& changes, const std::string& unit,
                            const PerfOptions& options) {
  std::string html = "<h2>" + EscapeHtml(title) + "</h2>\n<p>Per row: the medians of the samples, their relative " +
                     "change with a bootstrap 95 % interval (" + std::to_string(options.resamples) +
                     " resamples), and the Mann-Whitney U test's two-sided p. \"slower\" or \"faster\" needs p &lt; " +
                     Format("%g", options.alpha) + " and a change of the medians past " +
                     Format("%g", 100 * options.min_effect) + " %.</p>\n<table><tr><th>name</th><th>samples</th>" +
                     "<th>base median</th><th>new median</th><th>change [95 % interval]</th><th>p</th>" +
                     "<th>verdict</th><th>samples, base and new</th></tr>\n";
  for (const PerfChange& c : changes) {
    const bool compared = !c.base.empty() && !c.now.empty();
    const std::string verdict = c.information ? "information" : ToString(c.verdict);
    const char* css = c.information                       ? ""
                      : c.verdict == PerfVerdict::kSlower ? "worse"
                      : c.verdict == PerfVerdict::kFaster ? "better"
                                                          : "";
    html += std::string("<tr class=\"") + css + "\"><td>" + EscapeHtml(c.name) + "</td><td>" +
            std::to_string(c.base.size()) + " / " + std::to_string(c.now.size()) + "</td><td>" +
            (c.base.empty() ? "–" : FormatTime(c.median_base, unit)) + "</td><td>" +
            (c.now.empty() ? "–" : FormatTime(c.median_now, unit)) + "</td><td>" +
            (c.has_relative ? Format("%+.1f %%", 100 * c.relative) + Format(" [%+.1f, ", 100 * c.interval.low) +
                                  Format("%+.1f] %%", 100 * c.interval.high)
                            : "–") +
            "</td><td>" + (compared ? Format("%.2g", c.p) : "–") + "</td><td>" + EscapeHtml(verdict) +
            (c.note.empty() ? "" : "<br><small>" + EscapeHtml(c.note) + "</small>") + "</td><td>" +
            (compared ? ChartSvg(c, unit) : "") + "</td></tr>\n";
  }
  return html + "</table>\n";
}

}  // namespace grain
