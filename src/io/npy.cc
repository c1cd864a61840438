#include "ethead/io/npy.h"

#include <ATen/Functions.h>
#include <zip.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <stdexcept>

#include "ethead/core/error.h"
#include "ethead/io/file_util.h"
#include "ethead/io/npy_header.h"
#include "ethead/io/npz_reader.h"
#include "ethead/io/tensor_checks.h"

namespace ethead::io {
namespace {

constexpr char kMagic[] = "\x93NUMPY";

struct DtypeInfo {
  char kind;  // 'f', 'i', 'u', 'b'
  int size;
  at::ScalarType type;
};

const DtypeInfo kDtypes[] = {
    {'f', 2, at::kHalf}, {'f', 4, at::kFloat}, {'f', 8, at::kDouble},
    {'i', 1, at::kChar}, {'i', 2, at::kShort}, {'i', 4, at::kInt},
    {'i', 8, at::kLong}, {'u', 1, at::kByte},  {'b', 1, at::kBool},
};

// NumPy's unsigned integers wider than a byte are read into the signed type of
// their size and then widened, so that every op works on them: uint16 ->
// int32 and uint32 -> int64 are exact (a FLAME model.npz written straight from
// the pkl has uint32 faces); uint64 -> int64 is exact up to 2^63 - 1, and a
// larger value is an error. Writing keeps the signed types.
struct WideUnsigned {
  int size;
  at::ScalarType storage;  // same size, signed: the bytes as read (io::WidenUnsigned widens them)
};
const WideUnsigned kWideUnsigned[] = {{2, at::kShort}, {4, at::kInt}, {8, at::kLong}};

constexpr char kSupported[] = "float16/32/64, int8/16/32/64, uint8/16/32/64, bool";

// CRC-32 as zip (and zlib's crc32()) computes it: reflected polynomial
// 0xEDB88320, initial value and final xor 0xFFFFFFFF.
uint32_t Crc32(const std::string& data) {
  static const std::array<uint32_t, 256> kTable = [] {
    std::array<uint32_t, 256> t{};
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  uint32_t c = 0xFFFFFFFFu;
  for (unsigned char b : data) c = kTable[(c ^ b) & 0xFF] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

std::string Hex32(uint32_t v) {
  char buf[16];
  std::snprintf(buf, sizeof(buf), "0x%08x", v);
  return buf;
}

// The dimensions of a shape tuple: "()", "(7,)", "(3, 4)". Like numpy, refuses
// entries that are not non-negative integers; also ones past int64.
std::vector<int64_t> ParseShape(const std::string& text, const std::string& origin) {
  ETHEAD_CHECK(text.size() >= 2 && text.front() == '(' && text.back() == ')', origin,
               ": malformed shape in .npy header: ", text);
  std::vector<int64_t> shape;
  const std::string inner = text.substr(1, text.size() - 2);
  size_t start = 0;
  while (start <= inner.size()) {
    size_t comma = inner.find(',', start);
    if (comma == std::string::npos) comma = inner.size();
    std::string tok = inner.substr(start, comma - start);
    tok.erase(0, tok.find_first_not_of(' '));
    tok.erase(tok.find_last_not_of(' ') + 1);
    const bool last = comma == inner.size();
    if (tok.empty() && last) break;  // "()" or the trailing comma of "(7,)"
    ETHEAD_CHECK(!tok.empty() && tok.find_first_not_of("0123456789") == std::string::npos, origin,
                 ": .npy shape ", text, " has dimension '", tok, "', not a non-negative integer");
    int64_t d = 0;
    for (char c : tok)
      ETHEAD_CHECK(!__builtin_mul_overflow(d, int64_t{10}, &d) &&
                       !__builtin_add_overflow(d, int64_t{c - '0'}, &d),
                   origin, ": .npy shape ", text, " has dimension ", tok,
                   ", past the largest int64");
    shape.push_back(d);
    start = comma + 1;
  }
  return shape;
}

std::string DescrOf(at::ScalarType t) {
  for (const auto& d : kDtypes)
    if (d.type == t) return std::string(d.size == 1 ? "|" : "<") + d.kind + std::to_string(d.size);
  ETHEAD_FAIL("cannot write dtype ", c10::toString(t),
              " to .npy (supported: float16/32/64, int8/16/32/64, uint8, bool)");
}

// Pulls the value of 'key' out of the header dict literal.
std::string HeaderField(const std::string& header, const std::string& key,
                        const std::string& origin) {
  auto pos = header.find("'" + key + "'");
  ETHEAD_CHECK(pos != std::string::npos, origin, ": .npy header has no '", key, "': ", header);
  pos = header.find(':', pos);
  ETHEAD_CHECK(pos != std::string::npos, origin, ": malformed .npy header: ", header);
  ++pos;
  while (pos < header.size() && header[pos] == ' ') ++pos;
  size_t end = pos;
  if (header[pos] == '(') {
    end = header.find(')', pos);
    ETHEAD_CHECK(end != std::string::npos, origin, ": malformed shape in .npy header");
    return header.substr(pos, end - pos + 1);
  }
  if (header[pos] == '\'' || header[pos] == '"') {
    end = header.find(header[pos], pos + 1);
    ETHEAD_CHECK(end != std::string::npos, origin, ": malformed .npy header");
    return header.substr(pos + 1, end - pos - 1);
  }
  end = header.find_first_of(",}", pos);
  return header.substr(pos, end - pos);
}

void ByteSwap(char* data, int64_t count, int size) {
  for (int64_t i = 0; i < count; ++i) std::reverse(data + i * size, data + (i + 1) * size);
}

}  // namespace

at::Tensor DecodeNpy(const std::string& bytes, const std::string& origin) {
  ETHEAD_CHECK(bytes.size() >= 10 && std::memcmp(bytes.data(), kMagic, 6) == 0, origin,
               ": not a .npy file (bad magic)");
  const int major = static_cast<unsigned char>(bytes[6]);
  size_t header_len, header_start;
  if (major == 1) {
    header_len = static_cast<unsigned char>(bytes[8]) | (static_cast<unsigned char>(bytes[9]) << 8);
    header_start = 10;
  } else if (major == 2 || major == 3) {
    ETHEAD_CHECK(bytes.size() >= 12, origin, ": truncated .npy header");
    header_len = 0;
    for (int i = 0; i < 4; ++i)
      header_len |= size_t(static_cast<unsigned char>(bytes[8 + i])) << (8 * i);
    header_start = 12;
  } else {
    ETHEAD_FAIL(origin, ": unsupported .npy format version ", major);
  }
  ETHEAD_CHECK(header_start + header_len <= bytes.size(), origin, ": .npy header length ",
               header_len, " runs past the end of the data");
  const std::string header = bytes.substr(header_start, header_len);
  const std::string descr = HeaderField(header, "descr", origin);
  const std::string fortran = HeaderField(header, "fortran_order", origin);
  const std::string shape_text = HeaderField(header, "shape", origin);

  ETHEAD_CHECK(descr.size() >= 3, origin, ": unsupported dtype '", descr, "'");
  const char order = descr[0];
  const char kind = descr[1];
  int size = 0;
  try {
    size = std::stoi(descr.substr(2));
  } catch (const std::exception&) {
    ETHEAD_FAIL(origin, ": unsupported dtype '", descr, "'");
  }
  const DtypeInfo* info = nullptr;
  for (const auto& d : kDtypes)
    if (d.kind == kind && d.size == size) info = &d;
  const WideUnsigned* wide = nullptr;
  for (const auto& w : kWideUnsigned)
    if (kind == 'u' && w.size == size) wide = &w;
  ETHEAD_CHECK((info || wide) && descr.size() == 2 + std::to_string(size).size() &&
                   (order == '<' || order == '>' || order == '|' || order == '='),
               origin, ": unsupported dtype '", descr, "' (supported: ", kSupported, ")");
  const at::ScalarType storage_type = wide ? wide->storage : info->type;

  const std::vector<int64_t> shape = ParseShape(shape_text, origin);
  int64_t numel = 1, total = 0;
  for (auto d : shape)
    ETHEAD_CHECK(!__builtin_mul_overflow(numel, d, &numel), origin, ": .npy shape ", shape_text,
                 " has more elements than int64 counts");
  ETHEAD_CHECK(!__builtin_mul_overflow(numel, int64_t{size}, &total), origin, ": .npy shape ",
               shape_text, " needs more bytes than int64 counts");
  // LibTorch computes the strides with empty dimensions counted as 1: a shape
  // such as (0, 870190507, 77047862, 740) has no element but overflows them.
  // The bound uses the element size of the tensor handed out: a narrow
  // unsigned type ('<u4') is widened to int64, and the result must still
  // re-encode (found by fuzz_npy).
  int64_t span = wide ? int64_t{8} : int64_t{size};
  for (auto d : shape)
    ETHEAD_CHECK(!__builtin_mul_overflow(span, std::max<int64_t>(d, 1), &span), origin,
                 ": .npy shape ", shape_text, " overflows int64 strides");

  const size_t data_start = header_start + header_len;
  const size_t nbytes = static_cast<size_t>(total);
  ETHEAD_CHECK(bytes.size() - data_start >= nbytes, origin, ": .npy data truncated: shape ",
               shape_text, " needs ", nbytes, " bytes, found ", bytes.size() - data_start);

  const bool is_fortran = fortran.find("True") != std::string::npos;
  std::vector<int64_t> storage_shape = shape;
  if (is_fortran) std::reverse(storage_shape.begin(), storage_shape.end());
  at::Tensor t = at::empty(storage_shape, at::TensorOptions().dtype(storage_type));
  // An empty array has no storage (data_ptr() is null): memcpy must not see it.
  if (nbytes > 0) std::memcpy(t.data_ptr(), bytes.data() + data_start, nbytes);
  if (order == '>' && size > 1) ByteSwap(static_cast<char*>(t.data_ptr()), numel, size);
  if (wide) t = WidenUnsigned(t, wide->size, origin, "uint64");
  if (is_fortran && shape.size() > 1) {
    std::vector<int64_t> perm(shape.size());
    for (size_t i = 0; i < perm.size(); ++i) perm[i] = static_cast<int64_t>(perm.size() - 1 - i);
    t = t.permute(perm).contiguous();
  }
  return t;
}

std::string NpyHeader(at::ScalarType dtype, at::IntArrayRef sizes) {
  std::string shape = "(";
  for (size_t i = 0; i < sizes.size(); ++i) shape += (i ? ", " : "") + std::to_string(sizes[i]);
  shape += sizes.size() == 1 ? ",)" : ")";
  std::string header =
      "{'descr': '" + DescrOf(dtype) + "', 'fortran_order': False, 'shape': " + shape + ", }";
  // Pad so that the data starts on a 64-byte boundary, header ends in '\n'.
  size_t prefix = 10;
  size_t total = prefix + header.size() + 1;
  int major = 1;
  if (header.size() + 1 + 64 > 65535) {
    major = 2;
    prefix = 12;
    total = prefix + header.size() + 1;
  }
  header.append((64 - total % 64) % 64, ' ');
  header += '\n';
  std::string out(kMagic, 6);
  out += static_cast<char>(major);
  out += '\0';
  const size_t hl = header.size();
  for (size_t i = 0; i < (major == 1 ? 2u : 4u); ++i)
    out += static_cast<char>((hl >> (8 * i)) & 0xff);
  out += header;
  return out;
}

std::string EncodeNpy(const at::Tensor& tensor) {
  at::Tensor t = tensor.detach().to(at::kCPU).contiguous();
  std::string out = NpyHeader(t.scalar_type(), t.sizes());
  out.append(static_cast<const char*>(t.data_ptr()), t.numel() * t.element_size());
  return out;
}

at::Tensor ReadNpy(const std::string& path) { return DecodeNpy(ReadFile(path), "'" + path + "'"); }

void WriteNpy(const std::string& path, const at::Tensor& tensor) {
  WriteFileAtomic(path, EncodeNpy(tensor));
}

TensorMap ReadNpz(const std::string& path) {
  const std::string where = "'" + path + "'";
  const std::string bytes = ReadFile(path);  // also gives the "no such file" error
  ETHEAD_CHECK(!bytes.empty(), where, ": empty file (0 bytes), not an .npz archive");
  zip_error_t zerr;
  zip_error_init(&zerr);
  zip_source_t* src = zip_source_buffer_create(bytes.data(), bytes.size(), 0, &zerr);
  ETHEAD_CHECK(src, where, ": ", zip_error_strerror(&zerr));
  zip_t* za = zip_open_from_source(src, ZIP_RDONLY, &zerr);
  if (!za) {
    zip_source_free(src);
    std::string msg = zip_error_strerror(&zerr);
    zip_error_fini(&zerr);
    ETHEAD_FAIL(where, ": not a readable .npz (zip) archive: ", msg);
  }
  TensorMap out;
  try {
    const zip_int64_t n = zip_get_num_entries(za, 0);
    for (zip_int64_t i = 0; i < n; ++i) {
      zip_stat_t st;
      zip_stat_init(&st);
      ETHEAD_CHECK(zip_stat_index(za, i, 0, &st) == 0, where, ": cannot stat member ", i);
      std::string name = st.name;
      if (name.size() > 4 && name.compare(name.size() - 4, 4, ".npy") == 0)
        name.resize(name.size() - 4);
      // The sizes in the archive are claims: check them against what the
      // member can hold before allocating for it (a few bytes declaring
      // 4 GB must not allocate 4 GB). Deflate expands at most 1032:1.
      ETHEAD_CHECK((st.valid & ZIP_STAT_SIZE) && (st.valid & ZIP_STAT_COMP_SIZE) &&
                       (st.valid & ZIP_STAT_COMP_METHOD),
                   where, ": member '", name, "' has no recorded size");
      ETHEAD_CHECK(st.comp_method == ZIP_CM_STORE || st.comp_method == ZIP_CM_DEFLATE, where,
                   ": member '", name, "' uses compression method ", st.comp_method,
                   " (.npz members are stored or deflated)");
      const zip_uint64_t most =
          st.comp_method == ZIP_CM_STORE ? st.comp_size : st.comp_size * 1032 + 1024;
      ETHEAD_CHECK(st.size <= most && st.comp_size <= bytes.size(), where, ": member '", name,
                   "' is corrupt: it declares ", st.size, " bytes from ", st.comp_size,
                   " compressed bytes in a ", bytes.size(), "-byte archive");
      zip_file_t* zf = zip_fopen_index(za, i, 0);
      ETHEAD_CHECK(zf, where, ": cannot open member '", st.name, "': ", zip_strerror(za));
      std::string data;
      try {
        data.resize(st.size);
      } catch (const std::exception&) {  // bad_alloc, or length_error past max_size()
        ETHEAD_FAIL(where, ": member '", st.name, "' declares ", st.size,
                    " bytes uncompressed, more than this machine can hold");
      }
      zip_int64_t got = zip_fread(zf, data.data(), st.size);
      const std::string zmsg = got < 0 ? zip_file_strerror(zf) : "short read";
      zip_fclose(zf);
      ETHEAD_CHECK(got == static_cast<zip_int64_t>(st.size), where, ": member '", st.name,
                   "' is corrupt or truncated (", zmsg, ")");
      // libzip checks the CRC only on a read that reaches the end of the
      // member; check it here, as numpy's zipfile does ("Bad CRC-32").
      if (st.valid & ZIP_STAT_CRC) {
        const uint32_t crc = Crc32(data);
        ETHEAD_CHECK(crc == st.crc, where, ": member '", st.name, "' is corrupt: its CRC-32 is ",
                     Hex32(crc), ", the archive records ", Hex32(static_cast<uint32_t>(st.crc)));
      }
      out[name] = DecodeNpy(data, where + " member '" + name + "'");
    }
  } catch (...) {
    zip_discard(za);
    throw;
  }
  zip_discard(za);
  return out;
}

void WriteNpz(const std::string& path, const TensorMap& arrays, bool compress) {
  std::vector<std::string> images;
  images.reserve(arrays.size());
  for (const auto& [name, t] : arrays) {
    const at::Tensor& tensor = t;  // C++17 lambdas cannot capture a structured binding
    images.push_back(
        WithContext("'" + path + "' member '" + name + "'", [&] { return EncodeNpy(tensor); }));
  }
  WriteAtomicWith(path, [&](const std::string& tmp) {
    int err = 0;
    zip_t* za = zip_open(tmp.c_str(), ZIP_CREATE | ZIP_TRUNCATE, &err);
    ETHEAD_CHECK(za, "cannot create '", tmp, "' (libzip error ", err, ")");
    size_t k = 0;
    for (const auto& [name, t] : arrays) {
      const std::string& img = images[k++];
      zip_source_t* s = zip_source_buffer(za, img.data(), img.size(), 0);
      zip_int64_t idx = s ? zip_file_add(za, (name + ".npy").c_str(), s, ZIP_FL_ENC_UTF_8) : -1;
      if (idx < 0) {
        if (s) zip_source_free(s);
        std::string msg = zip_strerror(za);
        zip_discard(za);
        ETHEAD_FAIL("'", path, "': cannot add member '", name, "': ", msg);
      }
      zip_set_file_compression(za, idx, compress ? ZIP_CM_DEFLATE : ZIP_CM_STORE, 0);
      // A fixed member time (1980-01-01 00:00, the earliest DOS date) instead
      // of the clock's, so that equal arrays give byte-identical files.
      zip_file_set_dostime(za, idx, 0, (0 << 9) | (1 << 5) | 1, 0);
    }
    if (zip_close(za) != 0) {
      std::string msg = zip_strerror(za);
      zip_discard(za);
      ETHEAD_FAIL("'", path, "': cannot write archive: ", msg);
    }
  });
}

at::Tensor NpzGet(const TensorMap& arrays, const std::string& name, const std::string& path,
                  int64_t expected_dims) {
  auto it = arrays.find(name);
  if (it == arrays.end()) {
    std::string have;
    for (const auto& [k, v] : arrays) have += (have.empty() ? "" : ", ") + k;
    ETHEAD_FAIL("'", path, "': missing array '", name, "' (has: ", have, ")");
  }
  ETHEAD_CHECK(expected_dims < 0 || it->second.dim() == expected_dims, "'", path, "': array '",
               name, "' has ", it->second.dim(), " dimensions, expected ", expected_dims);
  return it->second;
}

// --- NpzReader (io/npz_reader.h) --------------------------------------------

NpzReader::NpzReader(const std::string& path) : path_(path) {
  ETHEAD_CHECK(std::filesystem::is_regular_file(path), "'", path, "': no such file");
  int err = 0;
  zip_t* za = zip_open(path.c_str(), ZIP_RDONLY, &err);
  if (!za) {
    zip_error_t zerr;
    zip_error_init_with_code(&zerr, err);
    std::string msg = zip_error_strerror(&zerr);
    zip_error_fini(&zerr);
    ETHEAD_FAIL("'", path, "': not a readable .npz (zip) archive: ", msg);
  }
  zip_ = za;
  const zip_int64_t n = zip_get_num_entries(za, 0);
  for (zip_int64_t i = 0; i < n; ++i) {
    const char* raw = zip_get_name(za, i, 0);
    if (!raw) continue;
    std::string name = raw;
    if (name.size() > 4 && name.compare(name.size() - 4, 4, ".npy") == 0)
      name.resize(name.size() - 4);
    index_[name] = i;
  }
}

NpzReader::~NpzReader() {
  if (zip_) zip_discard(static_cast<zip_t*>(zip_));
}

std::vector<std::string> NpzReader::Names() const {
  std::vector<std::string> names;
  for (const auto& [name, i] : index_) names.push_back(name);
  return names;
}

bool NpzReader::Has(const std::string& name) const { return index_.count(name) > 0; }

at::Tensor NpzReader::Read(const std::string& name) const {
  const std::string where = "'" + path_ + "'";
  auto it = index_.find(name);
  ETHEAD_CHECK(it != index_.end(), where, ": no member '", name, "'");
  auto* za = static_cast<zip_t*>(zip_);
  zip_stat_t st;
  zip_stat_init(&st);
  ETHEAD_CHECK(zip_stat_index(za, it->second, 0, &st) == 0, where, ": cannot stat member '", name,
               "'");
  zip_file_t* zf = zip_fopen_index(za, it->second, 0);
  ETHEAD_CHECK(zf, where, ": cannot open member '", name, "': ", zip_strerror(za));
  std::string data(st.size, '\0');
  const zip_int64_t got = zip_fread(zf, data.data(), st.size);
  const std::string zmsg = got < 0 ? zip_file_strerror(zf) : "short read";
  zip_fclose(zf);
  ETHEAD_CHECK(got == static_cast<zip_int64_t>(st.size), where, ": member '", name,
               "' is corrupt or truncated (", zmsg, ")");
  if (st.valid & ZIP_STAT_CRC) {
    const uint32_t crc = Crc32(data);
    ETHEAD_CHECK(crc == st.crc, where, ": member '", name, "' is corrupt: its CRC-32 is ",
                 Hex32(crc), ", the archive records ", Hex32(static_cast<uint32_t>(st.crc)));
  }
  return DecodeNpy(data, where + " member '" + name + "'");
}

}  // namespace ethead::io
