// A file replaced so that a crash or a full disk leaves either the old content or the new,
// never a torn file: model files, data files.
#pragma once
#include <filesystem>
#include <string_view>

namespace vita::atomic_file {

// Writes a temporary file in the same directory, fsyncs it, renames it over `file` and fsyncs
// the directory. Throws std::runtime_error naming the file, the step and the system's reason
// ("cannot write 'm.json': writing: No space left on device"); no temporary file is left.
void write_file(const std::filesystem::path& file, std::string_view content);

}  // namespace vita::atomic_file
