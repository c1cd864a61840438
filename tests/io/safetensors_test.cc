// safetensors against an independent writer and reader (struct + json in
// Python, as the format describes it), and every malformed-file error.
#include "ethead/io/safetensors.h"

#include <ATen/Functions.h>
#include <gtest/gtest.h>

#include <array>
#include <cstring>

#include "common/test_util.h"
#include "ethead/core/config.h"
#include "ethead/core/error.h"
#include "ethead/io/file_util.h"

namespace ethead::io {
namespace {

using ethead::testing::RunPython;
using ethead::testing::Succeeded;
using ethead::testing::TempDir;

void ExpectBytes(const at::Tensor& t, const std::string& raw, const std::string& what) {
  at::Tensor c = t.contiguous();
  ASSERT_EQ(static_cast<size_t>(c.numel() * c.element_size()), raw.size()) << what;
  if (raw.empty()) return;  // empty tensors have no storage (null data_ptr)
  EXPECT_EQ(std::memcmp(c.data_ptr(), raw.data(), raw.size()), 0) << what;
}

TEST(SafeTensors, ReadsIndependentWriterBitExactly) {
  TempDir dir;
  ASSERT_TRUE(Succeeded(
      RunPython("io/io_reference.py", "write-st " + (dir / "ref.safetensors") + " " + dir.path())));
  SafeTensorsFile f(dir / "ref.safetensors");
  EXPECT_EQ(f.metadata().at("source"), "io_reference.py");
  const std::vector<std::pair<std::string, at::ScalarType>> want = {
      {"float16", at::kHalf},     {"float32", at::kFloat}, {"float64", at::kDouble},
      {"int8", at::kChar},        {"int16", at::kShort},   {"int32", at::kInt},
      {"int64", at::kLong},       {"uint8", at::kByte},    {"bool", at::kBool},
      {"bfloat16", at::kBFloat16}};
  for (const auto& [name, type] : want) {
    at::Tensor t = f.Get("t." + name);
    EXPECT_EQ(t.scalar_type(), type) << name;
    ExpectBytes(t, ReadFile(dir / ("st_" + name + ".raw")), name);
    if (name != "bfloat16") {
      Json meta = LoadJsonFile(dir / ("st_" + name + ".json"));
      EXPECT_EQ(t.sizes().vec(), meta["shape"].get<std::vector<int64_t>>()) << name;
    }
  }
  ExpectBytes(f.Get("a.odd"), std::string("\x01\x02\x03", 3), "a.odd");
}

// NumPy's and safetensors' unsigned types above U8 (issue: the readers refused
// them): U16 -> int32, U32 and U64 -> int64 with the values numpy wrote, and a
// U64 past int64's range is an error naming the file and the tensor.
TEST(SafeTensors, UnsignedTypesAreWidenedToTheirValues) {
  TempDir dir;
  ASSERT_TRUE(Succeeded(RunPython("io/io_reference.py", "write-st-unsigned " + dir.path())));
  SafeTensorsFile f(dir / "u.safetensors");
  const std::vector<std::pair<std::string, at::ScalarType>> want = {
      {"u16", at::kInt}, {"u32", at::kLong}, {"u64", at::kLong}};
  for (const auto& [name, type] : want) {
    const at::Tensor t = f.Get(name);
    EXPECT_EQ(t.scalar_type(), type) << name;
    EXPECT_EQ(SafeTensorsDtype(f.info(name).dtype), type) << name;
    ExpectBytes(t.to(at::kLong), ReadFile(dir / (name + ".i8")), name);
  }
  EXPECT_EQ(f.Get("u32").sizes().vec(), (std::vector<int64_t>{3, 4}));
  // Written back, they are signed types of the result's width.
  SaveSafeTensors(dir / "back.safetensors", f.GetAll());
  SafeTensorsFile back(dir / "back.safetensors");
  EXPECT_EQ(back.info("u16").dtype, "I32");
  EXPECT_EQ(back.info("u32").dtype, "I64");
  EXPECT_TRUE(at::equal(back.Get("u32"), f.Get("u32")));

  SafeTensorsFile over(dir / "u64_over.safetensors");
  std::string msg;
  try {
    over.Get("big");
  } catch (const Error& e) {
    msg = e.what();
  }
  EXPECT_NE(msg.find("u64_over.safetensors"), std::string::npos) << msg;
  EXPECT_NE(msg.find("tensor 'big'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("9223372036854775815 exceeds the int64 maximum"), std::string::npos) << msg;
}

TEST(SafeTensors, TensorsAliasTheMappingAndOutliveTheFile) {
  TempDir dir;
  at::Tensor big = at::arange(1024, at::kFloat);
  SaveSafeTensors(dir / "m.safetensors", {{"w", big}});
  at::Tensor t;
  {
    SafeTensorsFile f(dir / "m.safetensors");
    t = f.Get("w");
  }
  std::filesystem::remove(dir / "m.safetensors");
  EXPECT_TRUE(at::equal(t, big));
  t.add_(1);  // copy-on-write: legal, and the file (gone anyway) is untouched
  EXPECT_FLOAT_EQ(t[5].item<float>(), 6.f);
}

TEST(SafeTensors, IndependentReaderReadsWhatWeWrote) {
  TempDir dir;
  ASSERT_TRUE(Succeeded(RunPython("io/io_reference.py", "write-npy " + dir.path())));
  TensorMap m;
  for (const char* dt :
       {"float16", "float32", "float64", "int8", "int16", "int32", "int64", "uint8", "bool"}) {
    m[std::string("t.") + dt] = ReadNpy(dir / (std::string(dt) + ".npy"));
  }
  SaveSafeTensors(dir / "ours.safetensors", m, {{"format", "pt"}, {"who", "ethead"}});
  EXPECT_TRUE(Succeeded(RunPython("io/io_reference.py", "check-st " + (dir / "ours.safetensors"))));
  // and round trip, bf16 included
  m["t.bf"] = at::randn({3, 5}).to(at::kBFloat16);
  SaveSafeTensors(dir / "rt.safetensors", m);
  TensorMap back = LoadSafeTensors(dir / "rt.safetensors");
  ASSERT_EQ(back.size(), m.size());
  for (const auto& [k, v] : m) EXPECT_TRUE(at::equal(back.at(k), v)) << k;
}

std::string ErrorOf(const std::string& path) {
  try {
    SafeTensorsFile f(path);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(SafeTensors, MalformedFilesGiveClearErrors) {
  TempDir dir;
  ASSERT_TRUE(Succeeded(RunPython("io/io_reference.py", "write-bad " + dir.path())));
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"missing.safetensors", "cannot open"},
      {"short.safetensors", "truncated safetensors file"},
      {"hdr_past_end.safetensors", "runs past the end of the file"},
      {"truncated_header.safetensors", "runs past the end of the file"},
      {"offsets_out.safetensors", "out of range"},
      {"overlap.safetensors", "overlap"},
      {"bad_dtype.safetensors", "unsupported safetensors dtype 'C64'"},
      {"bad_json.safetensors", "malformed JSON"},
  };
  for (const auto& [file, needle] : cases) {
    const std::string msg = ErrorOf(dir / file);
    EXPECT_NE(msg.find(needle), std::string::npos) << file << ": " << msg;
    EXPECT_NE(msg.find(file), std::string::npos) << file << ": " << msg;
  }
  SaveSafeTensors(dir / "ok.safetensors", {{"a", at::ones({2})}});
  SafeTensorsFile f(dir / "ok.safetensors");
  EXPECT_THROW(f.Get("b"), Error);
}

// Every file ethead writes carries its format version; a newer one is refused
// by name, an older or unstamped one is read.
TEST(SafeTensors, FormatVersionIsStampedAndANewerOneRefused) {
  TempDir dir;
  SaveSafeTensors(dir / "ours.safetensors", {{"a", at::ones({2})}});
  EXPECT_EQ(SafeTensorsFile(dir / "ours.safetensors").metadata().at(kFormatVersionKey),
            std::to_string(kFormatVersion));
  auto write = [&](const std::string& file, const std::string& version) {
    const std::string header = R"({"__metadata__":{"ethead.format_version":")" + version +
                               R"("},"x":{"dtype":"F32","shape":[1],"data_offsets":[0,4]}})";
    const uint64_t n = header.size();
    WriteFileAtomic(dir / file, std::string(reinterpret_cast<const char*>(&n), 8) + header +
                                    std::string(4, '\0'));
  };
  write("newer.safetensors", std::to_string(kFormatVersion + 1));
  const std::string msg = ErrorOf(dir / "newer.safetensors");
  EXPECT_NE(msg.find("newer.safetensors"), std::string::npos) << msg;
  EXPECT_NE(
      msg.find("written by a newer ethead (file format " + std::to_string(kFormatVersion + 1)),
      std::string::npos)
      << msg;
  write("garbled.safetensors", "one");
  EXPECT_NE(ErrorOf(dir / "garbled.safetensors").find("is not a number"), std::string::npos);
  write("same.safetensors", std::to_string(kFormatVersion));
  EXPECT_EQ(LoadSafeTensors(dir / "same.safetensors").at("x").numel(), 1);
}

// A header alone, with 0 data bytes. The reference implementation
// (huggingface/safetensors) computes the element count with checked_mul and
// refuses these with ValidationOverflow: 2^32 * 2^32 elements wrap to 0 in
// 64 bits, 2^62 float32 elements need 2^64 bytes (wrapping to 0 too).
TEST(SafeTensors, ShapeWhoseSizeOverflowsIsRefused) {
  TempDir dir;
  // (header, what the message says, where it says it is)
  const std::vector<std::array<std::string, 3>> cases = {
      {R"({"x":{"dtype":"F32","shape":[4294967296,4294967296],"data_offsets":[0,0]}})",
       "more elements than int64 counts", "' tensor 'x'"},
      {R"({"x":{"dtype":"F32","shape":[4294967296,1073741824],"data_offsets":[0,0]}})",
       "needs more bytes", "' tensor 'x'"},
      // Past int64: refused while the header's JSON is read, naming the key.
      {R"({"x":{"dtype":"U8","shape":[18446744073709551615,0],"data_offsets":[0,0]}})",
       "is 18446744073709551615, outside the integer range", "key 'x.shape[0]'"},
  };
  int k = 0;
  for (const auto& [header, needle, where] : cases) {
    const std::string file = "overflow" + std::to_string(k++) + ".safetensors";
    const uint64_t n = header.size();
    WriteFileAtomic(dir / file, std::string(reinterpret_cast<const char*>(&n), 8) + header);
    const std::string msg = ErrorOf(dir / file);
    EXPECT_NE(msg.find(needle), std::string::npos) << file << ": " << msg;
    EXPECT_NE(msg.find(file + "'"), std::string::npos) << file << ": " << msg;
    EXPECT_NE(msg.find(where), std::string::npos) << file << ": " << msg;
  }
}

// The class of an input fuzz_npy found in .npy (docs/fuzzing.md): a shape with
// an empty dimension has no element, so the element count passes, but
// LibTorch's strides (empty dimensions counted as 1) overflow; its c10::Error
// named no file.
TEST(SafeTensors, EmptyShapeWhoseStridesOverflowIsRefused) {
  TempDir dir;
  const std::string header =
      R"({"t":{"dtype":"F32","shape":[0,1099511627776,1099511627776],"data_offsets":[0,0]}})";
  std::string bytes(8, '\0');
  for (int i = 0; i < 8; ++i) bytes[i] = static_cast<char>((header.size() >> (8 * i)) & 0xff);
  WriteFileAtomic(dir / "strides.safetensors", bytes + header);
  const std::string msg = ErrorOf(dir / "strides.safetensors");
  EXPECT_NE(msg.find("strides.safetensors"), std::string::npos) << msg;
  EXPECT_NE(msg.find("overflows int64 strides"), std::string::npos) << msg;
}

}  // namespace
}  // namespace ethead::io
