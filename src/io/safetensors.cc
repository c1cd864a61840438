#include "ethead/io/safetensors.h"

#include <ATen/Functions.h>
#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstring>
#include <fstream>

#include "ethead/core/config.h"
#include "ethead/core/error.h"
#include "ethead/io/file_util.h"
#include "ethead/io/tensor_checks.h"

namespace ethead::io {

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "safetensors I/O assumes little-endian");

namespace {

struct DtypeEntry {
  const char* name;
  at::ScalarType type;    // the bytes as stored (a signed type of the same size for U16-U64)
  int size;               // bytes an element in the file
  at::ScalarType result;  // the tensor handed out
};
// LibTorch 1.13 has no uint16/32/64: U16 is widened to int32, U32 to int64,
// and U64 is read as int64 where every value fits (as the .npy reader does).
const DtypeEntry kDtypes[] = {
    {"F64", at::kDouble, 8, at::kDouble}, {"F32", at::kFloat, 4, at::kFloat},
    {"F16", at::kHalf, 2, at::kHalf},     {"BF16", at::kBFloat16, 2, at::kBFloat16},
    {"I64", at::kLong, 8, at::kLong},     {"I32", at::kInt, 4, at::kInt},
    {"I16", at::kShort, 2, at::kShort},   {"I8", at::kChar, 1, at::kChar},
    {"U8", at::kByte, 1, at::kByte},      {"BOOL", at::kBool, 1, at::kBool},
    {"U16", at::kShort, 2, at::kInt},     {"U32", at::kInt, 4, at::kLong},
    {"U64", at::kLong, 8, at::kLong},
};

bool IsWideUnsigned(const DtypeEntry& d) { return d.name[0] == 'U' && d.size > 1; }

const DtypeEntry& Lookup(const std::string& name) {
  for (const auto& d : kDtypes)
    if (name == d.name) return d;
  ETHEAD_FAIL("unsupported safetensors dtype '", name,
              "' (supported: F64 F32 F16 BF16 I64 I32 I16 I8 U8 U16 U32 U64 BOOL)");
}

}  // namespace

at::ScalarType SafeTensorsDtype(const std::string& name) { return Lookup(name).result; }

std::string SafeTensorsDtypeName(at::ScalarType type) {
  for (const auto& d : kDtypes)
    if (d.type == type && !IsWideUnsigned(d)) return d.name;
  ETHEAD_FAIL("dtype ", c10::toString(type), " cannot be stored in safetensors");
}

struct SafeTensorsFile::Mapping {
  void* addr = nullptr;
  size_t size = 0;
  ~Mapping() {
    if (addr && addr != MAP_FAILED) munmap(addr, size);
  }
};

SafeTensorsFile::SafeTensorsFile(const std::string& path) : path_(path) {
  const std::string where = "'" + path + "'";
  int fd = ::open(path.c_str(), O_RDONLY);
  ETHEAD_CHECK(fd >= 0, where, ": cannot open: ", std::strerror(errno));
  struct stat st;
  if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    ETHEAD_FAIL(where, ": not a regular file");
  }
  const uint64_t file_size = static_cast<uint64_t>(st.st_size);
  if (file_size < 8) {
    ::close(fd);
    ETHEAD_FAIL(where, ": truncated safetensors file: ", file_size,
                " bytes, fewer than the 8-byte header length");
  }
  map_ = std::make_shared<Mapping>();
  map_->size = file_size;
  map_->addr = mmap(nullptr, file_size, PROT_READ | PROT_WRITE, MAP_PRIVATE, fd, 0);
  ::close(fd);
  ETHEAD_CHECK(map_->addr != MAP_FAILED, where, ": mmap failed: ", std::strerror(errno));
  const auto* base = static_cast<const unsigned char*>(map_->addr);

  uint64_t n = 0;
  std::memcpy(&n, base, 8);
  ETHEAD_CHECK(n <= file_size - 8, where, ": safetensors header length ", n,
               " runs past the end of the file (", file_size, " bytes)");
  ETHEAD_CHECK(n >= 2 && n <= (100ull << 20), where, ": implausible safetensors header length ", n);
  data_start_ = 8 + n;
  const uint64_t data_size = file_size - data_start_;
  Json header = ParseJson(std::string(reinterpret_cast<const char*>(base + 8), n),
                          where + " (safetensors header)");
  ETHEAD_CHECK(header.is_object(), where, ": safetensors header is not a JSON object");

  std::vector<std::pair<uint64_t, std::string>> order;
  for (auto it = header.begin(); it != header.end(); ++it) {
    const std::string name = it.key();
    const Json& v = it.value();
    if (name == "__metadata__") {
      ETHEAD_CHECK(v.is_object(), where, ": __metadata__ must be an object of strings");
      for (auto m = v.begin(); m != v.end(); ++m) {
        ETHEAD_CHECK(m->is_string(), where, ": __metadata__ value of '", m.key(),
                     "' is not a string");
        metadata_[m.key()] = m->get<std::string>();
      }
      if (auto f = metadata_.find(kFormatVersionKey); f != metadata_.end()) {
        int version = 0;
        try {
          version = std::stoi(f->second);
        } catch (const std::exception&) {
          ETHEAD_FAIL(where, ": __metadata__ '", kFormatVersionKey, "' is not a number: '",
                      f->second, "'");
        }
        ETHEAD_CHECK(version <= kFormatVersion, where, ": written by a newer ethead (file format ",
                     version, "; this build reads formats up to ", kFormatVersion,
                     "): read it with that version of ethead or a later one");
      }
      continue;
    }
    const std::string tw = where + " tensor '" + name + "'";
    ETHEAD_CHECK(
        v.is_object() && v.contains("dtype") && v.contains("shape") && v.contains("data_offsets"),
        tw, ": header entry needs dtype, shape and data_offsets");
    ETHEAD_CHECK(v["dtype"].is_string(), tw, ": dtype is not a string");
    SafeTensorInfo info;
    info.dtype = v["dtype"].get<std::string>();
    const auto& entry = WithContext(tw, [&]() -> const DtypeEntry& { return Lookup(info.dtype); });
    ETHEAD_CHECK(v["shape"].is_array(), tw, ": shape is not an array");
    // Element count and byte size with overflow checks, as the reference
    // implementation does (checked_mul, ValidationOverflow): unchecked,
    // shape [2^32, 2^32] wraps to 0 elements and matches an empty span.
    uint64_t numel = 1, nbytes = 0;
    for (const auto& d : v["shape"]) {
      ETHEAD_CHECK(d.is_number_unsigned() || (d.is_number_integer() && d.get<int64_t>() >= 0), tw,
                   ": shape entries must be non-negative integers");
      const uint64_t n = d.get<uint64_t>();
      ETHEAD_CHECK(n <= static_cast<uint64_t>(INT64_MAX), tw, ": shape entry ", n,
                   " is past the largest int64");
      info.shape.push_back(static_cast<int64_t>(n));
      ETHEAD_CHECK(!__builtin_mul_overflow(numel, n, &numel) && numel <= uint64_t{INT64_MAX}, tw,
                   ": shape ", v["shape"].dump(), " has more elements than int64 counts");
    }
    ETHEAD_CHECK(!__builtin_mul_overflow(numel, static_cast<uint64_t>(entry.size), &nbytes), tw,
                 ": shape ", v["shape"].dump(), " of ", info.dtype,
                 " needs more bytes than 64 bits count");
    // LibTorch computes the strides with empty dimensions counted as 1: a
    // shape such as [0, 2^40, 2^40] has no element but overflows them.
    // The bound uses the element size of the tensor handed out (U32 -> int64).
    uint64_t span = static_cast<uint64_t>(c10::elementSize(entry.result));
    for (int64_t n : info.shape)
      ETHEAD_CHECK(
          !__builtin_mul_overflow(span, static_cast<uint64_t>(std::max<int64_t>(n, 1)), &span) &&
              span <= uint64_t{INT64_MAX},
          tw, ": shape ", v["shape"].dump(), " overflows int64 strides");
    const Json& off = v["data_offsets"];
    ETHEAD_CHECK(off.is_array() && off.size() == 2 && off[0].is_number_unsigned() &&
                     off[1].is_number_unsigned(),
                 tw, ": data_offsets must be two non-negative integers");
    info.begin = off[0].get<uint64_t>();
    info.end = off[1].get<uint64_t>();
    ETHEAD_CHECK(info.begin <= info.end && info.end <= data_size, tw, ": data_offsets [",
                 info.begin, ", ", info.end, ") out of range of the ", data_size,
                 "-byte data block");
    ETHEAD_CHECK(info.end - info.begin == nbytes, tw, ": data_offsets span ", info.end - info.begin,
                 " bytes but shape and dtype need ", nbytes);
    order.emplace_back(info.begin, name);
    infos_[name] = std::move(info);
  }
  std::sort(order.begin(), order.end());
  for (size_t i = 1; i < order.size(); ++i) {
    const auto& prev = infos_[order[i - 1].second];
    const auto& cur = infos_[order[i].second];
    ETHEAD_CHECK(prev.end <= cur.begin || prev.begin == prev.end || cur.begin == cur.end, where,
                 ": tensors '", order[i - 1].second, "' and '", order[i].second,
                 "' overlap in the data block");
  }
}

std::vector<std::string> SafeTensorsFile::names() const {
  std::vector<std::string> out;
  for (const auto& [k, v] : infos_) out.push_back(k);
  return out;
}

const SafeTensorInfo& SafeTensorsFile::info(const std::string& name) const {
  auto it = infos_.find(name);
  ETHEAD_CHECK(it != infos_.end(), "'", path_, "': no tensor named '", name, "'");
  return it->second;
}

at::Tensor SafeTensorsFile::Get(const std::string& name) const {
  const SafeTensorInfo& inf = info(name);
  const auto& entry = Lookup(inf.dtype);
  auto opts = at::TensorOptions().dtype(entry.type);
  at::Tensor t;
  if (inf.begin == inf.end) {
    t = at::empty(inf.shape, opts);
  } else {
    char* ptr = static_cast<char*>(map_->addr) + data_start_ + inf.begin;
    if (reinterpret_cast<uintptr_t>(ptr) % entry.size != 0) {
      t = at::empty(inf.shape, opts);
      std::memcpy(t.data_ptr(), ptr, inf.end - inf.begin);
    } else {
      auto keep = map_;  // the mapping lives as long as any tensor that aliases it
      t = at::from_blob(
          ptr, inf.shape, [keep](void*) {}, opts);
    }
  }
  if (!IsWideUnsigned(entry)) return t;
  return WidenUnsigned(t, entry.size, "'" + path_ + "' tensor '" + name + "'", entry.name);
}

TensorMap SafeTensorsFile::GetAll() const {
  TensorMap out;
  for (const auto& [k, v] : infos_) out[k] = Get(k);
  return out;
}

TensorMap LoadSafeTensors(const std::string& path) { return SafeTensorsFile(path).GetAll(); }

void SaveSafeTensors(const std::string& path, const TensorMap& tensors,
                     const std::map<std::string, std::string>& metadata) {
  Json header = Json::object();
  std::map<std::string, std::string> meta = metadata;
  meta[kFormatVersionKey] = std::to_string(kFormatVersion);
  header["__metadata__"] = meta;
  std::vector<at::Tensor> data;
  uint64_t offset = 0;
  for (const auto& [name, t] : tensors) {
    at::Tensor c = t.detach().to(at::kCPU).contiguous();
    const uint64_t nbytes = c.numel() * c.element_size();
    header[name] = {{"dtype", WithContext("tensor '" + name + "'",
                                          [&] { return SafeTensorsDtypeName(c.scalar_type()); })},
                    {"shape", c.sizes().vec()},
                    {"data_offsets", {offset, offset + nbytes}}};
    offset += nbytes;
    data.push_back(std::move(c));
  }
  std::string text = header.dump();
  text.append((8 - text.size() % 8) % 8, ' ');
  WriteAtomicWith(path, [&](const std::string& tmp) {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    ETHEAD_CHECK(out, "cannot create '", tmp, "': ", std::strerror(errno));
    const uint64_t n = text.size();
    out.write(reinterpret_cast<const char*>(&n), 8);
    out.write(text.data(), static_cast<std::streamsize>(text.size()));
    for (const auto& c : data)
      out.write(static_cast<const char*>(c.data_ptr()),
                static_cast<std::streamsize>(c.numel() * c.element_size()));
    out.close();
    ETHEAD_CHECK(out, "write to '", tmp, "' failed (disk full?)");
  });
}

}  // namespace ethead::io
