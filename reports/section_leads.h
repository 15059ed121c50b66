#pragma once
// The lead of each report section: two or three plain sentences saying what the experiment is, what
// the paper found and what this run finds, the last with numbers read from the section's metrics.

#include <string>

#include "core/json_io.h"

namespace handfit {

// The lead of section `id` (reports/registry.h) from its metrics; empty for a section without
// one. Throws std::out_of_range naming a metric the lead needs and the metrics lack.
std::string SectionLead(const std::string& id, const Json& metrics);

}  // namespace handfit
