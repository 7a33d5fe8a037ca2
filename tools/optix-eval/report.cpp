// optix-eval outputs (see report.hpp).
#include "report.hpp"

#include "svg_plot.hpp"

#include "optix/trajectory_io.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <ostream>
#include <sstream>

namespace optix_eval {
using nlohmann::json;

namespace {

json Number(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

/// First value stored under one of `keys`, searching objects depth-first.
const json* FindKey(const json& node, const std::vector<std::string>& keys) {
  if (!node.is_object()) return nullptr;
  for (const std::string& key : keys) {
    auto it = node.find(key);
    if (it != node.end()) return &*it;
  }
  for (const auto& item : node.items()) {
    if (const json* found = FindKey(item.value(), keys)) return found;
  }
  return nullptr;
}

/// A short name for an object-valued condition: its kind / type / name / pattern field, else the JSON itself.
json ShortName(const json& value) {
  if (value.is_object()) {
    for (const char* key : {"kind", "type", "name", "pattern"}) {
      auto it = value.find(key);
      if (it != value.end() && it->is_string()) return *it;
    }
  }
  return value;
}

/// True when a disturbance group's settings switch it on: an "enabled": true field, or (without one) a non-zero
/// number under a name that sizes the effect (amplitude, probability, count, fraction, tilt angle...) as optix-sim
/// writes them.
bool GroupEnabled(const json& group) {
  auto it = group.find("enabled");
  if (it != group.end()) return it->is_boolean() && it->get<bool>();
  static const char* kSizing[] = {"amplitude", "probability", "per_m2", "static_tilt", "hot_spots", "fraction",
                                  "sheets",    "spots",       "patches", "count"};
  for (const auto& item : group.items()) {
    if (!item.value().is_number() || item.value().get<double>() == 0.0) continue;
    for (const char* word : kSizing) {
      if (item.key().find(word) != std::string::npos) return true;
    }
  }
  return false;
}

/// Disturbances as a list of the enabled ones: names whose value is true, a non-zero number, a non-empty string
/// other than "none", or a group (object) that GroupEnabled. Seeds are not disturbances.
json EnabledDisturbances(const json& value) {
  if (!value.is_object()) return value;
  json enabled = json::array();
  for (const auto& item : value.items()) {
    if (item.key().find("seed") != std::string::npos) continue;
    const json& v = item.value();
    bool on = false;
    if (v.is_boolean()) {
      on = v.get<bool>();
    } else if (v.is_number()) {
      on = v.get<double>() != 0.0;
    } else if (v.is_object()) {
      on = GroupEnabled(v);
    } else if (v.is_string()) {
      on = !v.get<std::string>().empty() && v.get<std::string>() != "none";
    }
    if (on) enabled.push_back(item.key());
  }
  return enabled;
}

std::string Fixed(double v, int decimals) {
  if (!std::isfinite(v)) return "-";
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.*f", decimals, v);
  return buffer;
}

std::string JsonFixed(const json& v, int decimals) {
  return v.is_number() ? Fixed(v.get<double>(), decimals) : std::string("-");
}

std::string Pad(const std::string& s, std::size_t width, bool right_align = true) {
  if (s.size() >= width) return s;
  return right_align ? std::string(width - s.size(), ' ') + s : s + std::string(width - s.size(), ' ');
}

std::string StatsRow(const std::string& name, const optix::ErrorStats& s, int decimals) {
  return Pad(name, 26, false) + Pad(std::to_string(s.n), 7) + Pad(Fixed(s.mean, decimals), 10) +
         Pad(Fixed(s.sd, decimals), 10) + Pad(Fixed(s.rms, decimals), 10) + Pad(Fixed(s.p95, decimals), 10) +
         Pad(Fixed(s.max, decimals), 10) + "\n";
}

std::string ConditionText(const json& conditions) {
  std::string text;
  for (const auto& item : conditions.items()) {
    std::string value = item.value().is_string() ? item.value().get<std::string>() : item.value().dump();
    text += (text.empty() ? "" : ", ") + item.key() + "=" + value;
  }
  return text;
}

}  // namespace

json ReadManifest(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw optix::TrajectoryIoError(path + ": cannot open for reading");
  try {
    return json::parse(in);
  } catch (const json::exception& e) {
    throw optix::TrajectoryIoError(path + ": not valid JSON: " + e.what());
  }
}

json ExtractConditions(const json& manifest, const std::vector<std::pair<std::string, std::string>>& overrides) {
  json conditions = json::object();
  struct Wanted {
    const char* name;
    std::vector<std::string> keys;
  };
  const std::vector<Wanted> wanted = {
      {"trajectory", {"trajectory", "pattern", "motion"}},
      {"speed_mm_s", {"speed_mm_s", "speed_mm_per_s", "speed"}},
      {"fps", {"fps", "frame_rate_hz", "frame_rate"}},
      {"texture", {"texture", "floor_texture", "floor"}},
      {"disturbances", {"disturbances", "disturbance"}},
      {"seed", {"seed"}},
  };
  for (const Wanted& w : wanted) {
    // A seed counts only at the top level (nested ones are per-component streams derived from it).
    const bool top_level_only = std::string(w.name) == "seed";
    const json* found = nullptr;
    if (top_level_only) {
      if (manifest.is_object() && manifest.contains("seed")) found = &manifest["seed"];
    } else {
      found = FindKey(manifest, w.keys);
    }
    if (!found) continue;
    const std::string name = w.name;
    conditions[name] = name == "disturbances" ? EnabledDisturbances(*found) : ShortName(*found);
  }
  for (const auto& [key, value] : overrides) conditions[key] = value;
  return conditions;
}

json StatsJson(const optix::ErrorStats& s) {
  return json{{"n", s.n},          {"mean", Number(s.mean)}, {"sd", Number(s.sd)},
              {"rms", Number(s.rms)}, {"p95", Number(s.p95)},   {"max", Number(s.max)}};
}

json BuildReport(const optix::TrajectoryEvaluation& e, const ReportInputs& in, const ThesisFigures& thesis) {
  json r;
  r["tool"] = "optix-eval";
  r["inputs"] = {{"truth", in.truth_path},
                 {"estimate", in.estimate_path},
                 {"events", in.events_path.empty() ? json(nullptr) : json(in.events_path)},
                 {"manifest", in.manifest_path.empty() ? json(nullptr) : json(in.manifest_path)},
                 {"association", in.association}};
  if (in.association == "time") r["inputs"]["max_dt_s"] = in.max_dt_s;
  r["conditions"] = in.conditions;
  r["samples"] = {{"truth", e.truth_samples},
                  {"estimate", e.estimate_samples},
                  {"associated", e.associated_samples},
                  {"truth_without_estimate", e.truth_unmatched},
                  {"estimate_rows_without_pose", in.estimate_rows_without_pose}};

  r["path_length_mm"] = Number(e.path_length_mm);
  r["cumulative_rotation_deg"] = Number(e.cumulative_rotation_deg);
  r["final_translation_error_mm"] = Number(e.final_translation_error_mm);
  r["translation_drift_pct"] = Number(e.translation_drift_pct);
  r["max_translation_error_mm"] = Number(e.max_translation_error_mm);
  r["max_translation_error_pct"] = Number(e.max_translation_error_pct);
  r["translation_envelope_pct"] = Number(e.translation_envelope_pct);
  r["final_displacement_error_mm"] = Number(e.samples.back().displacement_error_mm);
  r["final_rotation_error_deg"] = Number(e.final_rotation_error_deg);
  r["rotation_drift_pct"] = Number(e.rotation_drift_pct);
  r["max_rotation_error_deg"] = Number(e.max_rotation_error_deg);
  r["rotation_envelope_pct"] = Number(e.rotation_envelope_pct);

  r["errors"] = {{"translation_mm", StatsJson(e.translation_error_mm)},
                 {"displacement_mm", StatsJson(e.displacement_error_mm)},
                 {"rotation_deg", StatsJson(e.rotation_error_deg)}};

  json rpe = json::array();
  for (const optix::RpeResult& segment : e.rpe) {
    rpe.push_back({{"segment_length_mm", segment.segment_length_mm},
                   {"segments", segment.translation_pct.n},
                   {"translation_pct", StatsJson(segment.translation_pct)},
                   {"rotation_deg_per_m", StatsJson(segment.rotation_deg_per_m)}});
  }
  r["rpe"] = rpe;

  json repositioning = json::array();
  for (const optix::RepositioningSample& s : e.repositioning) {
    repositioning.push_back({{"frame", s.frame},
                             {"name", s.name},
                             {"visit", s.visit},
                             {"targeted", s.targeted},
                             {"truth_offset_mm", s.truth_offset_mm},
                             {"error_mm", s.error_mm},
                             {"error_deg", s.error_deg}});
  }
  r["repositioning"] = repositioning;
  json by_position = json::array();
  for (const optix::RepositioningGroup& g : optix::GroupRepositioning(e.repositioning)) {
    by_position.push_back({{"name", g.name}, {"error_mm", StatsJson(g.error_mm)}, {"error_deg", StatsJson(g.error_deg)}});
  }
  r["repositioning_summary"] = {{"pattern", in.conditions.value("trajectory", json(nullptr))},
                                {"error_mm", StatsJson(e.repositioning_error_mm)},
                                {"error_deg", StatsJson(e.repositioning_error_deg)},
                                {"by_position", by_position}};

  auto within = [](double value, double limit) { return std::isfinite(value) ? json(value <= limit) : json(nullptr); };
  r["thesis"] = {{"translation_envelope_pct", thesis.translation_envelope_pct},
                 {"rotation_envelope_pct", thesis.rotation_envelope_pct},
                 {"translation_bound_mm", thesis.translation_bound_mm},
                 {"rotation_bound_deg", thesis.rotation_bound_deg},
                 {"translation_drift_within_envelope", within(e.translation_drift_pct, thesis.translation_envelope_pct)},
                 {"rotation_drift_within_envelope", within(e.rotation_drift_pct, thesis.rotation_envelope_pct)},
                 {"max_translation_error_within_bound", within(e.max_translation_error_mm, thesis.translation_bound_mm)},
                 {"max_rotation_error_within_bound", within(e.max_rotation_error_deg, thesis.rotation_bound_deg)}};
  if (!in.manifest.is_null()) r["manifest"] = in.manifest;
  return r;
}

void PrintSummary(const json& report, const optix::TrajectoryEvaluation& e, std::ostream& out) {
  std::ostringstream s;
  s << "optix-eval: " << e.associated_samples << " of " << e.truth_samples << " truth frames evaluated";
  if (e.truth_unmatched > 0) s << " (" << e.truth_unmatched << " without an estimate)";
  s << ", associated by " << report["inputs"]["association"].get<std::string>() << "\n";
  const std::string conditions = ConditionText(report["conditions"]);
  if (!conditions.empty()) s << "conditions: " << conditions << "\n";
  s << "\n";
  auto line = [&](const std::string& name, const std::string& value, const std::string& thesis) {
    s << Pad(name, 34, false) << Pad(value, 14) << "   " << thesis << "\n";
  };
  line("metric", "value", "thesis (Table 10, sec. 2.1)");
  line("path length [mm]", Fixed(e.path_length_mm, 1), "");
  line("cumulative rotation [deg]", Fixed(e.cumulative_rotation_deg, 2), "");
  line("final translation error [mm]", Fixed(e.final_translation_error_mm, 3), "");
  line("translation drift [% of distance]", Fixed(e.translation_drift_pct, 3), "0.75");
  line("max translation error [mm]", Fixed(e.max_translation_error_mm, 3), "5 (bound)");
  line("translation envelope [%]", Fixed(e.translation_envelope_pct, 3), "0.75");
  line("final rotation error [deg]", Fixed(e.final_rotation_error_deg, 3), "");
  line("rotation drift [% of rotation]", Fixed(e.rotation_drift_pct, 2), "5");
  line("max rotation error [deg]", Fixed(e.max_rotation_error_deg, 3), "3.1 (bound)");
  s << "\n" << Pad("error series (ASTM F2554)", 26, false) << Pad("n", 7) << Pad("mean", 10) << Pad("sd", 10)
    << Pad("rms", 10) << Pad("p95", 10) << Pad("max", 10) << "\n";
  s << StatsRow("translation [mm]", e.translation_error_mm, 3);
  s << StatsRow("displacement [mm]", e.displacement_error_mm, 3);
  s << StatsRow("rotation [deg]", e.rotation_error_deg, 3);
  for (const optix::RpeResult& r : e.rpe) {
    const std::string length = Fixed(r.segment_length_mm, 0);
    s << StatsRow("RPE " + length + " mm [%]", r.translation_pct, 3);
    s << StatsRow("RPE " + length + " mm [deg/m]", r.rotation_deg_per_m, 3);
  }
  if (!e.repositioning.empty()) {
    s << StatsRow("repositioning [mm]", e.repositioning_error_mm, 3);
    s << StatsRow("repositioning [deg]", e.repositioning_error_deg, 3);
    for (const optix::RepositioningGroup& g : optix::GroupRepositioning(e.repositioning)) {
      s << "  at '" << g.name << "': " << Fixed(g.error_mm.mean, 3) << " +- " << Fixed(g.error_mm.sd, 3) << " mm, "
        << Fixed(g.error_deg.mean, 3) << " +- " << Fixed(g.error_deg.sd, 3) << " deg over " << g.error_mm.n
        << " frames (thesis: 1.10 +- 0.07 mm, 0.17 +- 0.02 deg)\n";
    }
  }
  out << s.str();
}

std::vector<std::pair<std::string, std::string>> RenderPlots(const optix::TrajectoryEvaluation& e,
                                                             const ThesisFigures& thesis, const json& conditions) {
  const std::string subtitle = ConditionText(conditions);
  std::vector<std::pair<std::string, std::string>> plots;

  SvgPlot trajectory;
  trajectory.title = "Trajectory: estimate vs truth";
  trajectory.subtitle = subtitle;
  trajectory.x_label = "x [mm]";
  trajectory.y_label = "y [mm]";
  trajectory.equal_aspect = true;
  SvgSeries truth_xy, estimate_xy, saved_xy;
  truth_xy.label = "truth";
  truth_xy.color = "#222222";
  estimate_xy.label = "estimate";
  estimate_xy.color = "#d62728";
  for (const optix::SampleError& s : e.samples) {
    truth_xy.x.push_back(s.T_start_base_truth.x_mm());
    truth_xy.y.push_back(s.T_start_base_truth.y_mm());
    estimate_xy.x.push_back(s.T_start_base_estimate.x_mm());
    estimate_xy.y.push_back(s.T_start_base_estimate.y_mm());
  }
  trajectory.Add(truth_xy);
  trajectory.Add(estimate_xy);
  plots.emplace_back("trajectory.svg", trajectory.Render());

  // Thesis Fig. 51: signed displacement error vs distance, 0.75 % envelope and 5 mm bound.
  const double d_max = e.samples.empty() ? 1.0 : std::max(1.0, e.samples.back().distance_mm);
  SvgPlot translation;
  translation.title = "Translation error vs distance travelled";
  translation.subtitle = subtitle;
  translation.x_label = "distance travelled [mm]";
  translation.y_label = "error [mm]";
  SvgSeries displacement, magnitude, repositioning;
  displacement.label = "displacement error d_est - d_true (eq. 52)";
  displacement.color = "#1f77b4";
  magnitude.label = "position error |t_est - t_true|";
  magnitude.color = "#ff7f0e";
  for (const optix::SampleError& s : e.samples) {
    displacement.x.push_back(s.distance_mm);
    displacement.y.push_back(s.displacement_error_mm);
    magnitude.x.push_back(s.distance_mm);
    magnitude.y.push_back(s.translation_error_mm);
  }
  translation.Add(displacement);
  translation.Add(magnitude);
  if (!e.repositioning.empty()) {
    repositioning.label = "repositioning error";
    repositioning.color = "#2ca02c";
    repositioning.points = true;
    std::size_t k = 0;
    for (const optix::RepositioningSample& r : e.repositioning) {
      while (k < e.samples.size() && e.samples[k].frame < r.frame) ++k;
      if (k == e.samples.size()) break;
      repositioning.x.push_back(e.samples[k].distance_mm);
      repositioning.y.push_back(r.error_mm);
    }
    translation.Add(repositioning);
  }
  SvgSeries envelope_hi, envelope_lo, bound_hi, bound_lo;
  envelope_hi.label = "thesis " + Fixed(thesis.translation_envelope_pct, 2) + " % envelope";
  envelope_hi.color = envelope_lo.color = "#7f7f7f";
  envelope_hi.dashed = envelope_lo.dashed = true;
  envelope_hi.x = envelope_lo.x = {0.0, d_max};
  envelope_hi.y = {0.0, thesis.translation_envelope_pct / 100.0 * d_max};
  envelope_lo.y = {0.0, -thesis.translation_envelope_pct / 100.0 * d_max};
  bound_hi.label = Fixed(thesis.translation_bound_mm, 0) + " mm clinical bound";
  bound_hi.color = bound_lo.color = "#9467bd";
  bound_hi.dashed = bound_lo.dashed = true;
  bound_hi.x = bound_lo.x = {0.0, d_max};
  bound_hi.y = {thesis.translation_bound_mm, thesis.translation_bound_mm};
  bound_lo.y = {-thesis.translation_bound_mm, -thesis.translation_bound_mm};
  // The reference lines set the range only where they are not far beyond the data.
  const bool show_bound = e.max_translation_error_mm > 0.2 * thesis.translation_bound_mm;
  translation.Add(envelope_hi);
  translation.Add(envelope_lo);
  translation.Add(bound_hi, show_bound);
  translation.Add(bound_lo, show_bound);
  plots.emplace_back("translation_error.svg", translation.Render());

  // Thesis Fig. 52: signed rotation error vs cumulative rotation, 5 % envelope and 3.1 deg bound. Runs that hardly
  // turn (< 1 deg) are drawn against distance travelled instead, with the bound only (as Fig. 56).
  const double r_total = e.samples.empty() ? 0.0 : e.samples.back().cumulative_rotation_deg;
  const bool against_rotation = r_total >= 1.0;
  const double x_max = against_rotation ? r_total : d_max;
  SvgPlot rotation;
  rotation.title = against_rotation ? "Rotation error vs cumulative rotation" : "Rotation error vs distance travelled";
  rotation.x_label = against_rotation ? "cumulative rotation [deg]" : "distance travelled [mm]";
  rotation.y_label = "rotation error [deg]";
  rotation.subtitle = subtitle;
  SvgSeries rot;
  rot.label = "rotation error yaw_est - yaw_true";
  rot.color = "#1f77b4";
  for (const optix::SampleError& s : e.samples) {
    rot.x.push_back(against_rotation ? s.cumulative_rotation_deg : s.distance_mm);
    rot.y.push_back(s.rotation_error_deg);
  }
  rotation.Add(rot);
  if (!e.repositioning.empty()) {
    SvgSeries rep;
    rep.label = "repositioning error";
    rep.color = "#2ca02c";
    rep.points = true;
    std::size_t k = 0;
    for (const optix::RepositioningSample& r : e.repositioning) {
      while (k < e.samples.size() && e.samples[k].frame < r.frame) ++k;
      if (k == e.samples.size()) break;
      rep.x.push_back(against_rotation ? e.samples[k].cumulative_rotation_deg : e.samples[k].distance_mm);
      rep.y.push_back(r.error_deg);
    }
    rotation.Add(rep);
  }
  SvgSeries rot_env_hi, rot_env_lo, rot_bound_hi, rot_bound_lo;
  rot_env_hi.label = "thesis " + Fixed(thesis.rotation_envelope_pct, 0) + " % envelope";
  rot_env_hi.color = rot_env_lo.color = "#7f7f7f";
  rot_env_hi.dashed = rot_env_lo.dashed = true;
  rot_env_hi.x = rot_env_lo.x = {0.0, x_max};
  rot_env_hi.y = {0.0, thesis.rotation_envelope_pct / 100.0 * x_max};
  rot_env_lo.y = {0.0, -thesis.rotation_envelope_pct / 100.0 * x_max};
  rot_bound_hi.label = Fixed(thesis.rotation_bound_deg, 1) + " deg clinical bound";
  rot_bound_hi.color = rot_bound_lo.color = "#9467bd";
  rot_bound_hi.dashed = rot_bound_lo.dashed = true;
  rot_bound_hi.x = rot_bound_lo.x = {0.0, x_max};
  rot_bound_hi.y = {thesis.rotation_bound_deg, thesis.rotation_bound_deg};
  rot_bound_lo.y = {-thesis.rotation_bound_deg, -thesis.rotation_bound_deg};
  const bool show_rot_bound = e.max_rotation_error_deg > 0.2 * thesis.rotation_bound_deg;
  if (against_rotation) {
    rotation.Add(rot_env_hi);
    rotation.Add(rot_env_lo);
  }
  rotation.Add(rot_bound_hi, show_rot_bound);
  rotation.Add(rot_bound_lo, show_rot_bound);
  plots.emplace_back("rotation_error.svg", rotation.Render());
  return plots;
}

void PrintMarkdownTable(const std::vector<json>& reports, const std::vector<std::string>& paths,
                        const ThesisFigures& thesis, std::ostream& out) {
  auto condition = [](const json& r, const char* key) -> std::string {
    if (!r.contains("conditions") || !r["conditions"].contains(key)) return "-";
    const json& v = r["conditions"][key];
    if (v.is_string()) return v.get<std::string>();
    if (v.is_array()) {
      std::string text;
      for (const json& item : v) text += (text.empty() ? "" : "+") + (item.is_string() ? item.get<std::string>() : item.dump());
      return text.empty() ? "none" : text;
    }
    return v.dump();
  };
  auto reposition = [](const json& r, const char* key, int decimals) -> std::string {
    if (!r.contains("repositioning_summary")) return "-";
    const json& s = r["repositioning_summary"][key];
    if (!s.contains("n") || s["n"].get<std::size_t>() == 0) return "-";
    return JsonFixed(s["mean"], decimals) + " ± " + JsonFixed(s["sd"], decimals);
  };
  auto rpe = [](const json& r, double length) -> std::string {
    if (!r.contains("rpe")) return "-";
    for (const json& seg : r["rpe"]) {
      if (std::abs(seg["segment_length_mm"].get<double>() - length) < 1e-9 && seg["segments"].get<std::size_t>() > 0) {
        return JsonFixed(seg["translation_pct"]["mean"], 3);
      }
    }
    return "-";
  };
  out << "| run | trajectory | texture | disturbances | mode | path [mm] | transl. drift [%] | transl. envelope [%] "
         "| max transl. [mm] | RPE 500 mm [%] | rot. [deg] | rot. drift [%] | reposition [mm] | reposition [deg] |\n";
  out << "|---|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
  out << "| thesis (Table 10, Fig. 50) | C-arm in sim. OR | OR floor | - | thesis | ≤ 3500 | - | "
      << Fixed(thesis.translation_envelope_pct, 2) << " | " << Fixed(thesis.translation_bound_mm, 0) << " (bound) | - | "
      << Fixed(thesis.rotation_bound_deg, 1) << " (bound) | " << Fixed(thesis.rotation_envelope_pct, 0)
      << " | 1.10 ± 0.07 | 0.17 ± 0.02 |\n";
  for (std::size_t i = 0; i < reports.size(); ++i) {
    const json& r = reports[i];
    std::string run = i < paths.size() ? paths[i] : std::to_string(i);
    if (r.contains("conditions") && r["conditions"].contains("run")) run = condition(r, "run");
    out << "| " << run << " | " << condition(r, "trajectory") << " | " << condition(r, "texture") << " | "
        << condition(r, "disturbances") << " | " << condition(r, "mode") << " | " << JsonFixed(r["path_length_mm"], 0)
        << " | " << JsonFixed(r["translation_drift_pct"], 3) << " | " << JsonFixed(r.value("translation_envelope_pct", json()), 3)
        << " | " << JsonFixed(r["max_translation_error_mm"], 2) << " | " << rpe(r, 500.0) << " | "
        << JsonFixed(r["final_rotation_error_deg"], 3) << " | " << JsonFixed(r["rotation_drift_pct"], 2) << " | "
        << reposition(r, "error_mm", 2) << " | " << reposition(r, "error_deg", 3) << " |\n";
  }

  // Per tracker mode over all runs: the form of the thesis's Table 10 (drift rates) and Fig. 50 (repositioning).
  std::vector<std::string> modes;
  for (const json& r : reports) {
    const std::string mode = condition(r, "mode");
    if (std::find(modes.begin(), modes.end(), mode) == modes.end()) modes.push_back(mode);
  }
  if (reports.size() < 2) return;
  out << "\n| mode | runs | transl. drift [%] mean ± sd (max) | rot. drift [%] mean ± sd (max) "
         "| reposition [mm] mean ± sd | reposition [deg] mean ± sd |\n";
  out << "|---|---:|---:|---:|---:|---:|\n";
  out << "| thesis (Table 10, Fig. 50) | - | ≤ " << Fixed(thesis.translation_envelope_pct, 2) << " | ≤ "
      << Fixed(thesis.rotation_envelope_pct, 0) << " | 1.10 ± 0.07 | 0.17 ± 0.02 |\n";
  for (const std::string& mode : modes) {
    std::vector<double> drift, rot_drift, rep_mm, rep_deg;
    std::size_t runs = 0;
    for (const json& r : reports) {
      if (condition(r, "mode") != mode) continue;
      ++runs;
      if (r["translation_drift_pct"].is_number()) drift.push_back(r["translation_drift_pct"].get<double>());
      if (r["rotation_drift_pct"].is_number()) rot_drift.push_back(r["rotation_drift_pct"].get<double>());
      if (r.contains("repositioning")) {
        for (const json& e : r["repositioning"]) {
          rep_mm.push_back(e["error_mm"].get<double>());
          rep_deg.push_back(e["error_deg"].get<double>());
        }
      }
    }
    auto summary = [](const std::vector<double>& v, int decimals, bool with_max) -> std::string {
      if (v.empty()) return "-";
      const optix::ErrorStats s = optix::ComputeErrorStats(v);
      std::string text = Fixed(s.mean, decimals) + " ± " + Fixed(s.sd, decimals);
      if (with_max) text += " (" + Fixed(s.max, decimals) + ")";
      return text;
    };
    out << "| " << mode << " | " << runs << " | " << summary(drift, 3, true) << " | " << summary(rot_drift, 2, true)
        << " | " << summary(rep_mm, 2, false) << " | " << summary(rep_deg, 3, false) << " |\n";
  }
}

}  // namespace optix_eval
