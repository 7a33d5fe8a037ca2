// WriteFileAtomically: temp file + fsync + rename + directory fsync (POSIX).
#include "optix/atomic_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <vector>

namespace optix {
namespace {

std::string ErrnoText(int error_number) { return std::strerror(error_number); }

std::string DirectoryOf(const std::string& path) {
  const std::string::size_type slash = path.find_last_of('/');
  if (slash == std::string::npos) return ".";
  if (slash == 0) return "/";
  return path.substr(0, slash);
}

}  // namespace

void WriteFileAtomically(const std::string& path, const std::string& bytes) {
  if (path.empty()) throw FileError("WriteFileAtomically: empty path");
  std::string pattern = path + ".tmp.XXXXXX";
  std::vector<char> name(pattern.begin(), pattern.end());
  name.push_back('\0');
  const int fd = ::mkstemp(name.data());
  if (fd < 0) throw FileError(path + ": cannot create temporary file: " + ErrnoText(errno));
  const std::string temp_path(name.data());

  auto fail = [&](const std::string& what, int error_number) {
    ::close(fd);
    ::unlink(temp_path.c_str());
    throw FileError(path + ": " + what + ": " + ErrnoText(error_number));
  };

  // mkstemp creates 0600; give the file the usual permissions (subject to the umask).
  const mode_t old_mask = ::umask(0);
  ::umask(old_mask);
  if (::fchmod(fd, 0666 & ~old_mask) != 0) fail("cannot set permissions", errno);

  std::size_t written = 0;
  while (written < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + written, bytes.size() - written);
    if (n < 0) {
      if (errno == EINTR) continue;
      fail("write failed", errno);
    }
    written += static_cast<std::size_t>(n);
  }
  if (::fsync(fd) != 0) fail("fsync failed", errno);
  if (::close(fd) != 0) {
    const int error_number = errno;
    ::unlink(temp_path.c_str());
    throw FileError(path + ": close failed: " + ErrnoText(error_number));
  }
  if (::rename(temp_path.c_str(), path.c_str()) != 0) {
    const int error_number = errno;
    ::unlink(temp_path.c_str());
    throw FileError(path + ": rename failed: " + ErrnoText(error_number));
  }
  const std::string dir = DirectoryOf(path);
  const int dir_fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY);
  if (dir_fd >= 0) {
    // The data is already in place; a failing directory fsync only weakens durability, so it is reported.
    const int rc = ::fsync(dir_fd);
    const int error_number = errno;
    ::close(dir_fd);
    if (rc != 0 && error_number != EINVAL) {
      throw FileError(dir + ": directory fsync failed: " + ErrnoText(error_number));
    }
  }
}

std::string ReadFileToString(const std::string& path) {
  struct stat info {};
  if (::stat(path.c_str(), &info) != 0) throw FileError(path + ": cannot open for reading: " + ErrnoText(errno));
  if (!S_ISREG(info.st_mode)) throw FileError(path + ": not a regular file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw FileError(path + ": cannot open for reading: " + ErrnoText(errno));
  std::ostringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) throw FileError(path + ": read failed");
  return buffer.str();
}

}  // namespace optix
