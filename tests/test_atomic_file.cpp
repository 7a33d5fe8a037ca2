// WriteFileAtomically / ReadFileToString (atomic_file.hpp).
#include "optix/atomic_file.hpp"

#include <catch2/catch.hpp>

#include <sys/stat.h>

#include <cstdlib>
#include <filesystem>
#include <string>

namespace {

namespace fs = std::filesystem;

class TempDir {
 public:
  TempDir() {
    std::string pattern = (fs::temp_directory_path() / "optix_atomic_XXXXXX").string();
    if (::mkdtemp(pattern.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
    path_ = pattern;
  }
  ~TempDir() {
    std::error_code ignored;
    fs::remove_all(path_, ignored);
  }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

int CountEntries(const fs::path& dir) {
  int n = 0;
  for (const auto& entry : fs::directory_iterator(dir)) {
    (void)entry;
    ++n;
  }
  return n;
}

}  // namespace

TEST_CASE("WriteFileAtomically writes, replaces and leaves no temporary file", "[atomic_file]") {
  TempDir dir;
  const std::string path = (dir.path() / "points.json").string();
  std::string binary("a\0b\nc", 5);
  optix::WriteFileAtomically(path, binary);
  CHECK(optix::ReadFileToString(path) == binary);
  const std::string big(1 << 20, 'x');
  optix::WriteFileAtomically(path, big);
  CHECK(optix::ReadFileToString(path) == big);
  optix::WriteFileAtomically(path, "");
  CHECK(optix::ReadFileToString(path).empty());
  CHECK(CountEntries(dir.path()) == 1);

  // Ordinary permissions (not mkstemp's 0600), subject to the umask.
  struct stat info {};
  REQUIRE(::stat(path.c_str(), &info) == 0);
  const mode_t mask = ::umask(0);
  ::umask(mask);
  CHECK((info.st_mode & 0777) == (0666 & ~mask));
}

TEST_CASE("A relative path in the current directory works", "[atomic_file]") {
  TempDir dir;
  const fs::path previous = fs::current_path();
  fs::current_path(dir.path());
  optix::WriteFileAtomically("relative.txt", "hello");
  CHECK(optix::ReadFileToString("relative.txt") == "hello");
  fs::current_path(previous);
}

TEST_CASE("Failures throw FileError naming the file and leave the old content", "[atomic_file][errors]") {
  TempDir dir;
  const std::string missing_dir = (dir.path() / "nope" / "file.txt").string();
  CHECK_THROWS_AS(optix::WriteFileAtomically(missing_dir, "x"), optix::FileError);
  CHECK_THROWS_WITH(optix::WriteFileAtomically(missing_dir, "x"), Catch::StartsWith(missing_dir + ": "));
  CHECK_THROWS_AS(optix::WriteFileAtomically("", "x"), optix::FileError);

  // Renaming onto a directory fails: the directory stays, the temporary file is cleaned up.
  const fs::path target = dir.path() / "occupied";
  fs::create_directory(target);
  fs::create_directory(target / "child");
  CHECK_THROWS_WITH(optix::WriteFileAtomically(target.string(), "x"), Catch::Contains("rename failed"));
  CHECK(fs::is_directory(target));
  CHECK(CountEntries(dir.path()) == 1);

  CHECK_THROWS_WITH(optix::ReadFileToString(missing_dir), Catch::StartsWith(missing_dir + ": "));
  CHECK_THROWS_WITH(optix::ReadFileToString(target.string()), Catch::Contains("not a regular file"));
}
