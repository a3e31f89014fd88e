#include "lasernet/convert/pickle_reader.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <random>

#include "checkpoint_test_support.h"
#include "lasernet/model_io/format_error.h"

namespace lasernet::convert {
namespace {

using ::testing::HasSubstr;
using Kind = PickleValue::Kind;
using testing::PickleWriter;

std::vector<std::uint8_t> state_dict_program() {
  PickleWriter w;
  w.proto(2).global("collections", "OrderedDict").op(')').op('R').op('q').byte(0);
  w.mark().str("head.weight").tensor("FloatStorage", "0", 6, 0, {2, 3}, {3, 1});
  w.str("bn.num_batches_tracked").tensor("LongStorage", "1", 1, 0, {}, {});
  w.op('u');
  // state_dict()'s _metadata attribute arrives as BUILD state.
  w.op('}').op('b').stop();
  return w.bytes;
}

std::string error_of(const std::vector<std::uint8_t>& program) {
  return testing::format_error_of([&] { read_pickle(program.data(), program.size(), "ckpt"); });
}

TEST(PickleReader, ReadsATorchStateDict) {
  const auto program = state_dict_program();
  const PicklePtr root = read_pickle(program.data(), program.size(), "ckpt");
  ASSERT_EQ(root->kind, Kind::kDict);
  ASSERT_EQ(root->entries.size(), 2u);
  EXPECT_EQ(root->entries[0].first->text, "head.weight");
  const TensorRecord& t = root->entries[0].second->tensor;
  EXPECT_EQ(root->entries[0].second->kind, Kind::kTensor);
  EXPECT_EQ(t.storage_key, "0");
  EXPECT_EQ(t.storage_dtype, "float32");
  EXPECT_EQ(t.storage_numel, 6);
  EXPECT_EQ(t.shape, (std::vector<std::int64_t>{2, 3}));
  EXPECT_EQ(t.stride, (std::vector<std::int64_t>{3, 1}));
  EXPECT_EQ(root->entries[1].second->tensor.storage_dtype, "int64");
}

TEST(PickleReader, RefusesGlobalsThatCouldRunCode) {
  PickleWriter w;
  w.proto(2).global("posix", "system").str("touch /tmp/pwned").op(0x85).op('R').stop();
  EXPECT_THAT(error_of(w.bytes), HasSubstr("ckpt: pickle offset 2: global 'posix.system' is not allowed"));

  PickleWriter stack_global;
  stack_global.proto(4).op(0x8c).byte(8);
  for (char c : std::string("builtins")) stack_global.byte(c);
  stack_global.op(0x8c).byte(4);
  for (char c : std::string("eval")) stack_global.byte(c);
  stack_global.op(0x93).stop();
  EXPECT_THAT(error_of(stack_global.bytes), HasSubstr("global 'builtins.eval' is not allowed"));

  PickleWriter call_storage;
  call_storage.proto(2).global("torch", "FloatStorage").op(')').op('R').stop();
  EXPECT_THAT(error_of(call_storage.bytes), HasSubstr("'torch.FloatStorage' cannot be called"));
}

TEST(PickleReader, RefusesOpcodesATensorCheckpointNeverHas) {
  PickleWriter inst;
  inst.proto(2).mark().op('i');
  for (char c : std::string("os\nsystem\n")) inst.byte(c);
  EXPECT_THAT(error_of(inst.bytes), HasSubstr("opcode 0x69 (INST) is not allowed"));
  PickleWriter newobj;
  newobj.proto(2).global("collections", "OrderedDict").op(')').op(0x81).stop();
  EXPECT_THAT(error_of(newobj.bytes), HasSubstr("(NEWOBJ) is not allowed"));
  PickleWriter persid;
  persid.proto(2).op('P').stop();
  EXPECT_THAT(error_of(persid.bytes), HasSubstr("(PERSID) is not allowed"));
  PickleWriter bad_memo;
  bad_memo.proto(2).op('h').byte(7).stop();
  EXPECT_THAT(error_of(bad_memo.bytes), HasSubstr("memo index 7 was never stored"));
  PickleWriter bad_pid;
  bad_pid.proto(2).str("not a tuple").op('Q').stop();
  EXPECT_THAT(error_of(bad_pid.bytes), HasSubstr("persistent id is not ('storage'"));
  EXPECT_THAT(error_of({0x80, 0x02, '0', '.'}), HasSubstr("pops an empty stack"));
}

// Found by fuzz_pickle: a container that held itself was a shared_ptr cycle, leaked.
TEST(PickleReader, RefusesContainersThatWouldHoldThemselves) {
  EXPECT_THAT(error_of({0x80, 0x02, ']', '2', 'a', '.'}), HasSubstr("APPEND would make a list contain itself"));
  EXPECT_THAT(error_of({0x80, 0x02, ']', '2', '(', 'K', 1, 'h', 0, 'e', '.'}),
              HasSubstr("memo index 0 was never stored"));
  EXPECT_THAT(error_of({0x80, 0x02, ']', 'q', 0, '(', 'K', 1, 'h', 0, 'e', '.'}),
              HasSubstr("APPENDS would make a list contain itself"));
  EXPECT_THAT(error_of({0x80, 0x02, '}', 'q', 0, 'K', 1, 'h', 0, 's', '.'}),
              HasSubstr("SETITEM would make a dict contain itself"));
  // Through another container: d = {}; l = [d]; d[1] = l.
  EXPECT_THAT(error_of({0x80, 0x02, '}', 'q', 0, '(', 'K', 1, ']', 'h', 0, 'a', 'u', '.'}),
              HasSubstr("SETITEMS would make a dict contain itself"));
  // Sharing without a cycle stays allowed: l = []; m = [l, l].
  EXPECT_EQ(error_of({0x80, 0x02, ']', 'q', 0, '0', ']', 'h', 0, 'a', 'h', 0, 'a', '.'}), "no error");
}

TEST(PickleReader, EveryTruncationIsAnError) {
  const auto program = state_dict_program();
  for (std::size_t len = 0; len < program.size(); ++len)
    EXPECT_NE(error_of({program.begin(), program.begin() + static_cast<std::ptrdiff_t>(len)}), "no error") << len;
}

// Random corruption must end in a result or a FormatError, never a crash or a hang (run under the
// sanitizers in CI).
TEST(PickleReader, SurvivesRandomCorruption) {
  const auto program = state_dict_program();
  std::mt19937 rng(11);
  int refused = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    std::vector<std::uint8_t> bad = program;
    const int flips = 1 + static_cast<int>(rng() % 4);
    for (int f = 0; f < flips; ++f) bad[rng() % bad.size()] = static_cast<std::uint8_t>(rng());
    try {
      read_pickle(bad.data(), bad.size(), "fuzz");
    } catch (const model_io::FormatError&) {
      ++refused;
    }
  }
  EXPECT_GT(refused, 1000);
}

TEST(PickleReader, FreesTuplesNestedFarDeeperThanTheStackWithoutRecursing) {
  // TUPLE1 keeps one value on the stack while nesting it: 300,000 levels in 300 kB of pickle. Its
  // recursive destruction overflowed the stack (SIGSEGV); the value is now freed with a work list.
  PickleWriter w;
  w.proto(2).op(')');
  for (int i = 0; i < 300000; ++i) w.op(0x85);
  w.stop();
  PicklePtr root = read_pickle(w.bytes.data(), w.bytes.size(), "deep");
  int depth = 0;
  for (const PickleValue* v = root.get(); !v->items.empty(); v = v->items[0].get()) ++depth;
  EXPECT_EQ(depth, 300000);
  root.reset();  // would crash here if destruction recursed
}

// numpy.core.multiarray.scalar(numpy.dtype(code, False, True) BUILD (3, order, ...),
//                              _codecs.encode(latin-1 text of the bytes, 'latin1')), as protocol 2 writes it.
std::vector<std::uint8_t> numpy_scalar_program(const std::string& code, const std::string& order,
                                               const std::string& latin1_utf8, const std::string& encoding = "latin1") {
  PickleWriter w;
  w.proto(2).global("numpy.core.multiarray", "scalar").global("numpy", "dtype");
  w.str(code).op(0x89).op(0x88).op(0x87).op('R');
  w.mark().integer(3).str(order).op('N').op('N').op('N').integer(-1).integer(-1).integer(0).tuple().op('b');
  w.global("_codecs", "encode").str(latin1_utf8).str(encoding).op(0x86).op('R');
  w.op(0x86).op('R').stop();
  return w.bytes;
}

TEST(PickleReader, ReadsNumpyScalarsOfNumericDtypesWithoutCallingAnything) {
  // 0.5 as a little-endian double is 00 00 00 00 00 00 E0 3F; protocol 2 carries E0 as U+00E0 (C3 A0).
  const auto half = numpy_scalar_program("f8", "<", std::string("\0\0\0\0\0\0\xC3\xA0?", 9));
  const PicklePtr v = read_pickle(half.data(), half.size(), "ckpt");
  ASSERT_EQ(v->kind, Kind::kFloat);
  EXPECT_EQ(v->real, 0.5);
  // -3 as int64: FD FF .. FF, each byte above 0x7F encoded in two UTF-8 bytes.
  std::string minus_three = "\xC3\xBD";
  for (int i = 0; i < 7; ++i) minus_three += "\xC3\xBF";
  const auto integer = numpy_scalar_program("i8", "<", minus_three);
  const PicklePtr i = read_pickle(integer.data(), integer.size(), "ckpt");
  ASSERT_EQ(i->kind, Kind::kInt);
  EXPECT_EQ(i->integer, -3);
  EXPECT_THAT(error_of(numpy_scalar_program("O", "|", "")), HasSubstr("numpy dtype 'O' is not numeric"));
  EXPECT_THAT(error_of(numpy_scalar_program("f8", ">", std::string(8, '\0'))), HasSubstr("is big-endian"));
  EXPECT_THAT(error_of(numpy_scalar_program("f8", "<", std::string(4, '\0'))), HasSubstr("holds 4 bytes, expected 8"));
  EXPECT_THAT(error_of(numpy_scalar_program("f8", "<", std::string(8, '\0'), "utf-8")),
              HasSubstr("_codecs.encode is only read as (str, 'latin1')"));
  // The helpers it needs are no way in for anything else: numpy.dtype of an object type, or
  // another numpy global, are still refused.
  PickleWriter other;
  other.proto(2).global("numpy", "load").stop();
  EXPECT_THAT(error_of(other.bytes), HasSubstr("global 'numpy.load' is not allowed"));
}

}  // namespace
}  // namespace lasernet::convert
