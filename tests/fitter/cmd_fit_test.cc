// `handfit fit` and `handfit solution-functions` end to end (runs the CLI).

#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include "core/json_io.h"
#include "fitter/fitter.h"
#include "tests/fitter/fit_test_util.h"
#include "tests/test_util.h"

namespace handfit {
namespace {

using testing::CreateTestDir;
using testing::RunCli;

std::string ReadText(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST(CmdFit, ReturnsTheAnglesThePoseCommandWasGiven) {
  const auto dir = CreateTestDir();
  const auto markers = dir / "markers.json", out = dir / "fit.json";
  ASSERT_EQ(RunCli("pose --gesture victory --markers-out " + markers.string()).exit_code, 0);
  for (const std::string method : {"paper", "exact", "refined", "generic"}) {
    const auto r = RunCli("fit --markers " + markers.string() + " --method " + method + " --out " + out.string());
    ASSERT_EQ(r.exit_code, 0) << r.output;
    const Json fit = ReadJsonFile(out.string());
    const Json given = ReadJsonFile(markers.string())["pose"]["angles_deg"];
    EXPECT_EQ(fit["method"], method);
    // paper is approximate by design; generic may stop in a nearby local minimum.
    if (method == "paper" || method == "generic") continue;
    for (const auto& [name, value] : given.items()) {
      EXPECT_NEAR(fit["angles_deg"][name].get<double>(), value.get<double>(), 0.1) << method << " " << name;
    }
    EXPECT_LT(fit["error_rate"].get<double>(), 1e-4);
    EXPECT_EQ(fit["keypoints_mm"].size(), 21u);
  }
}

TEST(CmdFit, BatchWithOneBadLineFitsTheOthers) {
  const auto dir = CreateTestDir();
  const HandModel model;
  std::ofstream in(dir / "batch.jsonl");
  for (int i = 0; i < 50; ++i) {
    Rng rng = RngForItem(3, static_cast<uint64_t>(i));
    const MarkerSet m = testing::MarkersOf(model, testing::RandomPose(model, rng));
    if (i == 7) {
      in << "{\"units\": \"mm\", \"markers\": {\"wrist\": [1, 2\n";  // malformed
    } else if (i == 8) {
      in << "{\"units\": \"furlong\", \"markers\": {}}\n";
    } else if (i == 9) {
      Json j = MarkerSetToJson(m);
      j["markers"]["index"] = {1.0, "NaN", 3.0};
      in << j.dump() << "\n";
    } else {
      in << MarkerSetToJson(m).dump() << "\n";
    }
  }
  in.close();
  const auto r = RunCli("fit --markers " + (dir / "batch.jsonl").string() + " --out " + (dir / "out.jsonl").string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  std::istringstream lines(ReadText(dir / "out.jsonl"));
  std::string line;
  int n = 0;
  while (std::getline(lines, line)) {
    const Json j = Json::parse(line);
    ++n;
    EXPECT_EQ(j["line"].get<int>(), n);
    if (n >= 8 && n <= 10) {
      EXPECT_EQ(j["status"], "error") << line;
      EXPECT_FALSE(j["message"].get<std::string>().empty());
    } else {
      EXPECT_EQ(j["status"], "ok") << line.substr(0, 200);
      EXPECT_EQ(line.find("NaN"), std::string::npos);  // a fitted line never carries a NaN
    }
  }
  EXPECT_EQ(n, 50);
  EXPECT_NE(ReadText(dir / "out.jsonl").find("furlong"), std::string::npos);
}

TEST(CmdFit, BadInputsFailClearly) {
  const auto dir = CreateTestDir();
  const auto out = (dir / "out.json").string();
  auto r = RunCli("fit --markers " + (dir / "missing.json").string() + " --out " + out);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("missing.json"), std::string::npos) << r.output;
  std::ofstream(dir / "bad.json") << "{not json";
  r = RunCli("fit --markers " + (dir / "bad.json").string() + " --out " + out);
  EXPECT_NE(r.exit_code, 0);
  std::ofstream(dir / "units.json") << R"({"units": "inch", "markers": {}})";
  r = RunCli("fit --markers " + (dir / "units.json").string() + " --out " + out);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("inch"), std::string::npos) << r.output;
  ASSERT_EQ(RunCli("pose --gesture fist --markers-out " + (dir / "m.json").string()).exit_code, 0);
  r = RunCli("fit --markers " + (dir / "m.json").string() + " --method magic --out " + out);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("magic"), std::string::npos) << r.output;
  r = RunCli("fit --markers " + (dir / "m.json").string() + " --hand-scale big --out " + out);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("big"), std::string::npos) << r.output;
  // Coincident wrist and palm markers: a failed fit, reported, non-zero exit, no NaN.
  std::ofstream(dir / "coincident.json")
      << R"({"units":"mm","markers":{"wrist":[0,0,0],"palm":[0,0,0],"thumb":[1,2,3],"index":[100,0,0],"middle":[100,10,0],"ring":[100,20,0],"little":[90,30,0]}})";
  r = RunCli("fit --markers " + (dir / "coincident.json").string() + " --out " + out);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("coincident"), std::string::npos) << r.output;
  EXPECT_EQ(ReadText(out).find("NaN"), std::string::npos);
}

TEST(CmdFit, HandScaleAutoRecoversAScaledHand) {
  const auto dir = CreateTestDir();
  ASSERT_EQ(RunCli("pose --gesture point --hand-scale 1.2 --markers-out " + (dir / "m.json").string()).exit_code, 0);
  const auto r = RunCli("fit --markers " + (dir / "m.json").string() + " --hand-scale auto --out " + (dir / "f.json").string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const Json fit = ReadJsonFile((dir / "f.json").string());
  EXPECT_NEAR(fit["hand_scale"].get<double>(), 1.2, 1e-6);
  EXPECT_LT(fit["error_rate"].get<double>(), 1e-4);
}

TEST(CmdSolutionFunctions, RegeneratesTheShippedCoefficients) {
  const auto dir = CreateTestDir();
  const auto r = RunCli("solution-functions --out " + (dir / "sf.json").string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const Json fresh = ReadJsonFile((dir / "sf.json").string());
  const Json shipped = ReadJsonFile(std::string(HANDFIT_ASSETS_DIR) + "/solution_functions.json");
  for (const auto& [finger, coeffs] : shipped["fingers"].items()) {
    for (const auto& [key, value] : coeffs.items()) {
      if (!value.is_array()) continue;
      for (size_t i = 0; i < value.size(); ++i) {
        EXPECT_NEAR(fresh["fingers"][finger][key][i].get<double>(), value[i].get<double>(),
                    1e-9 * (1 + std::abs(value[i].get<double>())))
            << finger << " " << key;
      }
    }
  }
}

}  // namespace
}  // namespace handfit
