#pragma once
// What every command that builds a hand model shares: --hand left|right and --hand-model FILE (a
// handfit.hand/1 file: a subject's calibrated shape, or a sampled one). docs/hands.md.

#include <string>

#include <CLI/CLI.hpp>

#include "core/check.h"
#include "hand/hand_file.h"
#include "hand/hand_model.h"

namespace handfit::cli {

struct HandArgs {
  std::string side;        // "", "right" or "left"; "" = the hand file's side, else right
  std::string model_file;  // "" = the default hand (assets/hands/default.json)
};

inline void AddHandOptions(CLI::App* cmd, HandArgs* args) {
  cmd->add_option("--hand", args->side,
                  "right or left: a left hand is the right hand's mirror image (docs/conventions.md); default: the "
                  "--hand-model file's side, else right");
  cmd->add_option("--hand-model", args->model_file,
                  "a handfit.hand/1 file with the hand's dimensions (handfit calibrate writes one; docs/hands.md); "
                  "default: the default hand");
}

// The hand the options name, at `scale`. Throws std::invalid_argument prefixed with `command`.
inline HandModel HandModelFromCli(const std::string& command, const HandArgs& args, const HandScale& scale = {}) {
  try {
    HandFile file;
    if (!args.model_file.empty()) file = ReadHandFile(args.model_file);
    const Side side = args.side.empty() ? file.side : SideFromName(args.side);
    return HandModel(file.shape, scale, side);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(command + ": " + e.what());
  }
}

// --hand-scale's value, defaulted: a hand file is a subject's own size ("model"); otherwise the
// scale is fitted to the markers ("auto").
inline std::string DefaultedHandScale(const std::string& given, const HandArgs& args) {
  if (!given.empty()) return given;
  return args.model_file.empty() ? "auto" : "model";
}

}  // namespace handfit::cli
