// .npy/.npz against numpy itself (through the reference interpreter): numpy
// writes, we read; we write, numpy reads; every supported dtype.
#include "ethead/io/npy.h"

#include <ATen/Functions.h>
#include <gtest/gtest.h>

#include <chrono>
#include <cstring>
#include <functional>
#include <thread>

#include "common/test_util.h"
#include "ethead/core/config.h"
#include "ethead/core/error.h"
#include "ethead/io/file_util.h"
#include "ethead/io/npz_reader.h"

namespace ethead::io {
namespace {

using ethead::testing::RunPython;
using ethead::testing::Succeeded;
using ethead::testing::TempDir;

const char* kDtypes[] = {"float16", "float32", "float64", "int8", "int16",
                         "int32",   "int64",   "uint8",   "bool"};

at::ScalarType FromNumpyName(const std::string& n) {
  if (n == "float16") return at::kHalf;
  if (n == "float32") return at::kFloat;
  if (n == "float64") return at::kDouble;
  if (n == "int8") return at::kChar;
  if (n == "int16") return at::kShort;
  if (n == "int32") return at::kInt;
  if (n == "int64") return at::kLong;
  if (n == "uint8") return at::kByte;
  if (n == "bool") return at::kBool;
  ADD_FAILURE() << "dtype " << n;
  return at::kFloat;
}

// The array numpy described in NAME.json / NAME.raw (C order, little-endian).
at::Tensor LoadRaw(const std::string& dir, const std::string& name) {
  Json meta = LoadJsonFile(dir + "/" + name + ".json");
  std::string raw = ReadFile(dir + "/" + name + ".raw");
  at::Tensor t = at::empty(meta["shape"].get<std::vector<int64_t>>(),
                           at::TensorOptions().dtype(FromNumpyName(meta["dtype"])));
  EXPECT_EQ(raw.size(), static_cast<size_t>(t.numel() * t.element_size())) << name;
  if (!raw.empty()) std::memcpy(t.data_ptr(), raw.data(), raw.size());  // empty: no storage
  return t;
}

void ExpectBitEqual(const at::Tensor& got, const at::Tensor& want, const std::string& what) {
  ASSERT_EQ(got.scalar_type(), want.scalar_type()) << what;
  ASSERT_EQ(got.sizes(), want.sizes()) << what;
  at::Tensor g = got.contiguous(), w = want.contiguous();
  if (w.numel() == 0) return;  // empty tensors have no storage (null data_ptr)
  EXPECT_EQ(std::memcmp(g.data_ptr(), w.data_ptr(), w.numel() * w.element_size()), 0) << what;
}

class NpyTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(Succeeded(RunPython("io/io_reference.py", "write-npy " + dir_.path())));
  }
  TempDir dir_;
};

TEST_F(NpyTest, ReadsWhatNumpyWrote) {
  for (const char* dt : kDtypes) {
    at::Tensor want = LoadRaw(dir_.path(), dt);
    ExpectBitEqual(ReadNpy(dir_ / (std::string(dt) + ".npy")), want, dt);
  }
  for (const char* archive : {"stored.npz", "deflated.npz"}) {
    TensorMap m = ReadNpz(dir_ / archive);
    EXPECT_EQ(m.size(), std::size(kDtypes));
    for (const char* dt : kDtypes)
      ExpectBitEqual(NpzGet(m, dt, archive), LoadRaw(dir_.path(), dt),
                     std::string(archive) + ":" + dt);
  }
}

// NpzReader gives the same members as ReadNpz, one at a time.
TEST_F(NpyTest, NpzReaderReadsMembersOneAtATime) {
  for (const char* archive : {"stored.npz", "deflated.npz"}) {
    const NpzReader r(dir_ / archive);
    EXPECT_EQ(r.Names().size(), std::size(kDtypes));
    for (const char* dt : kDtypes)
      ExpectBitEqual(r.Read(dt), LoadRaw(dir_.path(), dt), std::string(archive) + ":" + dt);
    EXPECT_FALSE(r.Has("absent"));
    EXPECT_THROW(r.Read("absent"), Error);
  }
  EXPECT_THROW(NpzReader(dir_ / "missing.npz"), Error);
  EXPECT_THROW(NpzReader(dir_ / "float32.npy"), Error);  // not a zip archive
}

TEST_F(NpyTest, ReadsFortranOrderAndBigEndian) {
  ExpectBitEqual(ReadNpy(dir_ / "fortran.npy"), LoadRaw(dir_.path(), "fortran"), "fortran");
  ExpectBitEqual(ReadNpy(dir_ / "bigendian.npy"), LoadRaw(dir_.path(), "bigendian"), "bigendian");
}

TEST_F(NpyTest, NumpyReadsWhatWeWrote) {
  TensorMap all;
  for (const char* dt : kDtypes) {
    at::Tensor t = LoadRaw(dir_.path(), dt);
    WriteNpy(dir_ / (std::string("ours_") + dt + ".npy"), t);
    all[dt] = t;
  }
  WriteNpz(dir_ / "ours_stored.npz", all, /*compress=*/false);
  WriteNpz(dir_ / "ours_deflated.npz", all, /*compress=*/true);
  EXPECT_TRUE(Succeeded(RunPython("io/io_reference.py", "check-npy " + dir_.path())));
}

TEST(Npz, EqualArraysGiveByteIdenticalFiles) {
  TempDir dir;
  TensorMap m = {{"a", at::arange(10, at::kFloat)}, {"b", at::ones({2, 3}, at::kDouble)}};
  WriteNpz(dir / "one.npz", m);
  // Member time stamps have a 2 s resolution: wait past one tick.
  std::this_thread::sleep_for(std::chrono::milliseconds(2100));
  WriteNpz(dir / "two.npz", m);
  EXPECT_EQ(ReadFile(dir / "one.npz"), ReadFile(dir / "two.npz"));
}

TEST_F(NpyTest, WritesNonContiguousTensorsInLogicalOrder) {
  at::Tensor t = at::arange(12, at::kFloat).reshape({3, 4}).t();  // a transposed view
  WriteNpy(dir_ / "t.npy", t);
  EXPECT_TRUE(at::equal(ReadNpy(dir_ / "t.npy"), t.contiguous()));
}

TEST_F(NpyTest, UnsupportedDtypeNamesFileAndMember) {
  try {
    ReadNpz(dir_ / "unsupported.npz");
    FAIL() << "no error";
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("unsupported.npz"), std::string::npos) << msg;
    EXPECT_NE(msg.find("weird"), std::string::npos) << msg;
    EXPECT_NE(msg.find("unsupported dtype '<c8'"), std::string::npos) << msg;
  }
}

TEST(NpyErrors, MissingFileAndBadArchive) {
  TempDir dir;
  EXPECT_THROW(
      {
        try {
          ReadNpz(dir / "nope.npz");
        } catch (const Error& e) {
          EXPECT_NE(std::string(e.what()).find("nope.npz': no such file"), std::string::npos)
              << e.what();
          throw;
        }
      },
      Error);
  ASSERT_TRUE(Succeeded(RunPython("io/io_reference.py", "write-bad " + dir.path())));
  try {
    ReadNpz(dir / "not_zip.npz");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("not a readable .npz"), std::string::npos) << e.what();
  }
  WriteFileAtomic(dir / "trunc.npy", EncodeNpy(at::ones({100})).substr(0, 200));
  try {
    ReadNpy(dir / "trunc.npy");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("data truncated"), std::string::npos) << e.what();
  }
  TensorMap m{{"a", at::ones({2})}};
  try {
    NpzGet(m, "exp", "seq.npz");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("'seq.npz': missing array 'exp' (has: a)"),
              std::string::npos)
        << e.what();
  }
}

// Inputs numpy refuses, and the unsigned dtypes (io_reference.py write-strict
// states numpy's behaviour for each).
class NpyStrictTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(Succeeded(RunPython("io/io_reference.py", "write-strict " + dir_.path())));
  }
  std::string ErrorOf(const std::function<void()>& fn) {
    try {
      fn();
    } catch (const Error& e) {
      return e.what();
    }
    return "";
  }
  TempDir dir_;
};

// numpy's astype gives the expected values: uint16 -> int32, uint32 and
// uint64 -> int64, big-endian too; a FLAME-sized uint32 faces array.
TEST_F(NpyStrictTest, ReadsUnsignedIntegersWidened) {
  const TensorMap m = ReadNpz(dir_ / "unsigned.npz");
  for (const char* k : {"u16", "u32", "u64", "faces", "u32be"}) {
    const at::Tensor want = LoadRaw(dir_.path(), std::string(k) + "_wide");
    ExpectBitEqual(ReadNpy(dir_ / (std::string(k) + ".npy")), want, k);
    ExpectBitEqual(NpzGet(m, k, "unsigned.npz"), want, std::string("npz:") + k);
  }
  EXPECT_EQ(ReadNpy(dir_ / "u16.npy").scalar_type(), at::kInt);
  EXPECT_EQ(ReadNpy(dir_ / "u32.npy")[1][2].item<int64_t>(), 4294967295);
}

TEST_F(NpyStrictTest, Uint64PastInt64MaxIsRefused) {
  const std::string msg = ErrorOf([&] { ReadNpy(dir_ / "u64_big.npy"); });
  EXPECT_NE(msg.find("u64_big.npy"), std::string::npos) << msg;
  EXPECT_NE(msg.find("uint64 value 9223372036854775808 exceeds the int64 maximum"),
            std::string::npos)
      << msg;
}

// numpy: zipfile.BadZipFile "Bad CRC-32 for file 'a.npy'".
TEST_F(NpyStrictTest, MemberWithBadCrcIsRefused) {
  for (const char* archive : {"badcrc_stored.npz", "badcrc_deflated.npz"}) {
    const std::string msg = ErrorOf([&] { ReadNpz(dir_ / archive); });
    EXPECT_NE(msg.find(archive), std::string::npos) << msg;
    EXPECT_NE(msg.find("member 'a.npy'"), std::string::npos) << msg;
    EXPECT_NE(msg.find("CRC"), std::string::npos) << msg;
  }
}

TEST_F(NpyStrictTest, NpzReaderRefusesABadCrcNamingTheMember) {
  for (const char* archive : {"badcrc_stored.npz", "badcrc_deflated.npz"}) {
    const NpzReader r(dir_ / archive);
    EXPECT_EQ(r.Read("ok").numel(), 3);
    const std::string msg = ErrorOf([&] { r.Read("a"); });
    EXPECT_NE(msg.find(archive), std::string::npos) << msg;
    EXPECT_NE(msg.find("member 'a'"), std::string::npos) << msg;
    EXPECT_NE(msg.find("CRC"), std::string::npos) << msg;
  }
}

// No numpy array has a negative dimension (np.empty: "negative dimensions are
// not allowed") or 2^62 x 8 float32 elements ("array is too big").
TEST_F(NpyStrictTest, NegativeAndOverflowingShapesAreRefused) {
  std::string msg = ErrorOf([&] { ReadNpy(dir_ / "negshape.npy"); });
  EXPECT_NE(msg.find("negshape.npy"), std::string::npos) << msg;
  EXPECT_NE(msg.find("dimension '-58', not a non-negative integer"), std::string::npos) << msg;
  msg = ErrorOf([&] { ReadNpy(dir_ / "hugeshape.npy"); });
  EXPECT_NE(msg.find("hugeshape.npy"), std::string::npos) << msg;
  EXPECT_NE(msg.find("than int64 counts"), std::string::npos) << msg;
  msg = ErrorOf([&] {
    using namespace std::string_literals;
    DecodeNpy(
        "\x93NUMPY\x01\x00\x4a\x00{'descr': '<f4', 'fortran_order': False, 'shape': "
        "(99999999999999999999,)}"s,
        "text");
  });
  EXPECT_NE(msg.find("past the largest int64"), std::string::npos) << msg;
}

// Inputs the fuzzers found (fuzz/corpus/, docs/fuzzing.md).
std::string CorpusFile(const std::string& name) {
  return std::string(ETHEAD_SOURCE_DIR) + "/fuzz/corpus/" + name;
}

// The message of the ethead::Error ReadNpy(path) throws ("" if none).
std::string NpyError(const std::string& path) {
  try {
    ReadNpy(path);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

// fuzz_npz: 460 bytes whose central directory declares a 4 GB member; the
// reader allocated what the archive claimed before reading a byte of it.
TEST(NpzFuzzFindings, DeclaredSizesAreCheckedBeforeAllocating) {
  const std::string path = CorpusFile("npz/oom-member-declares-4gb.npz");
  std::string msg;
  try {
    ReadNpz(path);
  } catch (const Error& e) {
    msg = e.what();
  }
  EXPECT_NE(msg.find(path), std::string::npos) << msg;
  EXPECT_NE(msg.find("is corrupt: it declares 41271953"), std::string::npos) << msg;
}

// fuzz_npy under UBSan: numpy's empty arrays (shape (0, 5)) have no storage,
// and DecodeNpy passed its null data pointer to memcpy (undefined behaviour,
// reported by the sanitizer build, scripts/sanitize_test.sh).
TEST(NpyFuzzFindings, EmptyArrayIsRead) {
  const at::Tensor t = ReadNpy(CorpusFile("npy/seed-empty.npy"));
  EXPECT_EQ(t.sizes(), (at::IntArrayRef{0, 5}));
  EXPECT_EQ(t.scalar_type(), at::kFloat);
  EXPECT_EQ(DecodeNpy(EncodeNpy(t), "again").sizes(), (at::IntArrayRef{0, 5}));
}

// fuzz_npy (crash-empty-shape-overflows-strides.npy): shape (0, 870190507,
// 77047862, 740) has no element, but LibTorch's strides (empty dimensions
// counted as 1) overflow int64; at::empty threw a c10::Error naming no file.
TEST(NpyFuzzFindings, EmptyShapeWhoseStridesOverflowIsRefused) {
  const std::string path = CorpusFile("npy/crash-empty-shape-overflows-strides.npy");
  const std::string msg = NpyError(path);
  EXPECT_NE(msg.find(path), std::string::npos) << msg;
  EXPECT_NE(msg.find("overflows int64 strides"), std::string::npos) << msg;
}

// A '<u4' array is handed out as int64: the strides bound must use 8 bytes an
// element, or the array is read but cannot be written back (fuzz_npy, CI).
TEST(NpyFuzzFindings, WideUnsignedEmptyShapeIsBoundedAtItsResultWidth) {
  const std::string path = CorpusFile("npy/crash-wide-unsigned-empty-overflows-strides.npy");
  const std::string msg = NpyError(path);
  EXPECT_NE(msg.find(path), std::string::npos) << msg;
  EXPECT_NE(msg.find("overflows int64 strides"), std::string::npos) << msg;
}

}  // namespace
}  // namespace ethead::io
