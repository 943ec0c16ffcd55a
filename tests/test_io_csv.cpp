// Tests of scrubplan/io/csv.hpp: exact round trips, and every malformed input reported with
// the file and line, never a crash.
#include "scrubplan/io/csv.hpp"

#include <fcntl.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <catch2/catch.hpp>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <set>
#include <thread>
#include <vector>

#include "scrubplan/curve/interpolation.hpp"
#include "support/random_curves.hpp"
#include "support/tolerance.hpp"

namespace io = scrubplan::io;
namespace test = scrubplan::test;

namespace {
std::string tmp_path(const std::string& name) {
  return std::string(SCRUBPLAN_TEST_TMPDIR) + "/" + name;
}
}  // namespace

TEST_CASE("Points CSV round trip is exact", "[io][csv]") {
  std::mt19937_64 rng(301);
  const Eigen::Matrix3Xd pts = test::scan_line<double>(rng, 500);
  const auto path = tmp_path("roundtrip_points.csv");
  REQUIRE(io::write_points_csv(path, pts));
  const auto back = io::read_points_csv(path);
  REQUIRE(back);
  CHECK(back.value().cols() == 500);
  CHECK((back.value().array() == pts.array()).all());  // shortest round-trip form: bit exact
  std::remove(path.c_str());
}

TEST_CASE("Points CSV accepts harmless variations", "[io][csv]") {
  const auto r =
      io::parse_points_csv("\xEF\xBB\xBF x , y ,z\r\n1,2,3\r\n\r\n +4.5 ,-5e-1,6\n", "mem");
  REQUIRE(r);
  REQUIRE(r.value().cols() == 2);
  CHECK(r.value()(0, 1) == 4.5);
  CHECK(r.value()(1, 1) == -0.5);
  const auto empty = io::parse_points_csv("x,y,z\n", "mem");
  REQUIRE(empty);
  CHECK(empty.value().cols() == 0);
}

TEST_CASE("Points CSV errors name the source, the line and the problem", "[io][csv]") {
  const auto check = [](const std::string& text, const std::string& needle) {
    const auto r = io::parse_points_csv(text, "pts.csv");
    INFO(text);
    REQUIRE_FALSE(r);
    CHECK_THAT(r.error(), Catch::Contains("pts.csv") && Catch::Contains(needle));
    CHECK(r.error().find('\n') == std::string::npos);  // one line
  };
  check("", "empty file");
  check("a,b,c\n1,2,3\n", "expected the header 'x,y,z'");
  check("x,y\n1,2\n", "expected the header");
  check("x,y,z,w\n1,2,3,4\n", "expected the header");
  check("x,y,z\n1,2,3\n4,5\n", "pts.csv:3: expected 3 values");
  check("x,y,z\n1,2,3,4\n", "more than 3 values");
  check("x,y,z\n1,abc,3\n", "'abc' in column y is not a number");
  check("x,y,z\n1,2,\n", "in column z is not a number");
  check("x,y,z\n1,2,3x\n", "is not a number");
  check("x,y,z\nnan,2,3\n", "non-finite value 'nan' in column x");
  check("x,y,z\n1,inf,3\n", "non-finite");
  check("x,y,z\n1,2,1e999\n", "not a number");  // out of range
  const auto missing = io::read_points_csv(tmp_path("does_not_exist.csv"));
  REQUIRE_FALSE(missing);
  CHECK_THAT(missing.error(),
             Catch::Contains("does_not_exist.csv") && Catch::Contains("cannot open"));
  const auto dir = io::read_points_csv(SCRUBPLAN_TEST_TMPDIR);
  CHECK_FALSE(dir);
}

TEST_CASE("Random bytes never crash the CSV parser", "[io][csv][fuzz]") {
  std::mt19937_64 rng(303);
  const std::string alphabet = "xyz,.-+eE0123456789 \t\r\nnaif";
  for (int trial = 0; trial < 3000; ++trial) {
    std::string text = trial % 2 ? "x,y,z\n" : "";
    const int len = static_cast<int>(rng() % 200);
    for (int i = 0; i < len; ++i) {
      text += (trial % 5 == 0) ? static_cast<char>(rng() % 256) : alphabet[rng() % alphabet.size()];
    }
    const auto r = io::parse_points_csv(text, "fuzz");
    if (r) {
      CHECK(r.value().allFinite());
    } else {
      CHECK_FALSE(r.error().empty());
    }
  }
}

TEST_CASE("Samples CSV has the documented header and columns", "[io][csv]") {
  Eigen::Matrix3Xd line(3, 3);
  line << 0, 0.05, 0.1, 0, 0, 0, 0.7, 0.7, 0.7;
  const auto fit = scrubplan::interpolate(line);
  const auto smp = scrubplan::sample_arc_length(*fit.spline, 0.03);
  const auto text = io::format_samples_csv(smp);
  CHECK(text.rfind("s,u,x,y,z,tx,ty,tz\n", 0) == 0);
  // 0.1 m at 0.03 m: samples at s = 0, 0.03, 0.06, 0.09, 0.1.
  CHECK(std::count(text.begin(), text.end(), '\n') == 6);
  CHECK_THAT(text, Catch::Contains("\n0.03"));  // s of the second sample ≈ 0.03
  const auto path = tmp_path("samples.csv");
  REQUIRE(io::write_samples_csv(path, smp));
  const auto bad = io::write_samples_csv(tmp_path("no_such_dir/samples.csv"), smp);
  CHECK_FALSE(bad);
  CHECK_THAT(bad.error, Catch::Contains("no_such_dir"));
  std::remove(path.c_str());
}

// ---- write_text_file: never destroys what the path names ----------------------------------

namespace {

// A fresh, empty folder under the test folder.
std::string fresh_dir(const std::string& name) {
  const std::string dir = tmp_path("write_" + name);
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

void put(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

// The names in `dir` (to see that no temporary was left behind).
std::set<std::string> names_in(const std::string& dir) {
  std::set<std::string> out;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    out.insert(e.path().filename().string());
  return out;
}

mode_t mode_of(const std::string& path) {
  struct stat st {};
  REQUIRE(::stat(path.c_str(), &st) == 0);
  return st.st_mode & 07777;
}

}  // namespace

TEST_CASE("write_text_file replaces a regular file, keeping its permission bits", "[io][write]") {
  const auto dir = fresh_dir("regular");
  const auto path = dir + "/out.csv";
  put(path, "old\n");
  REQUIRE(::chmod(path.c_str(), 0640) == 0);
  REQUIRE(io::write_text_file(path, "new contents\n"));
  CHECK(slurp(path) == "new contents\n");
  CHECK(mode_of(path) == 0640);
  CHECK(names_in(dir) == std::set<std::string>{"out.csv"});
  // A new file: 0666 less the umask.
  const mode_t mask = ::umask(027);
  REQUIRE(io::write_text_file(dir + "/fresh.csv", "x"));
  ::umask(mask);
  CHECK(mode_of(dir + "/fresh.csv") == 0640);
}

TEST_CASE("write_text_file follows symbolic links, relative and dangling", "[io][write]") {
  const auto dir = fresh_dir("symlink");
  std::filesystem::create_directories(dir + "/real");
  put(dir + "/real/target.csv", "old\n");
  SECTION("absolute link") {
    std::filesystem::create_symlink(dir + "/real/target.csv", dir + "/link.csv");
    REQUIRE(io::write_text_file(dir + "/link.csv", "through\n"));
    CHECK(std::filesystem::is_symlink(dir + "/link.csv"));
    CHECK(slurp(dir + "/real/target.csv") == "through\n");
    CHECK(names_in(dir + "/real") == std::set<std::string>{"target.csv"});
  }
  SECTION("relative link, resolved against the link's folder, through a second link") {
    std::filesystem::create_directories(dir + "/links");
    std::filesystem::create_symlink("../real/target.csv", dir + "/links/rel.csv");
    std::filesystem::create_symlink("links/rel.csv", dir + "/chain.csv");
    REQUIRE(io::write_text_file(dir + "/chain.csv", "relative\n"));
    CHECK(std::filesystem::is_symlink(dir + "/chain.csv"));
    CHECK(std::filesystem::is_symlink(dir + "/links/rel.csv"));
    CHECK(slurp(dir + "/real/target.csv") == "relative\n");
  }
  SECTION("dangling link: its target is created") {
    std::filesystem::create_symlink("real/new.csv", dir + "/dangling.csv");
    REQUIRE(io::write_text_file(dir + "/dangling.csv", "created\n"));
    CHECK(std::filesystem::is_symlink(dir + "/dangling.csv"));
    CHECK(slurp(dir + "/real/new.csv") == "created\n");
  }
  SECTION("a link loop is an error, not a hang") {
    std::filesystem::create_symlink("b", dir + "/a");
    std::filesystem::create_symlink("a", dir + "/b");
    const auto st = io::write_text_file(dir + "/a", "x");
    REQUIRE_FALSE(st);
    CHECK_THAT(st.error, Catch::Contains("symbolic links") && Catch::Contains("not written"));
  }
}

TEST_CASE("write_text_file writes a FIFO in place", "[io][write]") {
  const auto dir = fresh_dir("fifo");
  const auto path = dir + "/pipe";
  REQUIRE(::mkfifo(path.c_str(), 0600) == 0);
  std::string text;
  for (int i = 0; i < 20000; ++i) text += "line " + std::to_string(i) + "\n";  // > a pipe buffer
  std::string got;
  std::thread reader([&] { got = slurp(path); });
  const auto st = io::write_text_file(path, text);
  reader.join();
  REQUIRE(st);
  CHECK(got == text);
  struct stat s {};
  REQUIRE(::lstat(path.c_str(), &s) == 0);
  CHECK(S_ISFIFO(s.st_mode));  // still the FIFO, not a regular file put in its place
  CHECK(names_in(dir) == std::set<std::string>{"pipe"});
}

TEST_CASE("write_text_file: a device that fails the write is reported, never replaced",
          "[io][write]") {
  struct stat s {};
  if (::stat("/dev/full", &s) != 0 || !S_ISCHR(s.st_mode)) {
    WARN("no /dev/full: skipped");
    return;
  }
  // Through a link in the test folder (the device itself is only opened and written).
  const auto dir = fresh_dir("full");
  std::filesystem::create_symlink("/dev/full", dir + "/full");
  const auto st = io::write_text_file(dir + "/full", "data\n");
  REQUIRE_FALSE(st);
  CHECK_THAT(st.error, Catch::Contains("/dev/full") && Catch::Contains("No space left on device") &&
                           Catch::Contains("not written"));
  CHECK(std::filesystem::is_symlink(dir + "/full"));
  REQUIRE(::stat("/dev/full", &s) == 0);
  CHECK(S_ISCHR(s.st_mode));
  CHECK(names_in(dir) == std::set<std::string>{"full"});
}

TEST_CASE("write_text_file: '-' is standard output", "[io][write]") {
  const auto dir = fresh_dir("stdout");
  const auto path = dir + "/captured";
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
  REQUIRE(fd >= 0);
  std::fflush(stdout);
  const int saved = ::dup(STDOUT_FILENO);
  REQUIRE(::dup2(fd, STDOUT_FILENO) == STDOUT_FILENO);
  const auto st = io::write_text_file("-", "to stdout\n");
  ::dup2(saved, STDOUT_FILENO);
  ::close(saved);
  ::close(fd);
  REQUIRE(st);
  CHECK(slurp(path) == "to stdout\n");
  CHECK(names_in(dir) == std::set<std::string>{"captured"});  // no file named "-"
}

TEST_CASE("write_text_file: a failed write keeps the old file and leaves no temporary",
          "[io][write]") {
  const auto dir = fresh_dir("failed");
  const auto path = dir + "/keep.csv";
  put(path, "the old file\n");
  SECTION("the write fails half way (file size limit: EFBIG, also as root)") {
    const auto old_handler = std::signal(SIGXFSZ, SIG_IGN);
    struct rlimit old_limit {};
    REQUIRE(::getrlimit(RLIMIT_FSIZE, &old_limit) == 0);
    struct rlimit small = old_limit;
    small.rlim_cur = 100;
    REQUIRE(::setrlimit(RLIMIT_FSIZE, &small) == 0);
    const auto st = io::write_text_file(path, std::string(1000, 'x'));
    ::setrlimit(RLIMIT_FSIZE, &old_limit);
    std::signal(SIGXFSZ, old_handler);
    REQUIRE_FALSE(st);
    CHECK_THAT(st.error, Catch::Contains(path) && Catch::Contains("File too large") &&
                             Catch::Contains("the old file is kept"));
  }
  SECTION("a read-only folder") {
    if (::geteuid() == 0) {
      WARN("running as root: a read-only folder does not stop root; skipped");
      return;
    }
    REQUIRE(::chmod(dir.c_str(), 0555) == 0);
    const auto st = io::write_text_file(path, "new\n");
    ::chmod(dir.c_str(), 0755);
    REQUIRE_FALSE(st);
    CHECK_THAT(st.error, Catch::Contains(path) && Catch::Contains("Permission denied") &&
                             Catch::Contains("the old file is kept"));
  }
  SECTION("a directory in the way") {
    std::filesystem::create_directories(dir + "/sub");
    const auto st = io::write_text_file(dir + "/sub", "new\n");
    REQUIRE_FALSE(st);
    CHECK_THAT(st.error, Catch::Contains("is a directory"));
    CHECK(std::filesystem::is_directory(dir + "/sub"));
  }
  CHECK(slurp(path) == "the old file\n");
  const auto left = names_in(dir);
  CHECK(left.count("keep.csv") == 1);
  for (const auto& n : left) CHECK((n == "keep.csv" || n == "sub"));
}

TEST_CASE("write_text_file: concurrent writers of one path leave one complete file",
          "[io][write]") {
  const auto dir = fresh_dir("concurrent");
  const auto path = dir + "/shared.csv";
  constexpr int kWriters = 8, kRounds = 20;
  std::vector<std::string> texts;
  for (int w = 0; w < kWriters; ++w) {
    texts.push_back(std::string(std::size_t(200000 + 1000 * w), char('a' + w)) + "\n");
  }
  std::atomic<int> failures{0};
  std::vector<std::thread> threads;
  for (int w = 0; w < kWriters; ++w) {
    threads.emplace_back([&, w] {
      for (int r = 0; r < kRounds; ++r) {
        if (!io::write_text_file(path, texts[std::size_t(w)])) ++failures;
      }
    });
  }
  for (auto& t : threads) t.join();
  CHECK(failures.load() == 0);
  const std::string got = slurp(path);
  CHECK(std::find(texts.begin(), texts.end(), got) != texts.end());  // one writer's, whole
  CHECK(names_in(dir) == std::set<std::string>{"shared.csv"});
}
