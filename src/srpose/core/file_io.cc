#include "srpose/core/file_io.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "srpose/core/error.h"

namespace srpose {

namespace fs = std::filesystem;

std::string ReadFile(const std::string& path) {
  SRPOSE_CHECK(fs::exists(path), path, ": no such file");
  SRPOSE_CHECK(!fs::is_directory(path), path, ": is a folder, not a file");
  // Devices and pipes (e.g. /dev/zero) could be read forever.
  SRPOSE_CHECK(fs::is_regular_file(path), path, ": not a regular file");
  std::ifstream in(path, std::ios::binary);
  SRPOSE_CHECK(in.good(), path, ": cannot open (", std::strerror(errno), ")");
  std::ostringstream out;
  out << in.rdbuf();
  return out.str();
}

void WriteFileAtomic(const std::string& path, const std::string& bytes) {
  const fs::path target(path);
  const fs::path dir = target.has_parent_path() ? target.parent_path() : fs::path(".");
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  SRPOSE_CHECK(fd >= 0, path, ": cannot write (", std::strerror(errno), ")");
  size_t written = 0;
  while (written < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + written, bytes.size() - written);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const std::string why = std::strerror(errno);
      ::close(fd);
      ::unlink(tmp.c_str());
      SRPOSE_FAIL(path, ": write failed (", why, ")");
    }
    written += static_cast<size_t>(n);
  }
  const bool synced = ::fsync(fd) == 0;
  const std::string why = std::strerror(errno);
  ::close(fd);
  if (!synced) {
    ::unlink(tmp.c_str());
    SRPOSE_FAIL(path, ": fsync failed (", why, ")");
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string rename_why = std::strerror(errno);
    ::unlink(tmp.c_str());
    SRPOSE_FAIL(path, ": rename failed (", rename_why, ")");
  }
  // Persist the rename itself.
  const int dir_fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY);
  if (dir_fd >= 0) {
    ::fsync(dir_fd);
    ::close(dir_fd);
  }
}

void EnsureWritableDir(const std::string& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  SRPOSE_CHECK(!ec && fs::is_directory(dir), dir, ": cannot create the output folder (",
               ec ? ec.message() : "not a folder", ")");
  SRPOSE_CHECK(::access(dir.c_str(), W_OK) == 0, dir, ": output folder is not writable");
}

}  // namespace srpose
