// optix-eval end to end: runs the tool on small generated files and checks report.json against hand-computed
// values, the plots, the Optotrak and table subcommands, and the documented exit codes for bad input.
#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <string>
#include <vector>

#include <sys/wait.h>
#include <unistd.h>

#ifndef OPTIX_EVAL_EXE
#error "OPTIX_EVAL_EXE must name the optix-eval executable"
#endif

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

struct Run {
  int code = -1;
  std::string out, err;
};

std::string Slurp(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

/// A scratch directory for one test case, removed afterwards.
struct Scratch {
  fs::path dir;
  explicit Scratch(const std::string& tag) {
    dir = fs::temp_directory_path() / ("optix_test_optix_eval_" + tag + "_" + std::to_string(::getpid()));
    fs::remove_all(dir);
    fs::create_directories(dir);
  }
  ~Scratch() {
    std::error_code ec;
    fs::remove_all(dir, ec);
  }
  std::string Path(const std::string& name) const { return (dir / name).string(); }
  std::string Write(const std::string& name, const std::string& text) const {
    std::ofstream(dir / name) << text;
    return Path(name);
  }
  /// Runs optix-eval with `args` (already quoted where needed).
  Run Eval(const std::string& args) const {
    const std::string out = Path("stdout.txt"), err = Path("stderr.txt");
    const std::string command = std::string("\"") + OPTIX_EVAL_EXE + "\" " + args + " >\"" + out + "\" 2>\"" + err + "\"";
    const int status = std::system(command.c_str());
    Run run;
    run.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    run.out = Slurp(out);
    run.err = Slurp(err);
    return run;
  }
};

/// CSV text of poses (x_mm, y_mm, yaw_deg) per frame, with optional extra columns like optix-track writes.
std::string Csv(const std::vector<std::array<double, 3>>& poses, bool tracker_columns) {
  std::ostringstream s;
  s << std::setprecision(12);
  s << "frame,t_s,x_mm,y_mm,yaw_deg" << (tracker_columns ? ",status,mode\n" : "\n");
  for (std::size_t i = 0; i < poses.size(); ++i) {
    s << i << ',' << i / 30.0 << ',' << poses[i][0] << ',' << poses[i][1] << ',' << poses[i][2]
      << (tracker_columns ? ",ok,relative\n" : "\n");
  }
  return s.str();
}

json ReadJson(const std::string& path) {
  std::ifstream in(path);
  return json::parse(in);
}

}  // namespace

TEST_CASE("optix-eval: straight line with a 1 % scale error", "[optix_eval]") {
  Scratch s("line");
  std::vector<std::array<double, 3>> truth, estimate;
  for (int i = 0; i <= 100; ++i) {
    truth.push_back({0.0, 10.0 * i, 0.0});
    estimate.push_back({0.0, 10.1 * i, 0.0});
  }
  s.Write("groundtruth.csv", Csv(truth, false));
  s.Write("poses.csv", Csv(estimate, true));
  s.Write("manifest.json", R"({"seed": 3, "trajectory": {"kind": "straight", "speed_mm_s": 40},
                               "fps": 8, "texture": {"kind": "vinyl"}, "disturbances": {"tilt": false, "blur": true}})");
  const Run run = s.Eval("--truth " + s.Path("groundtruth.csv") + " --estimate " + s.Path("poses.csv") +
                         " --report " + s.Path("report.json") + " --plot " + s.Path("plots") + " --condition mode=optix");
  INFO(run.err);
  REQUIRE(run.code == 0);
  CHECK(run.out.find("translation drift [% of distance]") != std::string::npos);
  const json r = ReadJson(s.Path("report.json"));
  CHECK(r["path_length_mm"].get<double>() == Approx(1000.0));
  CHECK(r["cumulative_rotation_deg"].get<double>() == Approx(0.0).margin(1e-9));
  CHECK(r["final_translation_error_mm"].get<double>() == Approx(10.0));
  CHECK(r["translation_drift_pct"].get<double>() == Approx(1.0));
  CHECK(r["max_translation_error_mm"].get<double>() == Approx(10.0));
  CHECK(r["final_rotation_error_deg"].get<double>() == Approx(0.0).margin(1e-9));
  CHECK(r["rotation_drift_pct"].is_null());
  REQUIRE(r["rpe"].size() == 4);
  CHECK(r["rpe"][0]["segment_length_mm"].get<double>() == 100.0);
  CHECK(r["rpe"][0]["translation_pct"]["mean"].get<double>() == Approx(1.0));
  CHECK(r["rpe"][3]["segments"].get<int>() == 1);
  CHECK(r["repositioning"].empty());
  // ASTM F2554 style statistics: error 0.1 mm per frame, i = 0..100.
  const json& t = r["errors"]["translation_mm"];
  CHECK(t["n"].get<int>() == 101);
  CHECK(t["mean"].get<double>() == Approx(5.0));
  CHECK(t["max"].get<double>() == Approx(10.0));
  CHECK(t["rms"].get<double>() == Approx(std::sqrt(0.01 * 100.0 * 101.0 * 201.0 / 6.0 / 101.0)));
  // Conditions from the manifest beside the truth file, plus --condition.
  CHECK(r["conditions"]["trajectory"] == "straight");
  CHECK(r["conditions"]["texture"] == "vinyl");
  CHECK(r["conditions"]["fps"] == 8);
  CHECK(r["conditions"]["speed_mm_s"] == 40);
  CHECK(r["conditions"]["disturbances"] == json::array({"blur"}));
  CHECK(r["conditions"]["mode"] == "optix");
  CHECK(r["thesis"]["translation_drift_within_envelope"] == false);
  for (const char* plot : {"trajectory.svg", "translation_error.svg", "rotation_error.svg"}) {
    const std::string svg = Slurp(fs::path(s.Path("plots")) / plot);
    CHECK(svg.rfind("<svg", 0) == 0);
    CHECK(svg.find("</svg>") != std::string::npos);
  }
  CHECK(Slurp(fs::path(s.Path("plots")) / "translation_error.svg").find("0.75 % envelope") != std::string::npos);
  CHECK(Slurp(fs::path(s.Path("plots")) / "rotation_error.svg").find("3.1 deg clinical bound") != std::string::npos);
}

TEST_CASE("optix-eval: rotation with a known bias, TUM estimate", "[optix_eval]") {
  Scratch s("rotation");
  std::vector<std::array<double, 3>> truth;
  std::ostringstream tum;
  tum << std::setprecision(12);
  for (int i = 0; i <= 40; ++i) {
    truth.push_back({0.0, 0.0, 1.5 * i});  // turn on the spot to 60 degrees
    const double yaw = 1.05 * 1.5 * i * M_PI / 180.0;  // 5 % too much
    tum << i / 30.0 << " 0 0 0 0 0 " << std::sin(yaw / 2) << ' ' << std::cos(yaw / 2) << '\n';
  }
  s.Write("truth.csv", Csv(truth, false));
  s.Write("poses.tum", tum.str());
  const Run run = s.Eval("--truth " + s.Path("truth.csv") + " --estimate " + s.Path("poses.tum") + " --report " +
                         s.Path("report.json") + " --quiet");
  INFO(run.err);
  REQUIRE(run.code == 0);
  CHECK(run.out.empty());
  const json r = ReadJson(s.Path("report.json"));
  CHECK(r["inputs"]["association"] == "time");
  CHECK(r["samples"]["associated"].get<int>() == 41);
  CHECK(r["cumulative_rotation_deg"].get<double>() == Approx(60.0));
  CHECK(r["final_rotation_error_deg"].get<double>() == Approx(3.0).epsilon(1e-6));
  CHECK(r["rotation_drift_pct"].get<double>() == Approx(5.0).epsilon(1e-6));
  CHECK(r["path_length_mm"].get<double>() == Approx(0.0).margin(1e-9));
  CHECK(r["translation_drift_pct"].is_null());
  CHECK(r["conditions"].empty());  // no manifest beside the truth
}

TEST_CASE("optix-eval: a return to a saved point", "[optix_eval]") {
  Scratch s("return");
  // Out 300 mm along +x and back; the estimate drifts +1 % of distance in y.
  std::vector<std::array<double, 3>> truth, estimate;
  std::vector<double> xs(3, 0.0);
  for (int k = 1; k <= 30; ++k) xs.push_back(10.0 * k);
  for (int k = 29; k >= 0; --k) xs.push_back(10.0 * k);
  xs.push_back(0.0);
  xs.push_back(0.0);
  double travelled = 0.0;
  for (std::size_t i = 0; i < xs.size(); ++i) {
    if (i > 0) travelled += std::abs(xs[i] - xs[i - 1]);
    truth.push_back({xs[i], 0.0, 0.0});
    estimate.push_back({xs[i], 0.01 * travelled, 0.0});
  }
  s.Write("truth.csv", Csv(truth, false));
  s.Write("poses.csv", Csv(estimate, true));
  s.Write("events.txt", "# saved at the start, targeted on the way back\n1 save origin\n40 target origin\n");
  const Run run = s.Eval("--truth " + s.Path("truth.csv") + " --estimate " + s.Path("poses.csv") + " --events " +
                         s.Path("events.txt") + " --report " + s.Path("report.json"));
  INFO(run.err);
  REQUIRE(run.code == 0);
  CHECK(run.out.find("at 'origin': 6.000 +- 0.000 mm") != std::string::npos);
  const json r = ReadJson(s.Path("report.json"));
  // Frames 62, 63, 64 are back at x = 0 after 600 mm of travel: 6 mm off in y.
  REQUIRE(r["repositioning"].size() == 3);
  CHECK(r["repositioning"][0]["frame"] == 62);
  for (const json& entry : r["repositioning"]) {
    CHECK(entry["error_mm"].get<double>() == Approx(6.0));
    CHECK(entry["error_deg"].get<double>() == Approx(0.0).margin(1e-9));
    CHECK(entry["targeted"] == true);
    CHECK(entry["name"] == "origin");
  }
  CHECK(r["repositioning_summary"]["error_mm"]["mean"].get<double>() == Approx(6.0));
  CHECK(r["repositioning_summary"]["by_position"][0]["name"] == "origin");

  // The table subcommand over this report.
  const Run table = s.Eval("table " + s.Path("report.json"));
  REQUIRE(table.code == 0);
  CHECK(table.out.find("| thesis (Table 10, Fig. 50)") != std::string::npos);
  CHECK(table.out.find("6.00 ± 0.00") != std::string::npos);

  // Two modes: one row each, and a per-mode summary over all runs.
  REQUIRE(s.Eval("--truth " + s.Path("truth.csv") + " --estimate " + s.Path("truth.csv") + " --events " +
                 s.Path("events.txt") + " --quiet --condition mode=perfect --report " + s.Path("perfect.json"))
              .code == 0);
  const Run both = s.Eval("table " + s.Path("report.json") + " " + s.Path("perfect.json"));
  REQUIRE(both.code == 0);
  CHECK(both.out.find("| perfect | 1 | 0.000 ± 0.000 (0.000) |") != std::string::npos);
  CHECK(both.out.find("| - | 1 | 1.000 ± 0.000 (1.000) |") != std::string::npos);  // no mode condition
  CHECK(s.Eval("table " + s.Path("events.txt")).code == 3);
}

TEST_CASE("optix-eval optotrak: markers of a known motion", "[optix_eval]") {
  Scratch s("optotrak");
  // Optotrak frame = floor frame shifted down 2 m and turned 30 degrees about z; markers 900 mm above the floor.
  const double c = std::cos(M_PI / 6), sn = std::sin(M_PI / 6);
  auto to_g = [&](double x, double y, double z) {
    return std::array<double, 3>{c * x - sn * y + 100.0, sn * x + c * y - 50.0, z - 2000.0};
  };
  std::ostringstream markers;
  markers << std::setprecision(12);
  markers << "frame,t_s,m1_x_mm,m1_y_mm,m1_z_mm,m2_x_mm,m2_y_mm,m2_z_mm,m3_x_mm,m3_y_mm,m3_z_mm\n";
  const double body[3][3] = {{100, 0, 900}, {-100, 0, 920}, {0, 150, 880}};
  for (int i = 0; i <= 10; ++i) {
    const double bx = 20.0 * i, by = 5.0 * i, yaw = 2.0 * i * M_PI / 180.0;  // base pose on the floor
    markers << i << ',' << 0.01 * i;
    for (const auto& m : body) {
      const auto g = to_g(bx + std::cos(yaw) * m[0] - std::sin(yaw) * m[1], by + std::sin(yaw) * m[0] + std::cos(yaw) * m[1], m[2]);
      markers << ',' << g[0] << ',' << g[1] << ',' << g[2];
    }
    markers << '\n';
  }
  std::ostringstream floor;
  floor << std::setprecision(12);
  floor << "x_mm,y_mm,z_mm\n";
  for (double x : {-1000.0, 0.0, 1000.0}) {
    for (double y : {-1000.0, 1000.0}) {
      const auto g = to_g(x, y, 0.0);
      floor << g[0] << ',' << g[1] << ',' << g[2] << '\n';
    }
  }
  s.Write("markers.csv", markers.str());
  s.Write("floor.csv", floor.str());
  const auto ref = to_g(0.0, 0.0, 50.0);  // the camera, above the base origin
  std::ostringstream reference;
  reference << std::setprecision(12);
  reference << ref[0] << ',' << ref[1] << ',' << ref[2];
  const Run run = s.Eval("optotrak --markers " + s.Path("markers.csv") + " --floor " + s.Path("floor.csv") +
                         " --output " + s.Path("gt.csv") + " --reference " + reference.str());
  INFO(run.err);
  REQUIRE(run.code == 0);
  CHECK(run.out.find("6 of 6 points") != std::string::npos);
  // Marker 2 -> marker 1 is the body's +x, so no heading offset is needed.
  std::ifstream in(s.Path("gt.csv"));
  std::string line;
  std::getline(in, line);
  CHECK(line == "frame,t_s,x_mm,y_mm,yaw_deg");
  int rows = 0;
  while (std::getline(in, line)) {
    int frame = 0;
    double t = 0, x = 0, y = 0, yaw = 0;
    REQUIRE(std::sscanf(line.c_str(), "%d,%lf,%lf,%lf,%lf", &frame, &t, &x, &y, &yaw) == 5);
    CHECK(x == Approx(20.0 * frame).margin(1e-3));
    CHECK(y == Approx(5.0 * frame).margin(1e-3));
    CHECK(yaw == Approx(2.0 * frame).margin(1e-5));
    ++rows;
  }
  CHECK(rows == 11);

  // And the result evaluates against itself with zero error.
  const Run self = s.Eval("--truth " + s.Path("gt.csv") + " --estimate " + s.Path("gt.csv") + " --quiet --report " +
                          s.Path("self.json"));
  REQUIRE(self.code == 0);
  CHECK(ReadJson(s.Path("self.json"))["max_translation_error_mm"].get<double>() == Approx(0.0).margin(1e-9));

  // Collinear floor points: nothing to fit.
  s.Write("line.csv", "x_mm,y_mm,z_mm\n0,0,0\n1,1,1\n2,2,2\n");
  const Run degenerate = s.Eval("optotrak --markers " + s.Path("markers.csv") + " --floor " + s.Path("line.csv") +
                                " --output " + s.Path("x.csv"));
  CHECK(degenerate.code == 4);
  CHECK(degenerate.err.find("line.csv") != std::string::npos);
  const Run bad_ref = s.Eval("optotrak --markers " + s.Path("markers.csv") + " --floor " + s.Path("floor.csv") +
                             " --output " + s.Path("x.csv") + " --reference 1,2");
  CHECK(bad_ref.code == 2);
}

TEST_CASE("optix-eval: bad input gives one-line errors and documented exit codes", "[optix_eval]") {
  Scratch s("errors");
  std::vector<std::array<double, 3>> poses = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}};
  const std::string truth = s.Write("truth.csv", Csv(poses, false));

  SECTION("help and version: 0") {
    const Run help = s.Eval("--help");
    CHECK(help.code == 0);
    CHECK(help.out.find("Exit codes") != std::string::npos);
    CHECK(s.Eval("--version").code == 0);
  }
  SECTION("bad command line: 2") {
    CHECK(s.Eval("--truth " + truth).code == 2);  // no --estimate
    CHECK(s.Eval("--truth " + truth + " --estimate " + truth + " --bogus").code == 2);
    CHECK(s.Eval("--truth " + truth + " --estimate " + truth + " --condition novalue").code == 2);
    CHECK(s.Eval("--truth " + truth + " --estimate " + truth + " --return-radius-mm -1").code == 2);
  }
  SECTION("missing or malformed input: 3, naming the file and line") {
    const Run missing = s.Eval("--truth " + s.Path("absent.csv") + " --estimate " + truth);
    CHECK(missing.code == 3);
    CHECK(missing.err.find("absent.csv: cannot open") != std::string::npos);
    const std::string bad = s.Write("bad.csv", "frame,t_s,x_mm,y_mm,yaw_deg\n0,0,0,0,0\n1,0.1,1,zero,0\n");
    const Run malformed = s.Eval("--truth " + truth + " --estimate " + bad);
    CHECK(malformed.code == 3);
    CHECK(malformed.err.find("bad.csv:3: y_mm 'zero' is not a number") != std::string::npos);
    CHECK(std::count(malformed.err.begin(), malformed.err.end(), '\n') == 1);
    const std::string events = s.Write("events.txt", "5 teleport home\n");
    const Run bad_events = s.Eval("--truth " + truth + " --estimate " + truth + " --events " + events);
    CHECK(bad_events.code == 3);
    CHECK(bad_events.err.find("events.txt:1: unknown command 'teleport'") != std::string::npos);
    const std::string dup = s.Write("dup.csv", "frame,t_s,x_mm,y_mm,yaw_deg\n0,0,0,0,0\n0,0,0,0,0\n");
    const Run duplicate = s.Eval("--truth " + truth + " --estimate " + dup);
    CHECK(duplicate.code == 3);
    CHECK(duplicate.err.find("dup.csv") != std::string::npos);
    const std::string manifest = s.Write("broken.json", "{not json");
    CHECK(s.Eval("--truth " + truth + " --estimate " + truth + " --manifest " + manifest).code == 3);
  }
  SECTION("no common frames: 4") {
    const std::string later = s.Write("later.csv", "frame,t_s,x_mm,y_mm,yaw_deg\n10,1,0,0,0\n11,1.1,0,0,0\n");
    const Run none = s.Eval("--truth " + truth + " --estimate " + later);
    CHECK(none.code == 4);
    CHECK(none.err.find("later.csv: no pose matches") != std::string::npos);
  }
  SECTION("unwritable report: 5") {
    const Run unwritable = s.Eval("--truth " + truth + " --estimate " + truth + " --report " +
                                  s.Path("no/such/dir/report.json"));
    CHECK(unwritable.code == 5);
    CHECK(unwritable.err.find("report.json: cannot write") != std::string::npos);
  }
}

TEST_CASE("optix-eval: conditions from an optix-sim style manifest", "[optix_eval]") {
  Scratch s("manifest");
  std::vector<std::array<double, 3>> poses = {{0, 0, 0}, {10, 0, 0}, {20, 0, 0}};
  s.Write("truth.csv", Csv(poses, false));
  s.Write("other.json", R"({"fps": 8, "texture": {"kind": "epoxy", "seed": 99},
      "trajectory": {"kind": "oblique", "speed_mm_s": 40, "seed": 5},
      "disturbances": {"seed": 7, "floor": {"wave_amplitude_mm": 0, "wave_length_mm": 600},
                       "tilt": {"static_tilt_deg": 0.7, "static_azimuth_deg": 30, "wobble_amplitude_deg": 0},
                       "lighting": {"flicker_amplitude": 0, "hot_spots": 2},
                       "frames": {"drop_probability": 0, "duplicate_probability": 0}}})");
  const Run run = s.Eval("--truth " + s.Path("truth.csv") + " --estimate " + s.Path("truth.csv") + " --manifest " +
                         s.Path("other.json") + " --quiet --report -");
  INFO(run.err);
  REQUIRE(run.code == 0);
  const json r = json::parse(run.out);
  CHECK(r["conditions"]["trajectory"] == "oblique");
  CHECK(r["conditions"]["texture"] == "epoxy");
  CHECK(r["conditions"]["speed_mm_s"] == 40);
  CHECK(r["conditions"]["disturbances"] == json::array({"lighting", "tilt"}));
  CHECK_FALSE(r["conditions"].contains("seed"));  // only a top-level seed is the run's seed
  CHECK(r["manifest"]["fps"] == 8);
}
