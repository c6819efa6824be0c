#include "common/wire/curve_keys.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>

#include "common/types/error.hpp"

namespace stipple::wire {
namespace fs = std::filesystem;
namespace {

constexpr std::string_view kZ85 =
    "0123456789abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ.-:+=^!/*?&<>()[]{}@%$#";

std::string read_file(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw InputError(file.string(), "cannot read key file");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  return s.substr(b, s.find_last_not_of(" \t\r") - b + 1);
}

// Keys in a certificate or key list: `public-key = "..."`, `secret-key = "..."` lines,
// or bare Z85 lines (taken as public keys).
struct ParsedKeys {
  std::vector<std::string> public_keys, secret_keys;
};

ParsedKeys parse_keys(const fs::path& file) {
  ParsedKeys out;
  std::istringstream in(read_file(file));
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) {
    line = trim(line);
    if (line.empty() || line[0] == '#' || line == "metadata" || line == "curve") continue;
    std::string* key = nullptr;
    std::string value = line;
    if (const auto eq = line.find('='); eq != std::string::npos && !is_z85_key(line)) {
      const std::string name = trim(line.substr(0, eq));
      value = trim(line.substr(eq + 1));
      if (value.size() >= 2 && value.front() == '"' && value.back() == '"') value = value.substr(1, value.size() - 2);
      if (name == "public-key") key = &out.public_keys.emplace_back();
      if (name == "secret-key") key = &out.secret_keys.emplace_back();
      if (!key) continue;  // other certificate metadata
    } else {
      key = &out.public_keys.emplace_back();
    }
    if (!is_z85_key(value))
      throw InputError(file.string() + ":" + std::to_string(n),
                       "not a CURVE key (40 Z85 characters): \"" + value.substr(0, 60) + "\"");
    *key = value;
  }
  return out;
}

void write_file(const fs::path& file, const std::string& text, mode_t mode, bool overwrite) {
  // O_EXCL + the final mode at creation: a secret is never readable by others.
  if (overwrite) ::unlink(file.c_str());
  const int fd = ::open(file.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, mode);
  if (fd < 0) throw InputError(file.string(), std::string("cannot create: ") + std::strerror(errno));
  ::fchmod(fd, mode);  // whatever the umask
  const bool ok = ::write(fd, text.data(), text.size()) == static_cast<ssize_t>(text.size());
  ::close(fd);
  if (!ok) throw InputError(file.string(), "cannot write");
}

}  // namespace

bool is_z85_key(const std::string& key) {
  return key.size() == 40 &&
         std::all_of(key.begin(), key.end(), [](char c) { return kZ85.find(c) != std::string_view::npos; });
}

void write_curve_keypair(const fs::path& dir, const std::string& name, const CurveKeyPair& keys, bool overwrite) {
  if (!is_z85_key(keys.public_key) || !is_z85_key(keys.secret_key))
    throw InputError(name, "not a CURVE key pair (two keys of 40 Z85 characters)");
  const fs::path pub = dir / (name + ".key"), sec = dir / (name + ".key_secret");
  if (!overwrite)
    for (const auto& f : {pub, sec})
      if (fs::exists(f)) throw InputError(f.string(), "exists (use --force to replace it)");
  const std::string head = "#   ZeroMQ CURVE certificate written by stipple keygen (" + name + ")\n";
  write_file(pub,
             head + "#   Public: give it to the peers that must trust this key.\n\nmetadata\ncurve\n" +
                 "    public-key = \"" + keys.public_key + "\"\n",
             0644, overwrite);
  write_file(sec,
             head + "#   SECRET: keep it readable by its owner only.\n\nmetadata\ncurve\n" + "    public-key = \"" +
                 keys.public_key + "\"\n    secret-key = \"" + keys.secret_key + "\"\n",
             0600, overwrite);
}

CurveKeyPair read_curve_secret(const fs::path& file) {
  const ParsedKeys k = parse_keys(file);
  if (k.secret_keys.size() != 1 || k.public_keys.size() != 1)
    throw InputError(file.string(),
                     "expected a secret certificate (one public-key and one secret-key line, as stipple keygen "
                     "writes NAME.key_secret)");
  struct stat st {};
  if (::stat(file.c_str(), &st) == 0 && (st.st_mode & 0077))
    throw InputError(file.string(), "secret key file is readable by others: chmod 600 it");
  return {k.public_keys.front(), k.secret_keys.front()};
}

std::string read_curve_public(const fs::path& file) {
  const ParsedKeys k = parse_keys(file);
  if (k.public_keys.size() != 1)
    throw InputError(file.string(), "expected one public key, found " + std::to_string(k.public_keys.size()));
  return k.public_keys.front();
}

std::vector<std::string> read_authorized_keys(const fs::path& path) {
  std::vector<std::string> keys;
  if (fs::is_directory(path)) {
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(path))
      if (e.is_regular_file() && e.path().extension() == ".key") files.push_back(e.path());
    std::sort(files.begin(), files.end());
    for (const auto& f : files) keys.push_back(read_curve_public(f));
  } else {
    if (!fs::exists(path)) throw InputError(path.string(), "no such allow-list file or directory");
    const ParsedKeys k = parse_keys(path);
    if (!k.secret_keys.empty()) throw InputError(path.string(), "holds a secret key: list public keys only");
    keys = k.public_keys;
  }
  if (keys.empty()) throw InputError(path.string(), "no public keys in the allow-list");
  return keys;
}

}  // namespace stipple::wire
