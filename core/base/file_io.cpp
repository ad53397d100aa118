// Whole-file reads and atomic writes.
#include "base/file_io.h"

#include <fstream>

#include "base/error.h"

namespace hipnav {

std::string readFileContent(const std::filesystem::path& file) {
  std::error_code ec;
  if (std::filesystem::is_directory(file, ec)) throw FileError(file.string(), "is a directory, not a file");
  std::ifstream in(file, std::ios::binary | std::ios::ate);
  if (!in) throw FileError(file.string(), "cannot open for reading");
  const std::streamoff size = in.tellg();
  if (size < 0) throw FileError(file.string(), "cannot read the file size");
  std::string content(static_cast<size_t>(size), '\0');
  in.seekg(0);
  in.read(content.data(), size);  // one read, no intermediate copy
  if (in.gcount() != size) throw FileError(file.string(), "read failed (the file changed while being read?)");
  return content;
}

void writeFileAtomically(const std::filesystem::path& file, const std::string& content) {
  const std::filesystem::path temporary = file.string() + ".tmp";
  if (const std::filesystem::path folder = file.parent_path(); !folder.empty()) {
    std::error_code ec;  // an output file names its folder: made if missing, as `--out DIR` folders are
    std::filesystem::create_directories(folder, ec);
    if (ec) throw FileError(folder.string(), "cannot make the folder: " + ec.message());
  }
  {
    std::ofstream out(temporary, std::ios::binary | std::ios::trunc);
    if (!out) throw FileError(temporary.string(), "cannot open for writing");
    out.write(content.data(), static_cast<std::streamsize>(content.size()));
    out.flush();
    if (!out) throw FileError(temporary.string(), "write failed");
  }
  std::error_code ec;
  std::filesystem::rename(temporary, file, ec);
  if (ec) {
    std::filesystem::remove(temporary, ec);
    throw FileError(file.string(), "cannot replace file: " + ec.message());
  }
}

}  // namespace hipnav
