#include "srpose/core/pickle_check.h"

#include <cstdint>

#include "srpose/core/error.h"
#include "srpose/core/zip.h"

namespace srpose {
namespace {

class PickleWalker {
 public:
  explicit PickleWalker(const std::string& pkl) : pkl_(pkl) {}

  void Walk() {
    while (pos_ < pkl_.size()) {
      if (!Step(static_cast<uint8_t>(pkl_[pos_++]))) return;
    }
    SRPOSE_FAIL("corrupt pickle (no STOP opcode)");
  }

 private:
  void Skip(uint64_t n) {
    SRPOSE_CHECK(n <= pkl_.size() - pos_, "corrupt pickle (an entry of ", n,
                 " bytes runs past the end of data.pkl)");
    pos_ += n;
  }
  uint64_t Length(int bytes) {
    Skip(bytes);
    uint64_t v = 0;
    for (int i = 0; i < bytes; ++i) {
      v |= uint64_t{static_cast<uint8_t>(pkl_[pos_ - bytes + i])} << (8 * i);
    }
    return v;
  }
  void SkipLine() {
    const size_t end = pkl_.find('\n', pos_);
    SRPOSE_CHECK(end != std::string::npos, "corrupt pickle (unterminated text argument)");
    pos_ = end + 1;
  }
  // One opcode (protocols 0 to 5); false at STOP.
  bool Step(uint8_t op) {
    switch (op) {
      case '.':  // STOP
        return false;
      case 0x80:
      case 'K':
      case 'q':
      case 'h':  // PROTO BININT1 BINPUT BINGET
        Skip(1);
        break;
      case 'M':  // BININT2
        Skip(2);
        break;
      case 'J':
      case 'r':
      case 'j':  // BININT LONG_BINPUT LONG_BINGET
        Skip(4);
        break;
      case 'G':
      case 0x95:  // BINFLOAT FRAME
        Skip(8);
        break;
      case 0x8a:
      case 'U':
      case 'C':
      case 0x8c:  // LONG1 SHORT_BINSTRING/BYTES/UNICODE
        Skip(Length(1));
        break;
      case 0x8b:
      case 'X':
      case 'T':
      case 'B':  // LONG4 BINUNICODE BINSTRING BINBYTES
        Skip(Length(4));
        break;
      case 0x8d:
      case 0x8e:
      case 0x96:  // BINUNICODE8 BINBYTES8 BYTEARRAY8
        Skip(Length(8));
        break;
      case 'c':
      case 'i':  // GLOBAL / INST module\nname\n
        SkipLine();
        SkipLine();
        break;
      case 'I':
      case 'L':
      case 'F':
      case 'S':
      case 'V':
      case 'P':
      case 'g':
      case 'p':
        SkipLine();  // text-argument opcodes of protocol 0
        break;
      case '(':
      case '}':
      case ']':
      case ')':
      case 't':
      case 0x85:
      case 0x86:
      case 0x87:
      case 'u':
      case 's':
      case 'e':
      case 'a':
      case 'R':
      case 'b':
      case 'Q':
      case 0x88:
      case 0x89:
      case 'N':
      case 0x81:
      case '0':
      case '1':
      case '2':
      case 0x94:
      case 0x93:
      case 0x8f:
      case 0x90:
      case 0x91:
      case 0x92:
      case 'd':
      case 'l':
      case 'o':
      case 0x97:
      case 0x98:
        break;  // no argument
      default:
        SRPOSE_FAIL("corrupt pickle (unknown opcode ", static_cast<int>(op), ")");
    }
    return true;
  }

  const std::string& pkl_;
  size_t pos_ = 0;
};

}  // namespace

void CheckTorchPickle(const std::string& bytes) {
  int pickles = 0;
  for (const auto& member : ParseZip(bytes, "archive", "a torch zip archive")) {
    const std::string& name = member.name;
    const bool top = name.find('/') == name.rfind('/') && name.find('/') != std::string::npos;
    if (!top || name.substr(name.find('/') + 1) != "data.pkl") continue;
    PickleWalker(member.data).Walk();
    ++pickles;
  }
  SRPOSE_CHECK(pickles == 1, "no <archive>/data.pkl in the zip");
}

}  // namespace srpose
