#include "lasernet/convert/pickle_reader.h"

#include <cstring>
#include <map>
#include <unordered_map>
#include <unordered_set>

#include "lasernet/model_io/format_error.h"
#include "tensor_decode.h"

namespace lasernet::convert {
namespace {

using model_io::FormatError;
using Kind = PickleValue::Kind;

constexpr const char* kOrderedDict = "collections.OrderedDict";
constexpr const char* kNumpyScalar = "numpy.core.multiarray.scalar";
constexpr const char* kNumpy2Scalar = "numpy._core.multiarray.scalar";
constexpr const char* kNumpyDtype = "numpy.dtype";
constexpr const char* kCodecsEncode = "_codecs.encode";  // how protocol 2 spells the scalar's bytes
constexpr const char* kRebuildTensor = "torch._utils._rebuild_tensor_v2";
constexpr const char* kRebuildParameter = "torch._utils._rebuild_parameter";
// Bounds a hostile program's memory: deeper or longer than any real checkpoint.
constexpr std::size_t kMaxStack = 1 << 20;
constexpr std::size_t kMaxMemo = 1 << 22;

PicklePtr make(Kind kind) {
  auto v = std::make_shared<PickleValue>();
  v->kind = kind;
  return v;
}

class Machine {
 public:
  Machine(const std::uint8_t* bytes, std::size_t size, const std::string& source)
      : bytes_(bytes), size_(size), source_(source) {}

  PicklePtr run() {
    while (true) {
      op_at_ = pos_;
      const std::uint8_t op = take<std::uint8_t>();
      switch (op) {
        case 0x80:
          take<std::uint8_t>();
          break;  // PROTO
        case 0x95:
          take<std::uint64_t>();
          break;   // FRAME: only a read-ahead hint
        case '.':  // STOP
          if (stack_.size() != 1)
            fail("STOP with " + std::to_string(stack_.size()) + " values on the stack, expected 1");
          return stack_.back();
        case '}':
          push(make(Kind::kDict));
          break;
        case ']':
          push(make(Kind::kList));
          break;
        case ')':
          push(make(Kind::kTuple));
          break;
        case '(':
          push(make(Kind::kMark));
          break;
        case 't':
          push(sequence(Kind::kTuple, pop_to_mark()));
          break;
        case 'l':
          push(sequence(Kind::kList, pop_to_mark()));
          break;
        case 0x85:
          push(sequence(Kind::kTuple, pop_n(1)));
          break;
        case 0x86:
          push(sequence(Kind::kTuple, pop_n(2)));
          break;
        case 0x87:
          push(sequence(Kind::kTuple, pop_n(3)));
          break;
        case 'q':
          memo_put(take<std::uint8_t>());
          break;
        case 'r':
          memo_put(take<std::uint32_t>());
          break;
        case 0x94:
          memo_put(memo_.size());
          break;
        case 'h':
          memo_get(take<std::uint8_t>());
          break;
        case 'j':
          memo_get(take<std::uint32_t>());
          break;
        case 'J':
          push_int(take<std::int32_t>());
          break;
        case 'K':
          push_int(take<std::uint8_t>());
          break;
        case 'M':
          push_int(take<std::uint16_t>());
          break;
        case 0x8a:
          push_int(long1());
          break;
        case 'G':
          push_float();
          break;
        case 0x88:
          push_bool(true);
          break;
        case 0x89:
          push_bool(false);
          break;
        case 'N':
          push(make(Kind::kNone));
          break;
        case 'X':
          push_text(Kind::kString, take<std::uint32_t>());
          break;
        case 0x8c:
          push_text(Kind::kString, take<std::uint8_t>());
          break;
        case 0x8d:
          push_text(Kind::kString, take<std::uint64_t>());
          break;
        case 'U':
          push_text(Kind::kString, take<std::uint8_t>());
          break;
        case 'T':
          push_text(Kind::kString, take<std::uint32_t>());
          break;
        case 'C':
          push_text(Kind::kBytes, take<std::uint8_t>());
          break;
        case 'B':
          push_text(Kind::kBytes, take<std::uint32_t>());
          break;
        case 'c': {
          const std::string module = line();
          global(module, line());
          break;
        }
        case 0x93:
          stack_global();
          break;
        case 'R':
          reduce();
          break;
        case 'Q':
          persistent_load();
          break;
        case 'b':
          build();
          break;
        case 's':
          set_item();
          break;
        case 'u':
          set_items();
          break;
        case 'a':
          append();
          break;
        case 'e':
          append_many();
          break;
        case '0':
          pop();
          break;
        case '1':
          pop_to_mark();
          break;
        case '2':
          push(top());
          break;
        default:
          fail_opcode(op);
      }
    }
  }

 private:
  [[noreturn]] void fail(const std::string& what) const {
    throw FormatError(source_ + ": pickle offset " + std::to_string(op_at_) + ": " + what);
  }

  [[noreturn]] void fail_opcode(std::uint8_t op) const {
    static const std::map<std::uint8_t, const char*> names = {
        {'i', "INST"},        {'o', "OBJ"},         {0x81, "NEWOBJ"},    {0x92, "NEWOBJ_EX"}, {0x82, "EXT1"},
        {0x83, "EXT2"},       {0x84, "EXT4"},       {'P', "PERSID"},     {'I', "INT"},        {'L', "LONG"},
        {'F', "FLOAT"},       {'S', "STRING"},      {'V', "UNICODE"},    {'p', "PUT"},        {'g', "GET"},
        {'d', "DICT"},        {0x8b, "LONG4"},      {0x8f, "EMPTY_SET"}, {0x90, "ADDITEMS"},  {0x91, "FROZENSET"},
        {0x96, "BYTEARRAY8"}, {0x97, "NEXT_BUFFER"}};
    char hex[8];
    std::snprintf(hex, sizeof(hex), "0x%02x", op);
    const auto it = names.find(op);
    fail(std::string("opcode ") + hex + (it != names.end() ? std::string(" (") + it->second + ")" : std::string()) +
         " is not allowed in a tensor checkpoint");
  }

  template <typename T>
  T take() {
    if (sizeof(T) > size_ - pos_) fail("the pickle ends inside an opcode's argument (truncated)");
    T v;
    std::memcpy(&v, bytes_ + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }

  std::string line() {
    const void* nl = std::memchr(bytes_ + pos_, '\n', size_ - pos_);
    if (nl == nullptr) fail("GLOBAL name is not terminated (truncated)");
    const std::size_t end = static_cast<const std::uint8_t*>(nl) - bytes_;
    std::string s(reinterpret_cast<const char*>(bytes_ + pos_), end - pos_);
    pos_ = end + 1;
    return s;
  }

  void push(PicklePtr v) {
    if (stack_.size() >= kMaxStack) fail("the stack grows past " + std::to_string(kMaxStack) + " values");
    stack_.push_back(std::move(v));
  }
  PicklePtr pop() {
    if (stack_.empty() || stack_.back()->kind == Kind::kMark) fail("pops an empty stack");
    PicklePtr v = std::move(stack_.back());
    stack_.pop_back();
    return v;
  }
  PicklePtr top() {
    if (stack_.empty()) fail("reads an empty stack");
    return stack_.back();
  }
  std::vector<PicklePtr> pop_n(std::size_t n) {
    std::vector<PicklePtr> items(n);
    for (std::size_t i = n; i-- > 0;) items[i] = pop();
    return items;
  }
  std::vector<PicklePtr> pop_to_mark() {
    std::size_t mark = stack_.size();
    while (mark > 0 && stack_[mark - 1]->kind != Kind::kMark) --mark;
    if (mark == 0) fail("no MARK on the stack");
    std::vector<PicklePtr> items(stack_.begin() + static_cast<std::ptrdiff_t>(mark), stack_.end());
    stack_.resize(mark - 1);
    return items;
  }
  static PicklePtr sequence(Kind kind, std::vector<PicklePtr> items) {
    PicklePtr v = make(kind);
    v->items = std::move(items);
    return v;
  }
  // A container that came to hold itself would never be freed (shared_ptr cycles; found by
  // fuzz_pickle), and no state dict needs one. Each search is bounded, so forged sharing that would
  // make the searches quadratic stops with an error instead of a hang.
  void refuse_cycle(const PicklePtr& container, const std::vector<PicklePtr>& added, const char* op) {
    std::vector<const PickleValue*> pending;
    std::unordered_set<const PickleValue*> seen;
    for (const PicklePtr& v : added) pending.push_back(v.get());
    while (!pending.empty()) {
      const PickleValue* v = pending.back();
      pending.pop_back();
      if (v == container.get())
        fail(std::string(op) + " would make a " + kind_name(container->kind) + " contain itself");
      if (!seen.insert(v).second) continue;
      if (++cycle_search_steps_ > kMaxCycleSearchSteps)
        fail("the pickle's containers share too much to check for cycles");
      for (const PicklePtr& item : v->items) pending.push_back(item.get());
      for (const auto& [key, value] : v->entries) pending.push_back(key.get()), pending.push_back(value.get());
    }
  }

  void stack_global() {
    const PicklePtr name = pop(), module = pop();
    if (module->kind != Kind::kString || name->kind != Kind::kString) fail("STACK_GLOBAL needs two strings");
    global(module->text, name->text);
  }

  void set_item() {
    const PicklePtr value = pop(), key = pop();
    const PicklePtr dict = dict_on_top("SETITEM");
    refuse_cycle(dict, {key, value}, "SETITEM");
    dict->entries.emplace_back(key, value);
  }

  void set_items() {
    const std::vector<PicklePtr> items = pop_to_mark();
    if (items.size() % 2) fail("SETITEMS with an odd number of values");
    PicklePtr dict = dict_on_top("SETITEMS");
    refuse_cycle(dict, items, "SETITEMS");
    for (std::size_t i = 0; i < items.size(); i += 2) dict->entries.emplace_back(items[i], items[i + 1]);
  }

  void append() {
    const PicklePtr value = pop();
    const PicklePtr list = list_on_top("APPEND");
    refuse_cycle(list, {value}, "APPEND");
    list->items.push_back(value);
  }

  void append_many() {
    const std::vector<PicklePtr> items = pop_to_mark();
    PicklePtr list = list_on_top("APPENDS");
    refuse_cycle(list, items, "APPENDS");
    list->items.insert(list->items.end(), items.begin(), items.end());
  }

  PicklePtr dict_on_top(const char* op) {
    PicklePtr d = top();
    if (d->kind != Kind::kDict) fail(std::string(op) + " on a " + kind_name(d->kind) + ", expected a dict");
    return d;
  }
  PicklePtr list_on_top(const char* op) {
    PicklePtr l = top();
    if (l->kind != Kind::kList) fail(std::string(op) + " on a " + kind_name(l->kind) + ", expected a list");
    return l;
  }

  void memo_put(std::size_t index) {
    if (memo_.size() >= kMaxMemo && !memo_.count(index)) fail("the memo grows past its limit");
    memo_[index] = top();
  }
  void memo_get(std::size_t index) {
    const auto it = memo_.find(index);
    if (it == memo_.end()) fail("memo index " + std::to_string(index) + " was never stored");
    push(it->second);
  }

  void push_int(std::int64_t v) {
    PicklePtr p = make(Kind::kInt);
    p->integer = v;
    push(p);
  }
  std::int64_t long1() {
    const std::uint8_t n = take<std::uint8_t>();
    if (n > 8) fail("LONG1 of " + std::to_string(n) + " bytes does not fit 64 bits");
    if (n > size_ - pos_) fail("the pickle ends inside a LONG1 (truncated)");
    std::uint64_t v = 0;
    for (std::uint8_t i = 0; i < n; ++i) v |= std::uint64_t{bytes_[pos_ + i]} << (8 * i);
    if (n > 0 && n < 8 && (bytes_[pos_ + n - 1] & 0x80)) v |= ~std::uint64_t{0} << (8 * n);
    pos_ += n;
    return static_cast<std::int64_t>(v);
  }
  void push_float() {
    std::uint64_t big = take<std::uint64_t>();
    big = __builtin_bswap64(big);  // BINFLOAT is big-endian
    PicklePtr p = make(Kind::kFloat);
    std::memcpy(&p->real, &big, 8);
    push(p);
  }
  void push_bool(bool b) {
    PicklePtr p = make(Kind::kBool);
    p->boolean = b;
    push(p);
  }
  void push_text(Kind kind, std::uint64_t length) {
    if (length > size_ - pos_) fail("a string of " + std::to_string(length) + " bytes runs past the end (truncated)");
    PicklePtr p = make(kind);
    p->text.assign(reinterpret_cast<const char*>(bytes_ + pos_), length);
    pos_ += length;
    push(p);
  }

  void global(const std::string& module, const std::string& name) {
    const std::string full = module + "." + name;
    const bool allowed = full == kOrderedDict || full == kRebuildTensor || full == kRebuildParameter ||
                         full == kNumpyScalar || full == kNumpy2Scalar || full == kNumpyDtype ||
                         full == kCodecsEncode || dtype_of_torch_storage(full) != nullptr;
    if (!allowed)
      fail("global '" + full +
           "' is not allowed: a checkpoint may only name tensor-rebuilding functions "
           "(a pickled model object is refused too: save model.state_dict())");
    PicklePtr g = make(Kind::kGlobal);
    g->text = full;
    push(g);
  }

  static std::vector<std::int64_t> ints(const PicklePtr& tuple, const char* what, const Machine& m) {
    if (tuple->kind != Kind::kTuple) m.fail(std::string(what) + " must be a tuple");
    std::vector<std::int64_t> out;
    for (const PicklePtr& v : tuple->items) {
      if (v->kind != Kind::kInt) m.fail(std::string(what) + " must hold integers");
      out.push_back(v->integer);
    }
    return out;
  }

  void reduce() {
    const PicklePtr args = pop(), callable = pop();
    if (callable->kind != Kind::kGlobal) fail("REDUCE calls a " + std::string(kind_name(callable->kind)));
    if (args->kind != Kind::kTuple) fail("REDUCE arguments are not a tuple");
    const std::vector<PicklePtr>& a = args->items;
    if (callable->text == kOrderedDict) {
      if (!a.empty()) fail("OrderedDict is only rebuilt from no arguments");
      push(make(Kind::kDict));
    } else if (callable->text == kRebuildTensor) {
      if (a.size() < 4 || a[0]->kind != Kind::kStorage || a[1]->kind != Kind::kInt)
        fail("_rebuild_tensor_v2 needs (storage, offset, size, stride, ...)");
      PicklePtr t = make(Kind::kTensor);
      t->tensor.storage_key = a[0]->tensor.storage_key;
      t->tensor.storage_dtype = a[0]->tensor.storage_dtype;
      t->tensor.storage_numel = a[0]->tensor.storage_numel;
      t->tensor.offset = a[1]->integer;
      t->tensor.shape = ints(a[2], "tensor size", *this);
      t->tensor.stride = ints(a[3], "tensor stride", *this);
      if (t->tensor.shape.size() != t->tensor.stride.size()) fail("tensor size and stride differ in length");
      push(t);
    } else if (callable->text == kRebuildParameter) {
      if (a.empty() || a[0]->kind != Kind::kTensor) fail("_rebuild_parameter needs a tensor");
      push(a[0]);
    } else if (callable->text == kNumpyDtype) {
      push(numpy_dtype(a));
    } else if (callable->text == kCodecsEncode) {
      if (a.size() != 2 || a[0]->kind != Kind::kString || a[1]->kind != Kind::kString || a[1]->text != "latin1")
        fail("_codecs.encode is only read as (str, 'latin1'), protocol 2's spelling of bytes");
      push(latin1_bytes(a[0]->text));
    } else if (callable->text == kNumpyScalar || callable->text == kNumpy2Scalar) {
      push(numpy_scalar(a));
    } else {
      fail("'" + callable->text + "' cannot be called");
    }
  }

  void persistent_load() {
    const PicklePtr pid = pop();
    if (pid->kind != Kind::kTuple || pid->items.size() != 5 || pid->items[0]->kind != Kind::kString ||
        pid->items[0]->text != "storage" || pid->items[1]->kind != Kind::kGlobal ||
        pid->items[2]->kind != Kind::kString || pid->items[4]->kind != Kind::kInt)
      fail("persistent id is not ('storage', type, key, location, numel)");
    const DtypeInfo* type = dtype_of_torch_storage(pid->items[1]->text);
    if (type == nullptr) fail("persistent id names '" + pid->items[1]->text + "', not a storage type");
    if (pid->items[4]->integer < 0) fail("storage has a negative element count");
    PicklePtr s = make(Kind::kStorage);
    s->tensor.storage_key = pid->items[2]->text;
    s->tensor.storage_dtype = type->name;
    s->tensor.storage_numel = pid->items[4]->integer;
    push(s);
  }

  void build() {
    // The state: an OrderedDict's attributes (state_dict's _metadata), which inference ignores, or
    // a dtype's (version, byte order, ...).
    const PicklePtr state = pop();
    const PicklePtr target = top();
    if (target->kind == Kind::kNumpyDtype) {
      if (state->kind != Kind::kTuple || state->items.size() < 2 || state->items[1]->kind != Kind::kString)
        fail("BUILD of a numpy dtype needs its (version, byte order, ...) state");
      const std::string& order = state->items[1]->text;
      if (order == ">") fail("numpy dtype '" + target->text + "' is big-endian; only little-endian is read");
      if (order != "<" && order != "|" && order != "=") fail("numpy dtype byte order '" + order + "' is not known");
      return;
    }
    if (target->kind != Kind::kDict && target->kind != Kind::kTensor)
      fail("BUILD on a " + std::string(kind_name(target->kind)) + " is not allowed");
  }

  // numpy.dtype(code, align=False, copy=True) of a numeric code only.
  PicklePtr numpy_dtype(const std::vector<PicklePtr>& a) const {
    static const char* const numeric[] = {"f2", "f4", "f8", "i1", "i2", "i4", "i8", "u1", "u2", "u4", "u8", "b1"};
    if (a.empty() || a[0]->kind != Kind::kString) fail("numpy.dtype needs a type code");
    bool known = false;
    for (const char* code : numeric) known = known || a[0]->text == code;
    if (!known) fail("numpy dtype '" + a[0]->text + "' is not numeric: only numeric numpy scalars are read");
    PicklePtr d = make(Kind::kNumpyDtype);
    d->text = a[0]->text;
    return d;
  }

  // Protocol 2 pickles bytes as the latin-1 encoding of a str whose code points are the bytes.
  PicklePtr latin1_bytes(const std::string& utf8) const {
    PicklePtr b = make(Kind::kBytes);
    for (std::size_t i = 0; i < utf8.size(); ++i) {
      const auto c = static_cast<unsigned char>(utf8[i]);
      if (c < 0x80) {
        b->text += static_cast<char>(c);
      } else if ((c == 0xC2 || c == 0xC3) && i + 1 < utf8.size()) {
        b->text += static_cast<char>(((c & 0x03) << 6) | (static_cast<unsigned char>(utf8[++i]) & 0x3F));
      } else {
        fail("_codecs.encode of a character beyond latin-1");
      }
    }
    return b;
  }

  PicklePtr numpy_scalar(const std::vector<PicklePtr>& a) const {
    if (a.size() != 2 || a[0]->kind != Kind::kNumpyDtype || a[1]->kind != Kind::kBytes)
      fail("numpy scalar needs (dtype, bytes)");
    const std::string& code = a[0]->text;
    const std::string& raw = a[1]->text;
    const std::size_t width = static_cast<std::size_t>(code[1] - '0');
    if (raw.size() != width)
      fail("numpy scalar of dtype '" + code + "' holds " + std::to_string(raw.size()) + " bytes, expected " +
           std::to_string(width));
    std::uint64_t bits = 0;
    std::memcpy(&bits, raw.data(), width);
    PicklePtr v = make(code[0] == 'f' ? Kind::kFloat : Kind::kInt);
    if (code == "f8") {
      std::memcpy(&v->real, &bits, 8);
    } else if (code == "f4") {
      float f;
      std::memcpy(&f, &bits, 4);
      v->real = f;
    } else if (code == "f2") {
      v->real = half_to_float(static_cast<std::uint16_t>(bits));
    } else if (code[0] == 'i' && width < 8) {  // sign-extend
      v->integer = static_cast<std::int64_t>(bits << (64 - 8 * width)) >> (64 - 8 * width);
    } else {
      v->integer = static_cast<std::int64_t>(bits);
    }
    return v;
  }

  const std::uint8_t* bytes_;
  std::size_t size_;
  const std::string& source_;
  std::size_t pos_ = 0, op_at_ = 0;
  std::vector<PicklePtr> stack_;
  std::unordered_map<std::size_t, PicklePtr> memo_;
  // Far above a state dict's few values per insertion, far below a hang.
  static constexpr std::size_t kMaxCycleSearchSteps = 50'000'000;
  std::size_t cycle_search_steps_ = 0;
};

}  // namespace

const char* kind_name(PickleValue::Kind kind) {
  switch (kind) {
    case Kind::kNone:
      return "None";
    case Kind::kBool:
      return "bool";
    case Kind::kInt:
      return "int";
    case Kind::kFloat:
      return "float";
    case Kind::kString:
      return "str";
    case Kind::kBytes:
      return "bytes";
    case Kind::kTuple:
      return "tuple";
    case Kind::kList:
      return "list";
    case Kind::kDict:
      return "dict";
    case Kind::kGlobal:
      return "global";
    case Kind::kStorage:
      return "storage";
    case Kind::kTensor:
      return "tensor";
    case Kind::kMark:
      return "mark";
    case Kind::kNumpyDtype:
      return "numpy dtype";
  }
  return "?";
}

PickleValue::~PickleValue() {
  std::vector<PicklePtr> pending;
  auto adopt_children = [&pending](PickleValue& v) {
    for (PicklePtr& item : v.items) pending.push_back(std::move(item));
    for (auto& [key, value] : v.entries) pending.push_back(std::move(key)), pending.push_back(std::move(value));
    v.items.clear();
    v.entries.clear();
  };
  adopt_children(*this);
  while (!pending.empty()) {
    PicklePtr last = std::move(pending.back());
    pending.pop_back();
    // The last owner takes the children first, so the value dies with nothing left to recurse into.
    if (last && last.use_count() == 1) adopt_children(*last);
  }
}

PicklePtr read_pickle(const std::uint8_t* bytes, std::size_t size, const std::string& source) {
  return Machine(bytes, size, source).run();
}

}  // namespace lasernet::convert
