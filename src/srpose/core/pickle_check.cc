#include "srpose/core/pickle_check.h"

#include <algorithm>
#include <cctype>
#include <cstdint>
#include <map>
#include <set>
#include <string_view>
#include <vector>

#include "srpose/core/zip.h"

namespace srpose {
namespace {

// What a value on the abstract stack is; LibTorch's own stack holds the same shapes.
enum class Kind : uint8_t {
  kNone,
  kBool,
  kInt,
  kFloat,
  kString,
  kTuple,
  kList,
  kDict,
  kGlobal,       // an allowed callable (num: Callable)
  kStorageType,  // torch.<Type>Storage (num: bytes per element)
  kStorage,      // a persistent-id storage (num: elements)
  kTensor,
};

enum class Callable : int64_t { kRebuildTensor, kOrderedDict, kRestoreTypeTag };

struct Value {
  Kind kind = Kind::kNone;
  int64_t num = 0;        // kInt: the value; containers: the node; see Kind for the others
  std::string_view text;  // kString: the characters; kGlobal, kStorageType: the name
};

struct Node {
  size_t depth = 1;          // 1 + the depth of the deepest item
  bool nested = false;       // inside another container (then never filled again)
  std::vector<Value> items;  // tuples only: lists and dicts need only their depth
};

struct Allowed {
  const char* name;
  Kind kind;
  int64_t num;
};

constexpr Allowed kAllowed[] = {
    {"torch._utils._rebuild_tensor_v2", Kind::kGlobal, int64_t(Callable::kRebuildTensor)},
    {"collections.OrderedDict", Kind::kGlobal, int64_t(Callable::kOrderedDict)},
    {"torch.jit._pickle.restore_type_tag", Kind::kGlobal, int64_t(Callable::kRestoreTypeTag)},
    {"torch.FloatStorage", Kind::kStorageType, 4},
    {"torch.DoubleStorage", Kind::kStorageType, 8},
    {"torch.HalfStorage", Kind::kStorageType, 2},
    {"torch.BFloat16Storage", Kind::kStorageType, 2},
    {"torch.LongStorage", Kind::kStorageType, 8},
    {"torch.IntStorage", Kind::kStorageType, 4},
    {"torch.ShortStorage", Kind::kStorageType, 2},
    {"torch.CharStorage", Kind::kStorageType, 1},
    {"torch.ByteStorage", Kind::kStorageType, 1},
    {"torch.BoolStorage", Kind::kStorageType, 1},
    {"torch.ComplexFloatStorage", Kind::kStorageType, 8},
    {"torch.ComplexDoubleStorage", Kind::kStorageType, 16},
};

// A name from the file, safe to print on one line.
std::string Printable(std::string_view s) {
  std::string out;
  for (const char c : s.substr(0, 100)) out += c >= 0x20 && c < 0x7f ? c : '?';
  return s.size() > 100 ? out + "..." : out;
}

std::string Describe(const Value& v) {
  static const char* const kNames[] = {"None",  "a bool",  "an int",    "a float",
                                       "a str", "a tuple", "a list",    "a dict",
                                       "",      "",        "a storage", "a tensor"};
  if (v.kind == Kind::kGlobal || v.kind == Kind::kStorageType) return std::string(v.text);
  return kNames[static_cast<int>(v.kind)];
}

bool IsContainer(const Value& v) {
  return v.kind == Kind::kTuple || v.kind == Kind::kList || v.kind == Kind::kDict;
}

// A torch::pickle_save type tag such as "Dict[str, Tensor]": short and shallow, so that
// LibTorch's recursive type parser stays shallow too.
bool PlainTypeTag(std::string_view tag) {
  int depth = 0;
  for (const char c : tag) {
    depth += c == '[' ? 1 : c == ']' ? -1 : 0;
    const bool ok = std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '.' ||
                    c == ',' || c == ' ' || c == '[' || c == ']';
    if (!ok || depth < 0 || depth > 8) return false;
  }
  return !tag.empty() && tag.size() <= 200 && depth == 0;
}

// A tensor of `size` and `stride` from `offset` stays inside a storage of `elements`, and
// has no more elements than it (no stride-0 tensor larger than the file).
void CheckFits(int64_t elements, int64_t offset, const std::vector<int64_t>& size,
               const std::vector<int64_t>& stride) {
  const bool empty = std::find(size.begin(), size.end(), 0) != size.end();
  SRPOSE_CHECK(offset >= 0 && (offset < elements || empty), "corrupt pickle (tensor offset ",
               offset, " outside its storage of ", elements, " elements)");
  if (empty) return;
  int64_t numel = 1, last = offset;  // last: the index of the tensor's last element
  for (size_t i = 0; i < size.size(); ++i) {
    SRPOSE_CHECK(size[i] <= elements / numel, "corrupt pickle (tensor larger than its storage of ",
                 elements, " elements)");
    numel *= size[i];
    if (size[i] == 1) continue;
    SRPOSE_CHECK(stride[i] <= (elements - 1 - last) / (size[i] - 1),
                 "corrupt pickle (tensor runs past its storage of ", elements, " elements)");
    last += (size[i] - 1) * stride[i];
  }
}

// Interprets data.pkl on an abstract stack with LibTorch's semantics (protocol 2), refusing
// what LibTorch would misread and what would run or allocate more than the file holds.
class PickleWalker {
 public:
  PickleWalker(const std::string& pkl, const std::map<std::string, size_t>& records)
      : pkl_(pkl), records_(records) {}

  void Walk() {
    SRPOSE_CHECK(pkl_.size() >= 2 && uint8_t(pkl_[0]) == 0x80 && pkl_[1] == 2,
                 "corrupt pickle (not protocol 2, the one torch.save writes)");
    pos_ = 2;
    while (pos_ < pkl_.size()) {
      at_ = pos_;
      if (!Step(static_cast<uint8_t>(pkl_[pos_++]))) {
        SRPOSE_CHECK(marks_.empty() && stack_.size() == 1, "corrupt pickle (STOP with ",
                     stack_.size(), " values and ", marks_.size(), " marks on the stack)");
        return;
      }
    }
    SRPOSE_FAIL("corrupt pickle (no STOP opcode)");
  }

 private:
  [[noreturn]] void Corrupt(const std::string& what) const {
    SRPOSE_FAIL("corrupt pickle (", what, " at byte ", at_, " of data.pkl)");
  }

  // Reading the opcode arguments.
  std::string_view Bytes(uint64_t n) {
    SRPOSE_CHECK(n <= pkl_.size() - pos_, "corrupt pickle (an entry of ", n,
                 " bytes runs past the end of data.pkl)");
    pos_ += n;
    return std::string_view(pkl_).substr(pos_ - n, n);
  }
  uint64_t Unsigned(int bytes) {
    const std::string_view b = Bytes(bytes);
    uint64_t v = 0;
    for (int i = 0; i < bytes; ++i) v |= uint64_t{static_cast<uint8_t>(b[i])} << (8 * i);
    return v;
  }
  int64_t Long1() {
    const uint64_t n = Unsigned(1);
    if (n > 8) Corrupt("an integer wider than 64 bits");
    if (n == 0) return 0;
    const uint64_t v = Unsigned(static_cast<int>(n));
    const int shift = 64 - 8 * static_cast<int>(n);  // sign-extend from n bytes
    return static_cast<int64_t>(v << shift) >> shift;
  }
  std::string_view Line() {
    const size_t end = pkl_.find('\n', pos_);
    SRPOSE_CHECK(end != std::string::npos, "corrupt pickle (unterminated text argument)");
    const std::string_view line = std::string_view(pkl_).substr(pos_, end - pos_);
    pos_ = end + 1;
    return line;
  }

  // The stack: values above the innermost MARK belong to the current frame.
  size_t Base() const { return marks_.empty() ? 0 : marks_.back(); }
  void Push(Value v) {
    if (stack_.size() >= kMaxPickleValues) Corrupt("more values on the stack than srpose reads");
    stack_.push_back(v);
  }
  std::vector<Value> PopN(size_t n) {
    if (stack_.size() < Base() + n) Corrupt("stack underflow");
    std::vector<Value> out(stack_.end() - n, stack_.end());
    stack_.resize(stack_.size() - n);
    return out;
  }
  Value Pop() { return PopN(1)[0]; }
  const Value& Top() {
    if (stack_.size() <= Base()) Corrupt("stack underflow");
    return stack_.back();
  }
  void Mark() {
    if (marks_.size() >= kMaxPickleDepth) Corrupt("MARKs nested deeper than srpose reads");
    marks_.push_back(stack_.size());
  }
  std::vector<Value> PopMark() {
    if (marks_.empty()) Corrupt("no MARK for this opcode");
    std::vector<Value> out(stack_.begin() + marks_.back(), stack_.end());
    stack_.resize(marks_.back());
    marks_.pop_back();
    return out;
  }
  std::vector<Value> Pairs(std::vector<Value> items) {
    if (items.size() % 2) Corrupt("a dict of an odd number of keys and values");
    return items;
  }

  // Containers: depth tracked exactly because a nested container is never filled again.
  size_t Nest(const Value& v) {
    if (!IsContainer(v)) return 0;
    nodes_[v.num].nested = true;
    return nodes_[v.num].depth;
  }
  void CheckDepth(size_t depth) const {
    if (depth > kMaxPickleDepth) Corrupt("containers nested deeper than srpose reads");
  }
  Value NewContainer(Kind kind, std::vector<Value> items) {
    if (nodes_.size() >= kMaxPickleValues) Corrupt("more containers than srpose reads");
    Node node;
    for (const Value& item : items) node.depth = std::max(node.depth, Nest(item) + 1);
    CheckDepth(node.depth);
    if (kind == Kind::kTuple) node.items = std::move(items);
    nodes_.push_back(std::move(node));
    return {kind, static_cast<int64_t>(nodes_.size() - 1), {}};
  }
  void Fill(Kind kind, const std::vector<Value>& items) {
    const Value target = Top();
    if (target.kind != kind) Corrupt("items added to " + Describe(target));
    if (nodes_[target.num].nested) Corrupt("a container filled after it was nested");
    size_t depth = nodes_[target.num].depth;
    for (const Value& item : items) {
      if (IsContainer(item) && item.num == target.num) Corrupt("a container inside itself");
      depth = std::max(depth, Nest(item) + 1);
    }
    CheckDepth(depth);
    nodes_[target.num].depth = depth;
  }

  // The memo: LibTorch appends whatever index a PUT names, so it must be the next one.
  void Put(uint64_t index) {
    if (index != memo_.size()) {
      Corrupt("memo index " + std::to_string(index) + " out of order (next is " +
              std::to_string(memo_.size()) + ")");
    }
    if (memo_.size() >= kMaxPickleValues) Corrupt("more memo entries than srpose reads");
    memo_.push_back(Top());
  }
  void Get(uint64_t index) {
    if (index >= memo_.size()) Corrupt("memo index " + std::to_string(index) + " never stored");
    Push(memo_[index]);
  }

  // Globals and calls.
  [[noreturn]] static void Refuse(const std::string& what, const std::string& name = "") {
    throw PickleRefused(what, name);
  }
  static const Allowed& Lookup(const std::string& name) {
    for (const Allowed& a : kAllowed) {
      if (name == a.name) return a;
    }
    Refuse("global " + Printable(name), name);
  }
  void Global(std::string_view module, std::string_view name) {
    const Allowed& a = Lookup(std::string(module) + "." + std::string(name));
    Push({a.kind, a.num, a.name});
  }
  std::string NameOnStack() {
    const std::vector<Value> parts = PopN(2);
    if (parts[0].kind != Kind::kString || parts[1].kind != Kind::kString) {
      Corrupt("STACK_GLOBAL of " + Describe(parts[0]) + " and " + Describe(parts[1]));
    }
    return std::string(parts[0].text) + "." + std::string(parts[1].text);
  }
  const std::vector<Value>& TupleItems(const Value& v, const std::string& what) {
    if (v.kind != Kind::kTuple) Corrupt("the arguments of " + what + " are not a tuple");
    return nodes_[v.num].items;
  }
  std::vector<int64_t> Ints(const Value& v) {
    std::vector<int64_t> out;
    for (const Value& item : TupleItems(v, "a tensor size")) {
      if (item.kind != Kind::kInt || item.num < 0) Corrupt("a tensor size or stride not >= 0");
      out.push_back(item.num);
    }
    return out;
  }
  Value RebuildTensor(const std::vector<Value>& a) {
    if (a.size() != 6 || a[0].kind != Kind::kStorage || a[1].kind != Kind::kInt ||
        a[4].kind != Kind::kBool || a[5].kind != Kind::kNone) {
      Corrupt("_rebuild_tensor_v2 without (storage, offset, size, stride, bool, hooks)");
    }
    const std::vector<int64_t> size = Ints(a[2]), stride = Ints(a[3]);
    if (size.size() != stride.size()) Corrupt("a tensor with more sizes than strides");
    CheckFits(a[0].num, a[1].num, size, stride);
    return {Kind::kTensor, 0, {}};
  }
  Value RestoreTypeTag(const std::vector<Value>& a) {
    if (a.size() != 2 || (a[0].kind != Kind::kDict && a[0].kind != Kind::kList) ||
        a[1].kind != Kind::kString || !PlainTypeTag(a[1].text)) {
      Corrupt("restore_type_tag without (dict or list, a plain type)");
    }
    return a[0];
  }
  void Reduce() {
    const Value args = Pop();
    const Value callable = Pop();
    // LibTorch calls the global an integer names: only real globals may be called.
    if (callable.kind != Kind::kGlobal) Refuse("REDUCE of " + Describe(callable));
    const std::vector<Value> a = TupleItems(args, std::string(callable.text));
    switch (static_cast<Callable>(callable.num)) {
      case Callable::kRebuildTensor:
        return Push(RebuildTensor(a));
      case Callable::kOrderedDict:  // a tensor's backward hooks; LibTorch reads None
        if (!a.empty()) Corrupt("an OrderedDict with arguments");
        return Push({Kind::kNone, 0, {}});
      case Callable::kRestoreTypeTag:
        return Push(RestoreTypeTag(a));
    }
  }
  void PersistentId() {
    const std::vector<Value> a = TupleItems(Pop(), "a persistent id");
    if (a.size() != 5 || a[0].kind != Kind::kString || a[0].text != "storage" ||
        a[1].kind != Kind::kStorageType || a[2].kind != Kind::kString ||
        a[3].kind != Kind::kString || a[4].kind != Kind::kInt || a[4].num < 0) {
      Corrupt("a persistent id that is not ('storage', type, key, location, numel)");
    }
    const std::string record = "data/" + std::string(a[2].text);
    const auto it = records_.find(record);
    SRPOSE_CHECK(it != records_.end(), "no record ", Printable(record), " for a storage");
    const uint64_t elements = static_cast<uint64_t>(a[4].num), width = a[1].num;
    SRPOSE_CHECK(elements <= it->second / width && elements * width == it->second, "record ",
                 Printable(record), " holds ", it->second, " bytes, its storage claims ", elements,
                 " x ", width);
    Push({Kind::kStorage, a[4].num, {}});
  }

  // One opcode; false at STOP. Only what LibTorch reads is interpreted; the other ways to
  // reach code are refused by name, any other opcode as corrupt.
  bool Step(uint8_t op) {
    switch (op) {
      case '.':  // STOP
        return false;
      case 'N':
        Push({});
        break;
      case 0x88:  // NEWTRUE
      case 0x89:  // NEWFALSE
        Push({Kind::kBool, op == 0x88, {}});
        break;
      case 'K':  // BININT1
        Push({Kind::kInt, static_cast<int64_t>(Unsigned(1)), {}});
        break;
      case 'M':  // BININT2
        Push({Kind::kInt, static_cast<int64_t>(Unsigned(2)), {}});
        break;
      case 'J':  // BININT
        Push({Kind::kInt, static_cast<int32_t>(Unsigned(4)), {}});
        break;
      case 0x8a:  // LONG1
        Push({Kind::kInt, Long1(), {}});
        break;
      case 'G':  // BINFLOAT
        Bytes(8);
        Push({Kind::kFloat, 0, {}});
        break;
      case 'X':  // BINUNICODE
        Push({Kind::kString, 0, Bytes(Unsigned(4))});
        break;
      case ')':  // EMPTY_TUPLE
        Push(NewContainer(Kind::kTuple, {}));
        break;
      case ']':  // EMPTY_LIST
        Push(NewContainer(Kind::kList, {}));
        break;
      case '}':  // EMPTY_DICT
        Push(NewContainer(Kind::kDict, {}));
        break;
      case '(':  // MARK
        Mark();
        break;
      case 't':  // TUPLE
        Push(NewContainer(Kind::kTuple, PopMark()));
        break;
      case 0x85:  // TUPLE1
      case 0x86:  // TUPLE2
      case 0x87:  // TUPLE3
        Push(NewContainer(Kind::kTuple, PopN(op - 0x84)));
        break;
      case 'l':  // LIST
        Push(NewContainer(Kind::kList, PopMark()));
        break;
      case 'd':  // DICT
        Push(NewContainer(Kind::kDict, Pairs(PopMark())));
        break;
      case 'a':  // APPEND
        Fill(Kind::kList, PopN(1));
        break;
      case 'e':  // APPENDS
        Fill(Kind::kList, PopMark());
        break;
      case 's':  // SETITEM
        Fill(Kind::kDict, PopN(2));
        break;
      case 'u':  // SETITEMS
        Fill(Kind::kDict, Pairs(PopMark()));
        break;
      case 'q':  // BINPUT
        Put(Unsigned(1));
        break;
      case 'r':  // LONG_BINPUT
        Put(Unsigned(4));
        break;
      case 'h':  // BINGET
        Get(Unsigned(1));
        break;
      case 'j':  // LONG_BINGET
        Get(Unsigned(4));
        break;
      case 'c': {  // GLOBAL module\nname\n
        const std::string_view module = Line();
        Global(module, Line());
      } break;
      case 'R':  // REDUCE
        Reduce();
        break;
      case 'Q':  // BINPERSID
        PersistentId();
        break;
      default:
        Unread(op);
    }
    return true;
  }
  [[noreturn]] void Unread(uint8_t op) {
    switch (op) {
      case 0x93:  // STACK_GLOBAL
        Refuse("global " + Printable(Lookup(NameOnStack()).name) + " by STACK_GLOBAL");
      case 'i': {  // INST module\nname\n
        const std::string_view module = Line();
        Refuse("INST of " +
               std::string(Lookup(std::string(module) + "." + std::string(Line())).name));
      }
      case 'o': {  // OBJ
        const std::vector<Value> items = PopMark();
        Refuse("OBJ of " + (items.empty() ? std::string("nothing") : Describe(items[0])));
      }
      case 0x81:  // NEWOBJ
        Refuse("NEWOBJ of " + Describe(PopN(2)[0]));
      case 0x92:  // NEWOBJ_EX
        Refuse("NEWOBJ_EX of " + Describe(PopN(3)[0]));
      case 'b':  // BUILD
        Refuse("BUILD of " + Describe(PopN(2)[0]));
      case 0x82:  // EXT1
      case 0x83:  // EXT2
      case 0x84:  // EXT4
        Refuse("extension code (a copyreg global)");
      default:
        Corrupt("opcode " + std::to_string(op) + ", which torch checkpoints do not use,");
    }
  }

  const std::string& pkl_;
  const std::map<std::string, size_t>& records_;
  size_t pos_ = 0, at_ = 0;
  std::vector<Value> stack_, memo_;
  std::vector<size_t> marks_;
  std::vector<Node> nodes_;
};

bool IsTopLevel(const std::string& name, const std::string& file) {
  const size_t slash = name.find('/');
  return slash != std::string::npos && name.find('/', slash + 1) == std::string::npos &&
         name.substr(slash + 1) == file;
}

}  // namespace

bool IsLightningGlobal(const std::string& name) {
  for (const char* prefix : {"lightning.", "lightning_fabric.", "pytorch_lightning."}) {
    if (name.rfind(prefix, 0) == 0) return true;
  }
  return false;
}

void CheckTorchPickle(const std::string& bytes) {
  const auto members = ParseZip(bytes, "archive", "a torch zip archive");
  // Read exactly what LibTorch reads: one data.pkl, each name once, records stored.
  std::set<std::string> names;
  const ZipMember* pickle = nullptr;
  for (const auto& member : members) {
    SRPOSE_CHECK(names.insert(member.name).second, "archive: ", Printable(member.name),
                 " appears twice");
    SRPOSE_CHECK(member.method == 0, "archive: ", Printable(member.name),
                 " is compressed (torch archives store their records)");
    if (!IsTopLevel(member.name, "data.pkl")) continue;
    SRPOSE_CHECK(!pickle, "more than one <archive>/data.pkl in the zip");
    pickle = &member;
  }
  SRPOSE_CHECK(pickle, "no <archive>/data.pkl in the zip");
  const std::string prefix = pickle->name.substr(0, pickle->name.find('/') + 1);
  std::map<std::string, size_t> records;
  for (const auto& member : members) {
    if (member.name.rfind(prefix, 0) == 0) {
      records[member.name.substr(prefix.size())] = member.data.size();
    }
  }
  PickleWalker(pickle->data, records).Walk();
}

}  // namespace srpose
