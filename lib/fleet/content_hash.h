// Content hashes for the results database's keys (SHA-256, OpenSSL's libcrypto): a log, a vehicle
// file and a job's options are known by their content, not by their names.
#pragma once

#include <string>
#include <string_view>

namespace crossid::fleet {

/// The SHA-256 of `data`, 64 lowercase hex digits.
std::string Sha256Hex(std::string_view data);
/// The SHA-256 of a file's bytes, read in 1 MiB pieces; throws crossid::Error naming the file.
std::string Sha256FileHex(const std::string& path);

}  // namespace crossid::fleet
