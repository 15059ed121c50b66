#pragma once
// Plots through gnuplot's pngcairo terminal: the report's figures are made by a real plotting
// tool from data files that stay next to them (DIR/data/*.dat, DIR/plots/*.gp), so every figure
// can be regenerated or restyled by hand with `gnuplot DIR/plots/NAME.gp`.
//
// Errors (tier 1): a missing gnuplot binary, a failing script or a missing/empty PNG throw
// std::runtime_error naming the script and quoting gnuplot's stderr.

#include <filesystem>
#include <string>
#include <vector>

namespace handfit {

// One block of a data file: named columns and rows of numbers. Blocks of one file are separated
// by two blank lines, so a script selects block k with `index k`.
struct DataBlock {
  std::string comment;               // written as "# comment"
  std::vector<std::string> columns;  // written as "# col1 col2 ..."
  std::vector<std::vector<double>> rows;
};

// Writes `blocks` to `path` (numbers with 10 significant digits; NaN rows are refused with
// std::invalid_argument naming the block and row, since gnuplot would silently drop them).
void WriteDataFile(const std::filesystem::path& path, const std::vector<DataBlock>& blocks);

struct GnuplotFigure {
  std::string name;    // file stem: plots/NAME.gp, NAME.png
  std::string script;  // gnuplot commands after the terminal and output lines
  int width_px = 900;
  int height_px = 560;
};

// True when a `gnuplot` binary that offers the pngcairo terminal is on PATH.
bool GnuplotAvailable();

// Writes DIR/plots/NAME.gp (terminal pngcairo, output DIR/NAME.png, then figure.script with the
// working directory DIR, so data paths are relative to DIR) and runs gnuplot on it. Returns the
// PNG's path relative to DIR ("NAME.png").
std::string RenderGnuplotFigure(const std::filesystem::path& dir, const GnuplotFigure& figure);

// A gnuplot string literal: 'text' with embedded quotes doubled.
std::string GnuplotQuote(const std::string& text);

}  // namespace handfit
