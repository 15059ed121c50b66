// Outputs written without destroying what a path names (core/output_file.h).

#include "core/output_file.h"

#include <fcntl.h>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <sys/stat.h>
#include <thread>
#include <unistd.h>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "tests/test_util.h"

namespace handfit {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

std::string ReadText(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// The names in `dir`, to see that no temporary is left behind.
std::vector<std::string> Names(const fs::path& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

ino_t Inode(const fs::path& p) {
  struct stat st {};
  EXPECT_EQ(::stat(p.c_str(), &st), 0);
  return st.st_ino;
}

TEST(WriteOutputFile, ReplacesARegularFileAtomicallyAndKeepsItsMode) {
  const fs::path dir = testing::CreateTestDir();
  const fs::path out = dir / "out.json";
  std::ofstream(out) << "old";
  fs::permissions(out, fs::perms::owner_read | fs::perms::owner_write | fs::perms::group_read);
  const ino_t before = Inode(out);
  WriteOutputFile(out.string(), "new\n");
  EXPECT_EQ(ReadText(out), "new\n");
  EXPECT_NE(Inode(out), before) << "a reader of the old file must never see a half-written new one";
  EXPECT_EQ(fs::status(out).permissions() & fs::perms::all,
            fs::perms::owner_read | fs::perms::owner_write | fs::perms::group_read);
  EXPECT_EQ(Names(dir), std::vector<std::string>{"out.json"});
}

TEST(WriteOutputFile, WritesWhatASymlinkNamesAndKeepsTheLink) {
  const fs::path dir = testing::CreateTestDir();
  fs::create_directory(dir / "real");
  std::ofstream(dir / "real" / "target.json") << "old";
  fs::create_symlink(dir / "real" / "target.json", dir / "link.json");
  WriteOutputFile((dir / "link.json").string(), "new");
  EXPECT_TRUE(fs::is_symlink(fs::symlink_status(dir / "link.json")));
  EXPECT_EQ(ReadText(dir / "real" / "target.json"), "new");
  EXPECT_EQ(Names(dir / "real"), std::vector<std::string>{"target.json"});
}

TEST(WriteOutputFile, RefusesADirectoryAndLeavesNothingBehind) {
  const fs::path dir = testing::CreateTestDir();
  fs::create_directory(dir / "results");
  try {
    WriteOutputFile((dir / "results").string(), "x");
    FAIL() << "a directory was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("is a directory"));
    EXPECT_THAT(e.what(), HasSubstr((dir / "results").string()));
  }
  EXPECT_EQ(Names(dir), std::vector<std::string>{"results"});
  EXPECT_TRUE(fs::is_empty(dir / "results"));
}

TEST(WriteOutputFile, AMissingFolderNamesThePath) {
  const fs::path dir = testing::CreateTestDir();
  try {
    WriteOutputFile((dir / "absent" / "out.json").string(), "x");
    FAIL() << "a missing folder was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr((dir / "absent" / "out.json").string()));
    EXPECT_THAT(e.what(), HasSubstr("No such file or directory"));
  }
}

TEST(WriteOutputFile, DevFullIsAStreamThatReportsTheFullDisk) {
  ASSERT_EQ(OutputKindOf("/dev/full"), OutputKind::kStream);
  try {
    WriteOutputFile("/dev/full", "x");
    FAIL() << "a write to /dev/full succeeded";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("/dev/full"));
    EXPECT_THAT(e.what(), HasSubstr("No space left on device"));
  }
  struct stat st {};
  ASSERT_EQ(::stat("/dev/full", &st), 0);
  EXPECT_TRUE(S_ISCHR(st.st_mode)) << "/dev/full was replaced";
}

TEST(WriteOutputFile, AFifoIsWrittenAsAStream) {
  const fs::path dir = testing::CreateTestDir();
  const fs::path fifo = dir / "pipe";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  std::string received;
  std::thread reader([&] { received = ReadText(fifo); });
  WriteOutputFile(fifo.string(), "through the pipe\n");
  reader.join();
  EXPECT_EQ(received, "through the pipe\n");
  struct stat st {};
  ASSERT_EQ(::stat(fifo.c_str(), &st), 0);
  EXPECT_TRUE(S_ISFIFO(st.st_mode)) << "the FIFO was replaced by a file";
}

TEST(WriteOutputFile, ConcurrentWritersNeverShareATemporary) {
  const fs::path dir = testing::CreateTestDir();
  const fs::path out = dir / "shared.json";
  constexpr int kWriters = 8;
  constexpr int kWritesEach = 50;
  std::vector<std::thread> writers;
  writers.reserve(kWriters);
  for (int w = 0; w < kWriters; ++w) {
    writers.emplace_back([&, w] {
      // Each writer's text is long and its own, so a mix of two would show.
      const std::string text(100000, static_cast<char>('a' + w));
      for (int i = 0; i < kWritesEach; ++i) WriteOutputFile(out.string(), text);
    });
  }
  for (std::thread& t : writers) t.join();
  const std::string final_text = ReadText(out);
  ASSERT_EQ(final_text.size(), 100000u);
  EXPECT_EQ(final_text.find_first_not_of(final_text[0]), std::string::npos) << "two writers' texts were mixed";
  EXPECT_EQ(Names(dir), std::vector<std::string>{"shared.json"});
}

TEST(LineOutput, EachLineReachesTheFileBeforeClose) {
  const fs::path dir = testing::CreateTestDir();
  const fs::path out = dir / "lines.jsonl";
  std::ofstream(out) << "an older, longer content that must go\n";
  LineOutput lines(out.string());
  lines.Write("{\"line\":1}\n");
  EXPECT_EQ(ReadText(out), "{\"line\":1}\n");
  lines.Write("{\"line\":2}\n");
  EXPECT_EQ(ReadText(out), "{\"line\":1}\n{\"line\":2}\n");
  lines.Close();
  EXPECT_EQ(Names(dir), std::vector<std::string>{"lines.jsonl"});
}

TEST(LineOutput, ASecondWriterOfTheSamePathIsRefused) {
  const fs::path dir = testing::CreateTestDir();
  const fs::path out = dir / "lines.jsonl";
  LineOutput first(out.string());
  first.Write("first\n");
  try {
    LineOutput second(out.string());
    FAIL() << "two writers shared " << out;
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("another process is writing it"));
  }
  first.Write("still first\n");
  first.Close();
  EXPECT_EQ(ReadText(out), "first\nstill first\n");
}

TEST(LineOutput, DevFullReportsTheFullDisk) {
  LineOutput lines("/dev/full");
  EXPECT_THROW(lines.Write("x\n"), std::runtime_error);
}

TEST(OutputKindOf, NamesStdoutStreamsAndFiles) {
  EXPECT_EQ(OutputKindOf("-"), OutputKind::kStdout);
  EXPECT_EQ(OutputKindOf("/dev/stdout"), OutputKind::kStdout);
  EXPECT_EQ(OutputKindOf("/dev/null"), OutputKind::kStream);
  EXPECT_EQ(OutputKindOf("/dev/no-such-device"), OutputKind::kStream);
  EXPECT_EQ(OutputKindOf((testing::CreateTestDir() / "new.json").string()), OutputKind::kFile);
  EXPECT_THROW(OutputKindOf(""), std::invalid_argument);
}

}  // namespace
}  // namespace handfit
