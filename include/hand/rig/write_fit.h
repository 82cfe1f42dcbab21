#pragma once
// hrig fit's output folder (rig/ of a subject).
#include <string>

#include "hand/rig/fit.h"

namespace hand::rig {

/// Writes the fitted rig into `folder`, every file staged and all committed together (a
/// failure leaves none): rig.json, report.csv (report_csv), angles.csv (the fitted angles of
/// every pose, a poses CSV) and, with `leave_one_out`, loo.csv; a `naive` rig as naive.json,
/// naive-report.csv and naive-angles.csv. Throws hand::Error naming the file.
void write_fit(const std::string& folder, const Skeleton& skeleton, const Rig& rig,
               const FitSummary& summary, bool naive, bool leave_one_out);

}  // namespace hand::rig
