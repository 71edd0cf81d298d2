#pragma once

#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace scape {

// A whole file's bytes. NotFound (naming the file and the OS reason) when it cannot be opened,
// DataLoss when reading fails.
absl::StatusOr<std::string> ReadFileBytes(const std::string& path);

// Writes (truncating) a whole file. PermissionDenied when it cannot be opened, DataLoss when
// writing fails; the message names the file.
absl::Status WriteFileBytes(const std::string& path, const std::string& bytes);

// WriteFileBytes to `path`.tmp, then renamed to `path`: a reader never sees a half-written file.
// Errors as WriteFileBytes's, or Internal naming the path when the rename fails.
absl::Status WriteFileAtomically(const std::string& path, const std::string& bytes);

}  // namespace scape
