// A study's summary.md: what ran, both protocols' aggregates and probabilities of improvement
// with their intervals, Table 2, the batch dependence and the figures, every number read from the
// files the study wrote in its directory (report/report.json, table2_*.txt, the runs' summaries).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "experiments/batch_dependence.hpp"
#include "experiments/study_file.hpp"

namespace rle::engine {

// figure_note: why there are no figures, or empty.
void write_study_summary(const StudyFile& study, const std::filesystem::path& out,
                         const std::vector<BatchDependence>& dependence, const std::string& figure_note);

}  // namespace rle::engine
