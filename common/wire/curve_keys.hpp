#pragma once
// CURVE key files, shared by stippled (server keys, allow-lists) and the stipple tool
// (`stipple keygen`, `stipple sub` client keys). Keys are Z85 text, 40 characters.
//
// Files are ZeroMQ certificates as CZMQ and pyzmq write them (zmq.auth.load_certificate
// reads ours):
//   NAME.key         public:  curve / public-key = "..."            (mode 0644)
//   NAME.key_secret  secret:  the same plus secret-key = "..."       (mode 0600)
// A bare Z85 line is accepted too. An allow-list is a file of public keys (one
// certificate, or one key per line) or a directory of public certificates (*.key).
#include <filesystem>
#include <string>
#include <vector>

namespace stipple::wire {

struct CurveKeyPair {
  std::string public_key;  // Z85
  std::string secret_key;  // Z85; empty for a public certificate
};

bool is_z85_key(const std::string& key);

// Writes DIR/NAME.key and DIR/NAME.key_secret (0600, never readable by others, even
// for a moment). Throws InputError if they exist and `overwrite` is false.
void write_curve_keypair(const std::filesystem::path& dir, const std::string& name, const CurveKeyPair& keys,
                         bool overwrite = false);

// A secret certificate: both keys. Throws InputError naming the file.
CurveKeyPair read_curve_secret(const std::filesystem::path& file);
// The public key of a public or secret certificate, or of a bare key file.
std::string read_curve_public(const std::filesystem::path& file);
// Every public key of an allow-list file or directory.
std::vector<std::string> read_authorized_keys(const std::filesystem::path& path);

}  // namespace stipple::wire
