// SHA-256 (FIPS 180-4): the digests ethead records (an encoder export's
// fingerprint, the ablation runs' folder names).
#ifndef ETHEAD_CORE_SHA256_H_
#define ETHEAD_CORE_SHA256_H_

#include <string>

namespace ethead {

// The SHA-256 of a file's bytes as 64 lowercase hex digits; errors name the file.
std::string Sha256File(const std::string& path);
// The SHA-256 of bytes as 64 lowercase hex digits.
std::string Sha256(const std::string& bytes);

}  // namespace ethead

#endif  // ETHEAD_CORE_SHA256_H_
