#include "hand/mesh_io.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <string>
#include <unordered_map>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "hand/hand_mesh.h"
#include "hand/pose_io.h"
#include "hand/webxr_hand.h"
#include "tests/test_util.h"

namespace handfit {
namespace {

constexpr double kRoundTripTolMm = 1e-3;

const Mesh& FistMesh() {
  static const Mesh mesh = [] {
    const HandModel model;
    return PoseHandMesh(BuildHandMesh(model, DefaultPalette()), ForwardKinematics(model, LoadGesture(model, "fist")));
  }();
  return mesh;
}

// For every imported vertex, the original vertex at the same position (a 1 mm hash grid), so
// that the comparison does not depend on the order a format stores vertices in.
std::vector<int> MatchVertices(const Mesh& original, const Mesh& imported, double tol_mm) {
  std::unordered_map<int64_t, std::vector<int>> grid;
  const auto cell = [](const Eigen::Vector3f& p) {
    const auto c = (p.array() / 1.0f).floor().cast<int64_t>();
    return (c.x() * 73856093) ^ (c.y() * 19349663) ^ (c.z() * 83492791);
  };
  for (size_t v = 0; v < original.NumVertices(); ++v) grid[cell(original.positions[v])].push_back(static_cast<int>(v));
  std::vector<int> match(imported.NumVertices(), -1);
  for (size_t v = 0; v < imported.NumVertices(); ++v) {
    const Eigen::Vector3f& p = imported.positions[v];
    double best = tol_mm;
    for (int dx = -1; dx <= 1; ++dx) {
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dz = -1; dz <= 1; ++dz) {
          const auto it = grid.find(cell(p + Eigen::Vector3f(dx, dy, dz)));
          if (it == grid.end()) continue;
          for (int o : it->second) {
            const double d = (original.positions[o] - p).cast<double>().norm();
            if (d <= best) {
              best = d;
              match[v] = o;
            }
          }
        }
      }
    }
  }
  return match;
}

void ExpectRoundTrip(const std::string& extension, bool colours_exact) {
  const auto dir = testing::CreateTestDir();
  const std::string path = (dir / ("fist" + extension)).string();
  const Mesh& mesh = FistMesh();
  ExportMesh(mesh, path);
  const Mesh back = ImportMesh(path);
  ASSERT_EQ(back.NumVertices(), mesh.NumVertices());
  ASSERT_EQ(back.NumTriangles(), mesh.NumTriangles());
  const std::vector<int> match = MatchVertices(mesh, back, kRoundTripTolMm);
  std::vector<int> used(mesh.NumVertices(), 0);
  for (size_t v = 0; v < back.NumVertices(); ++v) {
    ASSERT_GE(match[v], 0) << "imported vertex " << v << " matches no original within " << kRoundTripTolMm << " mm";
    ++used[match[v]];
    EXPECT_EQ(back.labels[v], mesh.labels[match[v]]) << "vertex " << v;
    if (colours_exact) {
      EXPECT_EQ(back.colors[v], mesh.colors[match[v]]) << "vertex " << v;
    }
    EXPECT_NEAR(back.normals[v].norm(), 1.0, 1e-4);
  }
  for (size_t v = 0; v < mesh.NumVertices(); ++v) ASSERT_EQ(used[v], 1) << "original vertex " << v;
  // Triangles map onto the same triangles, with the same orientation (cyclic order).
  const auto canonical = [](int a, int b, int c) {
    while (a > b || a > c) {
      const int t = a;
      a = b, b = c, c = t;
    }
    return std::array<int, 3>{a, b, c};
  };
  std::set<std::array<int, 3>> original;
  for (const Eigen::Vector3i& t : mesh.triangles) original.insert(canonical(t[0], t[1], t[2]));
  for (const Eigen::Vector3i& t : back.triangles) {
    EXPECT_EQ(original.count(canonical(match[t[0]], match[t[1]], match[t[2]])), 1u)
        << "imported triangle not in the original with the same orientation";
  }
}

TEST(MeshIo, GlbRoundTrip) { ExpectRoundTrip(".glb", /*colours_exact=*/true); }
TEST(MeshIo, ObjRoundTrip) { ExpectRoundTrip(".obj", /*colours_exact=*/true); }

TEST(MeshIo, GlbVertexOrderPreserved) {
  const auto dir = testing::CreateTestDir();
  const std::string path = (dir / "fist.glb").string();
  ExportMesh(FistMesh(), path);
  const Mesh back = ImportMesh(path);
  ASSERT_EQ(back.NumVertices(), FistMesh().NumVertices());
  double max_error_mm = 0.0;
  for (size_t v = 0; v < back.NumVertices(); ++v) {
    max_error_mm = std::max(max_error_mm, (back.positions[v] - FistMesh().positions[v]).cast<double>().norm());
  }
  EXPECT_LE(max_error_mm, kRoundTripTolMm);
  EXPECT_EQ(back.triangles, FistMesh().triangles);
}

// Exact spheres have no file form: they are written as icospheres of kExportSphereSubdivisions.
TEST(MeshIo, ExactSpheresAreWrittenAsIcospheres) {
  const HandModel model;
  HandMeshOptions options;
  options.exact_marker_spheres = true;
  const Mesh exact = PoseHandMesh(BuildHandMesh(model, DefaultPalette(), options),
                                  ForwardKinematics(model, LoadGesture(model, "fist")));
  ASSERT_EQ(exact.spheres.size(), 7u);
  const std::filesystem::path dir = testing::CreateTestDir();
  for (const std::string ext : {".glb", ".obj"}) {
    const std::string a = (dir / ("exact" + ext)).string();
    const std::string b = (dir / ("tessellated" + ext)).string();
    ExportMesh(exact, a);
    ExportMesh(TessellateSpheres(exact, kExportSphereSubdivisions), b);
    const Mesh back_a = ImportMesh(a);  // (the files name their own material files: compare content)
    const Mesh back_b = ImportMesh(b);
    EXPECT_EQ(back_a.positions, back_b.positions) << ext;
    EXPECT_EQ(back_a.labels, back_b.labels) << ext;
    EXPECT_EQ(back_a.triangles, back_b.triangles) << ext;
    EXPECT_EQ(back_a.NumTriangles(), exact.NumTriangles() + 7 * 1280) << ext;
  }
}

TEST(MeshIo, BadExtensionIsAClearError) {
  const auto dir = testing::CreateTestDir();
  try {
    ExportMesh(FistMesh(), (dir / "hand.stl").string());
    FAIL() << "expected an error";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr(".stl"));
    EXPECT_THAT(e.what(), ::testing::HasSubstr(".glb"));
  }
  EXPECT_THROW(ExportMesh(FistMesh(), (dir / "hand").string()), std::invalid_argument);
}

TEST(MeshIo, UnwritablePathIsAClearError) {
  try {
    ExportMesh(FistMesh(), "/nonexistent_dir_handfit/sub/hand.glb");
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("/nonexistent_dir_handfit/sub/hand.glb"));
  }
}

TEST(MeshIo, InconsistentMeshIsRejected) {
  const auto dir = testing::CreateTestDir();
  Mesh mesh = FistMesh();
  mesh.triangles[0][1] = static_cast<int>(mesh.NumVertices());
  EXPECT_THROW(ExportMesh(mesh, (dir / "bad.glb").string()), std::invalid_argument);
  mesh = FistMesh();
  mesh.colors.pop_back();
  EXPECT_THROW(ExportMesh(mesh, (dir / "bad.glb").string()), std::invalid_argument);
}

TEST(MeshIo, MissingOrGarbageFileIsAClearError) {
  const auto dir = testing::CreateTestDir();
  EXPECT_THROW(ImportMesh((dir / "missing.glb").string()), std::runtime_error);
  const std::string garbage = (dir / "garbage.glb").string();
  std::ofstream(garbage) << "not a mesh";
  try {
    ImportMesh(garbage);
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("garbage.glb"));
  }
}

// Runs a shell command, returns its stdout.
std::string Capture(const std::string& command) {
  std::string out;
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return out;
  char buffer[4096];
  size_t n;
  while ((n = std::fread(buffer, 1, sizeof(buffer), pipe)) > 0) out.append(buffer, n);
  pclose(pipe);
  return out;
}

TEST(PoseCli, ExportsFistGlbThatAssimpReads) {
  const auto dir = testing::CreateTestDir();
  const std::string path = (dir / "fist.glb").string();
  const testing::CliResult result = testing::RunCli("pose --gesture fist --out " + path);
  ASSERT_EQ(result.exit_code, 0) << result.output;
  const Mesh back = ImportMesh(path);
  EXPECT_EQ(back.NumVertices(), FistMesh().NumVertices());
  if (std::system("command -v assimp > /dev/null 2>&1") != 0) GTEST_SKIP() << "assimp command-line tool not installed";
  const std::string info = Capture("assimp info " + path + " 2>/dev/null");
  std::smatch m;
  ASSERT_TRUE(std::regex_search(info, m, std::regex("Vertices:\\s+([0-9]+)"))) << info;
  EXPECT_EQ(std::stoul(m[1].str()), FistMesh().NumVertices()) << info;
}

TEST(PoseCli, ObjAndMarkerRadius) {
  const auto dir = testing::CreateTestDir();
  const std::string path = (dir / "open.obj").string();
  const testing::CliResult result = testing::RunCli("pose --gesture open --marker-radius 7 --out " + path);
  ASSERT_EQ(result.exit_code, 0) << result.output;
  const Mesh back = ImportMesh(path);
  const HandModel model;
  const HandKinematics kin = ForwardKinematics(model, LoadGesture(model, "open"));
  for (size_t v = 0; v < back.NumVertices(); ++v) {
    if (back.labels[v] != kLabelFirstMarker + kThumbTip) continue;
    EXPECT_NEAR((back.positions[v].cast<double>() - kin.markers[kThumbTip]).norm(), 7.0, 1e-3);
  }
}

TEST(PoseCli, ExportsTheWebXrHand) {
  if (!std::filesystem::exists(DefaultWebXrHandPath())) {
    GTEST_SKIP() << "WebXR hand not found at " << DefaultWebXrHandPath() << " (run assets/fetch-webxr-hand.sh)";
  }
  const auto dir = testing::CreateTestDir();
  const std::string path = (dir / "ok.glb").string();
  const testing::CliResult result = testing::RunCli("pose --gesture ok --mesh webxr-right --out " + path);
  ASSERT_EQ(result.exit_code, 0) << result.output;
  const Mesh back = ImportMesh(path);
  EXPECT_EQ(back.NumVertices(), 1360u + kNumMarkers * 162u);
}

TEST(PoseCli, BadOutputsGiveNonZeroExit) {
  const auto dir = testing::CreateTestDir();
  testing::CliResult result = testing::RunCli("pose --gesture fist --out " + (dir / "x.ply").string());
  EXPECT_NE(result.exit_code, 0);
  EXPECT_THAT(result.output, ::testing::HasSubstr(".ply"));
  result = testing::RunCli("pose --gesture fist --out /nonexistent_dir_handfit/x.glb");
  EXPECT_NE(result.exit_code, 0);
  EXPECT_THAT(result.output, ::testing::HasSubstr("/nonexistent_dir_handfit/x.glb"));
  result = testing::RunCli("pose --gesture fist --mesh teapot --out " + (dir / "x.glb").string());
  EXPECT_NE(result.exit_code, 0);
  EXPECT_THAT(result.output, ::testing::HasSubstr("teapot"));
  result = testing::RunCli("pose --gesture fist --marker-radius -1 --out " + (dir / "x.glb").string());
  EXPECT_NE(result.exit_code, 0);
  EXPECT_THAT(result.output, ::testing::HasSubstr("marker radius"));
}

}  // namespace
}  // namespace handfit
