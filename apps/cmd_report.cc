// handfit report: run every experiment of the paper reproduction and write the HTML report.

#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "apps/commands.h"
#include "apps/hand_cli.h"
#include "core/parse_number.h"
#include "reports/report.h"

namespace handfit::cli {
namespace {

struct ReportArgs {
  std::string out = "report";
  bool quick = false;
  std::string seed = "1";  // parsed by ParseUnsigned: CLI11 would wrap "-5" to 2^64 - 5
  int noise_trials = 0;
  int sweep_trials = 0;
  int fixed_gesture_trials = 0;
  int e2e_frames = 0;
  std::string marker_noise = "cube";
  std::vector<std::string> only;
  std::string baseline;
  std::string thresholds = DefaultThresholdsFile();
  HandArgs hand;
};

}  // namespace

void RegisterReportCommand(CLI::App& app) {
  auto args = std::make_shared<ReportArgs>();
  CLI::App* cmd = app.add_subcommand(
      "report", "Run the paper's experiments (Figs. 3, 9-15, timing, gesture recognition, end to end) and write "
                "DIR/index.html, DIR/metrics.json and the gnuplot PNG figures");
  cmd->add_option("--out", args->out, "output folder")->capture_default_str();
  cmd->add_flag("--quick", args->quick, "fewer trials, same code (CI)");
  cmd->add_option("--seed", args->seed, "seed of every random draw (an integer in [0, 2^64 - 1])")
      ->capture_default_str();
  cmd->add_option("--noise-trials", args->noise_trials,
                  "trials per noise level of Figs. 10-11 (default: 1000, quick 100)");
  cmd->add_option("--sweep-trials", args->sweep_trials, "trials per level of the 0-10 mm sweep (default: 200, quick 30)");
  cmd->add_option("--fixed-gesture-trials", args->fixed_gesture_trials,
                  "noise trials per gesture and level with one fixed pose, the paper's literal protocol "
                  "(default: 1000, quick 20)");
  cmd->add_option("--e2e-frames", args->e2e_frames, "rendered frames of the end-to-end accuracy run (default: 120, quick 12)");
  cmd->add_option("--marker-noise", args->marker_noise,
                  "how marker noise 'within L mm' is drawn, in every marker-noise experiment: cube (uniform in "
                  "[-L, L] per axis), half-cube ([-L/2, L/2]), ball (uniform, radius L), gaussian (sigma L)")
      ->capture_default_str();
  AddHandOptions(cmd, &args->hand);
  cmd->add_option(
         "--only", args->only,
         "run only these sections (comma-separated ids: fig3 fig12 fig13 noise fig15 rotations timing gestures fig14 "
         "e2e_accuracy e2e_gestures e2e_speed); the others are shown as not selected")
      ->delimiter(',');
  cmd->add_option("--baseline", args->baseline,
                  "an earlier report (folder or metrics.json): the page opens with the changes since it, every "
                  "bounded metric is printed beside it, and a crossed regression bound makes the exit non-zero");
  cmd->add_option("--thresholds", args->thresholds, "the regression bounds --baseline checks against")
      ->capture_default_str();
  cmd->callback([args] {
    ReportOptions options;
    options.out_dir = args->out;
    options.quick = args->quick;
    options.seed = ParseUnsigned(args->seed, "report: --seed");
    options.noise_trials = args->noise_trials;
    options.sweep_trials = args->sweep_trials;
    options.fixed_gesture_trials = args->fixed_gesture_trials;
    options.e2e_frames = args->e2e_frames;
    options.only = args->only;
    options.baseline = args->baseline;
    options.thresholds_file = args->thresholds;
    options.marker_noise = NoiseDistributionFromName(args->marker_noise);
    const HandModel hand = HandModelFromCli("report", args->hand);
    options.hand_shape = hand.shape();
    options.hand_side = hand.side();
    options.command = "handfit report --out " + args->out + (args->quick ? " --quick" : "") + " --seed " +
                      std::to_string(options.seed);
    // Every option given, so the page's command line reproduces the run.
    if (args->noise_trials > 0) options.command += " --noise-trials " + std::to_string(args->noise_trials);
    if (args->sweep_trials > 0) options.command += " --sweep-trials " + std::to_string(args->sweep_trials);
    if (args->fixed_gesture_trials > 0) {
      options.command += " --fixed-gesture-trials " + std::to_string(args->fixed_gesture_trials);
    }
    if (args->e2e_frames > 0) options.command += " --e2e-frames " + std::to_string(args->e2e_frames);
    if (options.marker_noise != NoiseDistribution::kUniformCube) {
      options.command += " --marker-noise " + args->marker_noise;
    }
    if (!args->baseline.empty()) options.command += " --baseline " + args->baseline;
    if (!args->hand.model_file.empty()) options.command += " --hand-model " + args->hand.model_file;
    if (!args->hand.side.empty()) options.command += " --hand " + args->hand.side;
    if (!args->only.empty()) {
      options.command += " --only ";
      for (size_t i = 0; i < args->only.size(); ++i) {
        if (i > 0) options.command += ',';
        options.command += args->only[i];
      }
    }
    const ReportSummary summary = RunReport(options);
    std::cout << "wrote " << summary.index_html << " (" << summary.sections << " sections, "
              << summary.unavailable_sections << " unavailable) and " << summary.metrics_json << " in "
              << static_cast<int>(summary.run_time_s) << " s; targets: " << TargetCounts(summary.targets) << "\n";
    if (summary.changes) {
      std::cout << "against the baseline " << args->baseline << ":\n" << FormatComparison(*summary.changes, false);
    }
    if (!summary.failed_sections.empty()) {
      std::string list;
      for (const std::string& f : summary.failed_sections) list += "\n  " + f;
      throw std::runtime_error("report: " + std::to_string(summary.failed_sections.size()) +
                               " experiment(s) failed (the page shows which):" + list);
    }
    if (summary.changes && summary.changes->Failed()) {
      throw std::runtime_error("report: " + std::to_string(summary.changes->crossed) + " regression bound(s) crossed, " +
                               std::to_string(summary.changes->missing) + " bounded metric(s) missing (" +
                               summary.changes->path + "; the page's first section lists them)");
    }
  });
}

}  // namespace handfit::cli
