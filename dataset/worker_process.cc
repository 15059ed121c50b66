#include "dataset/worker_process.h"

#include <array>
#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <poll.h>
#include <signal.h>
#include <stdexcept>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <type_traits>
#include <unistd.h>
#include <utility>

#include "core/check.h"
#include "core/malloc_tuning.h"
#include "core/stopwatch.h"

namespace handfit::dataset {
namespace {

static_assert(std::is_trivially_copyable_v<PhaseTiming>, "PhaseTiming travels as raw bytes");

enum class Frame : uint8_t { kReady = 1, kResult = 2, kFailed = 3 };
constexpr size_t kHeaderBytes = 1 + sizeof(uint64_t);
// After a failure the other children finish their current sample; one that takes longer is killed.
constexpr double kStopGraceS = 30.0;

std::string SystemError(const std::string& what) { return StrCat("dataset: ", what, ": ", std::strerror(errno)); }

void SendAll(int fd, const char* data, size_t size) {
  while (size > 0) {
    const ssize_t n = ::send(fd, data, size, MSG_NOSIGNAL);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) throw std::runtime_error(SystemError("cannot send to a worker process"));
    data += n;
    size -= static_cast<size_t>(n);
  }
}

// Reads exactly `size` bytes; false on end-of-file before the first one.
bool ReceiveAll(int fd, char* data, size_t size) {
  size_t got = 0;
  while (got < size) {
    const ssize_t n = ::recv(fd, data + got, size - got, 0);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) throw std::runtime_error(SystemError("cannot receive from a worker process"));
    if (n == 0) {
      if (got == 0) return false;
      throw std::runtime_error("dataset: a worker process's message ended early");
    }
    got += static_cast<size_t>(n);
  }
  return true;
}

class FrameWriter {
 public:
  void U64(uint64_t v) { Raw(&v, sizeof v); }
  void Str(const std::string& s) {
    U64(s.size());
    bytes_.append(s);
  }
  void Raw(const void* p, size_t n) { bytes_.append(static_cast<const char*>(p), n); }
  void Send(int fd, Frame type) const {
    char header[kHeaderBytes];
    header[0] = static_cast<char>(type);
    const uint64_t size = bytes_.size();
    std::memcpy(header + 1, &size, sizeof size);
    SendAll(fd, header, sizeof header);
    SendAll(fd, bytes_.data(), bytes_.size());
  }

 private:
  std::string bytes_;
};

class FrameReader {
 public:
  explicit FrameReader(const std::string& bytes) : bytes_(bytes) {}
  uint64_t U64() {
    uint64_t v = 0;
    Raw(&v, sizeof v);
    return v;
  }
  std::string Str() {
    const uint64_t n = U64();
    Need(n);
    std::string s = bytes_.substr(pos_, n);
    pos_ += n;
    return s;
  }
  void Raw(void* p, size_t n) {
    Need(n);
    std::memcpy(p, bytes_.data() + pos_, n);
    pos_ += n;
  }

 private:
  void Need(uint64_t n) const {
    HANDFIT_CHECK(n <= bytes_.size() - pos_, "dataset: a worker process's message is truncated");
  }
  const std::string& bytes_;
  size_t pos_ = 0;
};

// False on end-of-file between frames.
bool ReceiveFrame(int fd, Frame* type, std::string* payload) {
  char header[kHeaderBytes];
  if (!ReceiveAll(fd, header, sizeof header)) return false;
  *type = static_cast<Frame>(header[0]);
  uint64_t size = 0;
  std::memcpy(&size, header + 1, sizeof size);
  payload->resize(size);
  if (size > 0 && !ReceiveAll(fd, payload->data(), size))
    throw std::runtime_error("dataset: a worker process's message ended early");
  return true;
}

void WriteResult(size_t k, const SampleOutput& out, const PhaseTiming& timing, FrameWriter* w) {
  w->U64(k);
  w->Raw(&timing, sizeof timing);
  w->U64(out.index);
  w->U64(out.record ? 1 : 0);
  if (out.record) {
    w->U64(out.record->files.size());
    for (const FileEntry& f : out.record->files) {
      w->Str(f.name);
      w->Str(f.sha256);
      w->U64(f.bytes);
      w->U64(f.offset);
    }
    for (const Json& coco : out.record->coco) {
      const std::vector<uint8_t> cbor = Json::to_cbor(coco);  // binary doubles: exact
      w->U64(cbor.size());
      w->Raw(cbor.data(), cbor.size());
    }
  }
  w->U64(out.files.size());
  for (const EncodedFile& f : out.files) {
    w->Str(f.name);
    w->Str(f.bytes);
  }
}

SampleOutput ReadResult(FrameReader* r, size_t* k, PhaseTiming* timing) {
  *k = r->U64();
  r->Raw(timing, sizeof *timing);
  SampleOutput out;
  out.index = r->U64();
  if (r->U64() != 0) {
    SampleRecord& record = out.record.emplace();
    record.index = out.index;
    record.files.resize(r->U64());
    for (FileEntry& f : record.files) {
      f.name = r->Str();
      f.sha256 = r->Str();
      f.bytes = r->U64();
      f.offset = r->U64();
    }
    for (Json& coco : record.coco) {
      std::vector<uint8_t> cbor(r->U64());
      r->Raw(cbor.data(), cbor.size());
      coco = Json::from_cbor(cbor);
    }
  }
  out.files.resize(r->U64());
  for (EncodedFile& f : out.files) {
    f.name = r->Str();
    f.bytes = r->Str();
  }
  return out;
}

// A fresh worker process first-touches every page of the heap it renders with (llvmpipe's
// framebuffers and scenes, the images, the encoders: ~50 MB at 640x480), ~13k faults of 4 KiB
// pages, the largest part of a worker's start-up cost (docs/datasets.md, "Where the time goes").
// Transparent huge pages on that part of the heap make them 2 MiB faults. The blocks go back to
// malloc's free list (kept mapped by KeepFreedMemoryForReuse), where the worker's allocations
// find them; where THP is off the advice is a no-op.
void AdviseHugePagesForTheHeap() {
  KeepFreedMemoryForReuse();
  constexpr size_t kBlockBytes = size_t{16} << 20;  // under malloc's mmap threshold: heap memory
  constexpr int kBlocks = 4;
  constexpr size_t kHugePage = size_t{2} << 20;
  std::array<void*, kBlocks> blocks{};
  for (void*& b : blocks) b = std::malloc(kBlockBytes);
  for (void* b : blocks) {
    if (b == nullptr) continue;
    const size_t skip = (kHugePage - reinterpret_cast<uintptr_t>(b) % kHugePage) % kHugePage;  // to a 2-MiB boundary
    ::madvise(static_cast<char*>(b) + skip, (kBlockBytes - skip) / kHugePage * kHugePage, MADV_HUGEPAGE);
  }
  for (void* b : blocks) std::free(b);
}

// A child's life: its own SampleWorker (OSMesa context), then one sample per position received.
[[noreturn]] void ChildMain(const WorkerInputs& inputs, const std::vector<uint64_t>& todo, int fd) {
  int status = 0;
  try {
    AdviseHugePagesForTheHeap();
    SampleWorker worker(inputs);
    FrameWriter ready;
    ready.Str(worker.GlInfo());
    const PhaseTiming setup = worker.TakeTiming();
    ready.Raw(&setup, sizeof setup);
    ready.Send(fd, Frame::kReady);
    uint64_t k = 0;
    while (ReceiveAll(fd, reinterpret_cast<char*>(&k), sizeof k)) {
      HANDFIT_CHECK(k < todo.size(), "dataset: worker process got position " << k << " of " << todo.size());
      const SampleOutput out = worker.Produce(todo[k]);
      FrameWriter result;
      WriteResult(k, out, worker.TakeTiming(), &result);
      result.Send(fd, Frame::kResult);
    }
  } catch (const std::exception& e) {
    status = 1;
    try {
      FrameWriter failed;
      failed.Str(e.what());
      failed.Send(fd, Frame::kFailed);
    } catch (const std::exception&) {  // the parent is gone: nobody to tell
    }
  }
  ::_exit(status);  // no atexit handlers or static destructors of the parent's copy
}

std::string DescribeStatus(int status) {
  if (WIFSIGNALED(status)) return StrCat("by signal ", WTERMSIG(status), " (", strsignal(WTERMSIG(status)), ")");
  if (WIFEXITED(status)) return StrCat("with exit status ", WEXITSTATUS(status));
  return StrCat("with wait status ", status);
}

struct Child {
  pid_t pid = -1;
  int fd = -1;  // -1 once its end-of-file was read
  bool reaped = false;
  bool busy = false;     // a position handed out, its result not back yet
  bool stopped = false;  // told there is no more work (our side of the socket shut down)
};

class WorkerProcesses {
 public:
  WorkerProcesses(const WorkerInputs& inputs, const std::vector<uint64_t>& todo, const WorkerProcessHooks& hooks)
      : inputs_(inputs), todo_(todo), hooks_(hooks) {}
  WorkerProcesses(const WorkerProcesses&) = delete;
  WorkerProcesses& operator=(const WorkerProcesses&) = delete;
  ~WorkerProcesses();

  WorkerProcessSummary Run(int jobs);

 private:
  void Spawn();
  void AssignWork();
  void Receive(size_t j);
  void OnResult(size_t j, const std::string& payload);
  void Reap(size_t j, const std::string& receive_error = "");  // after its end-of-file
  void Fail(const std::string& message);
  void PollOnce();
  std::string JobName(size_t j) const {
    return StrCat("dataset: job ", j + 1, " of ", children_.size(), " (pid ", children_[j].pid, ")");
  }

  const WorkerInputs& inputs_;
  const std::vector<uint64_t>& todo_;
  const WorkerProcessHooks& hooks_;
  std::vector<Child> children_;
  size_t next_ = 0;  // the next position to hand out
  WorkerProcessSummary summary_;
  std::string error_;              // the first failure
  std::exception_ptr hook_error_;  // what a hook threw
  Stopwatch::Clock::time_point failed_at_;
};

WorkerProcesses::~WorkerProcesses() {
  for (Child& c : children_) {
    if (c.fd >= 0) ::close(c.fd);
    if (c.reaped) continue;
    ::kill(c.pid, SIGKILL);
    int status = 0;
    while (::waitpid(c.pid, &status, 0) < 0 && errno == EINTR) {
    }
  }
}

void WorkerProcesses::Spawn() {
  int fds[2];
  if (::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, fds) != 0)
    throw std::runtime_error(SystemError("socketpair"));
  const pid_t parent = ::getpid();
  const pid_t pid = ::fork();
  if (pid < 0) {
    const std::string message = SystemError("cannot start a worker process (fork)");
    ::close(fds[0]);
    ::close(fds[1]);
    throw std::runtime_error(message);
  }
  if (pid == 0) {
    ::close(fds[0]);
    for (const Child& c : children_)
      if (c.fd >= 0) ::close(c.fd);
    ::prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (::getppid() != parent) ::_exit(1);  // the parent died before prctl
    ChildMain(inputs_, todo_, fds[1]);
  }
  ::close(fds[1]);
  Child child;
  child.pid = pid;
  child.fd = fds[0];
  children_.push_back(child);
}

void WorkerProcesses::AssignWork() {
  for (Child& c : children_) {
    if (c.fd < 0 || c.busy || c.stopped) continue;
    if (next_ < todo_.size() && error_.empty()) {
      if (!hooks_.may_assign(next_)) return;
      const uint64_t k = next_++;
      c.busy = true;
      // A child that died shows as end-of-file on its socket: a failed send is handled there.
      if (::send(c.fd, &k, sizeof k, MSG_NOSIGNAL) != static_cast<ssize_t>(sizeof k)) continue;
    } else {
      ::shutdown(c.fd, SHUT_WR);
      c.stopped = true;
    }
  }
}

void WorkerProcesses::Fail(const std::string& message) {
  if (error_.empty()) {
    error_ = message;
    failed_at_ = Stopwatch::Clock::now();
  }
  AssignWork();  // with error_ set: stops every idle child; busy ones stop after their sample
}

void WorkerProcesses::OnResult(size_t j, const std::string& payload) {
  children_[j].busy = false;
  if (!error_.empty()) {
    AssignWork();
    return;
  }
  FrameReader reader(payload);
  size_t k = 0;
  PhaseTiming timing;
  SampleOutput out = ReadResult(&reader, &k, &timing);
  AddTiming(timing, &summary_.timing);
  ++summary_.done;
  AssignWork();  // the child starts its next sample while this one is handed on
  try {
    hooks_.on_result(k, std::move(out));
  } catch (const std::exception& e) {
    hook_error_ = std::current_exception();
    Fail(e.what());
  }
}

void WorkerProcesses::Receive(size_t j) {
  Frame type{};
  std::string payload;
  try {
    if (!ReceiveFrame(children_[j].fd, &type, &payload)) {
      Reap(j);
      return;
    }
  } catch (const std::exception& e) {  // cut off mid-message: its exit status says why
    Reap(j, e.what());
    return;
  }
  if (type == Frame::kResult) {
    OnResult(j, payload);
  } else if (type == Frame::kReady) {
    FrameReader reader(payload);
    const std::string gl_info = reader.Str();
    if (summary_.gl_info.empty()) summary_.gl_info = gl_info;
    PhaseTiming setup;
    reader.Raw(&setup, sizeof setup);
    AddTiming(setup, &summary_.timing);
  } else if (type == Frame::kFailed) {
    FrameReader reader(payload);
    Fail(StrCat(JobName(j), ": ", reader.Str()));
  } else {
    Fail(StrCat(JobName(j), ": unknown message type ", static_cast<int>(type)));
  }
}

void WorkerProcesses::Reap(size_t j, const std::string& receive_error) {
  Child& c = children_[j];
  ::close(c.fd);
  c.fd = -1;
  int status = 0;
  while (::waitpid(c.pid, &status, 0) < 0 && errno == EINTR) {
  }
  c.reaped = true;
  const bool clean = c.stopped && !c.busy && receive_error.empty() && WIFEXITED(status) && WEXITSTATUS(status) == 0;
  if (!clean)
    Fail(StrCat(JobName(j), " ended ", DescribeStatus(status), " before finishing its samples",
                receive_error.empty() ? "" : " (" + receive_error + ")"));
}

void WorkerProcesses::PollOnce() {
  std::vector<pollfd> fds;
  std::vector<size_t> owners;
  for (size_t j = 0; j < children_.size(); ++j) {
    if (children_[j].fd < 0) continue;
    fds.push_back({children_[j].fd, POLLIN, 0});
    owners.push_back(j);
  }
  const int n = ::poll(fds.data(), fds.size(), 50);
  if (n < 0 && errno != EINTR) throw std::runtime_error(SystemError("poll"));
  for (size_t i = 0; n > 0 && i < fds.size(); ++i)
    if (fds[i].revents != 0) Receive(owners[i]);
}

WorkerProcessSummary WorkerProcesses::Run(int jobs) {
  for (int j = 0; j < jobs; ++j) Spawn();
  const auto running = [&] {
    for (const Child& c : children_)
      if (c.fd >= 0) return true;
    return false;
  };
  while (running()) {
    AssignWork();
    PollOnce();
    if (error_.empty()) {
      hooks_.on_tick(summary_.done);
    } else if (SecondsSince(failed_at_) > kStopGraceS) {
      for (const Child& c : children_)
        if (!c.reaped) ::kill(c.pid, SIGKILL);  // their end-of-file follows
    }
  }
  if (hook_error_) std::rethrow_exception(hook_error_);
  if (!error_.empty()) throw std::runtime_error(error_);
  return summary_;
}

}  // namespace

WorkerProcessSummary RunWorkerProcesses(const WorkerInputs& inputs, const std::vector<uint64_t>& todo, int jobs,
                                        const WorkerProcessHooks& hooks) {
  // The main process receives each sample's bytes (webdataset: ~0.8 MB at 640x480) into fresh
  // buffers; with glibc's default thresholds those are mapped and unmapped per sample, page
  // faults each time. A process that renders has this set by its Renderer.
  KeepFreedMemoryForReuse();
  WorkerProcesses processes(inputs, todo, hooks);
  return processes.Run(jobs);
}

}  // namespace handfit::dataset
