#include "formats/npy.h"

#include <bit>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#include "common/error.h"
#include "formats/atomic_file.h"

namespace grain {
namespace {

constexpr char kMagic[] = "\x93NUMPY";
constexpr size_t kMagicSize = 6;

[[noreturn]] void Fail(const std::string& path, const std::string& problem) { throw UserError(path + ": " + problem); }

// The header dictionary, parsed as the Python literal numpy writes and nothing looser:
// {'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), } padded with blanks and a
// newline; each key once, no other key, a shape of non-negative integers (a 1-tuple with its
// comma).
struct NpyHeader {
  std::string descr;
  bool fortran_order = false;
  std::vector<size_t> shape;
};

class HeaderParser {
 public:
  HeaderParser(const std::string& text, const std::string& path) : text_(text), path_(path) {}

  NpyHeader Parse() {
    NpyHeader header;
    bool seen_descr = false, seen_order = false, seen_shape = false;
    Expect('{');
    while (Skip(), Peek() != '}') {
      const std::string key = String("a key");
      Skip();
      Expect(':');
      Skip();
      if (key == "descr") {
        if (Peek() == '[') Fail(path_, "unsupported dtype (a structured array); grain reads float32 or float64");
        header.descr = String("the 'descr' value");
        Once(&seen_descr, key);
      } else if (key == "fortran_order") {
        header.fortran_order = Boolean();
        Once(&seen_order, key);
      } else if (key == "shape") {
        header.shape = Shape();
        Once(&seen_shape, key);
      } else {
        Fail(path_, "npy header has an unknown key '" + key + "' (numpy writes descr, fortran_order, shape)");
      }
      Skip();
      if (Peek() != ',') break;
      ++at_;
    }
    Skip();
    Expect('}');
    Skip();
    if (at_ != text_.size()) Problem("text after the dictionary");
    for (const auto& [seen, key] :
         {std::pair{seen_descr, "descr"}, std::pair{seen_order, "fortran_order"}, std::pair{seen_shape, "shape"}}) {
      if (!seen) Fail(path_, std::string("npy header has no '") + key + "' entry");
    }
    return header;
  }

 private:
  char Peek() const { return at_ < text_.size() ? text_[at_] : '\0'; }
  void Skip() {
    while (at_ < text_.size() && (text_[at_] == ' ' || text_[at_] == '\n' || text_[at_] == '\t')) ++at_;
  }
  [[noreturn]] void Problem(const std::string& what) const {
    Fail(path_, "npy header is not the Python literal numpy writes: " + what + " at byte " + std::to_string(at_) +
                    " of its dictionary");
  }
  void Expect(char c) {
    if (Peek() != c) Problem(std::string("expected '") + c + "'");
    ++at_;
  }
  void Once(bool* seen, const std::string& key) const {
    if (*seen) Fail(path_, "npy header has the key '" + key + "' twice");
    *seen = true;
  }
  std::string String(const std::string& what) {
    const char quote = Peek();
    if (quote != '\'' && quote != '"') Problem("expected a quoted string as " + what);
    const size_t end = text_.find(quote, at_ + 1);
    if (end == std::string::npos) Problem("unterminated string");
    std::string value = text_.substr(at_ + 1, end - at_ - 1);
    at_ = end + 1;
    return value;
  }
  bool Boolean() {
    for (const auto& [word, value] : {std::pair{"True", true}, std::pair{"False", false}}) {
      if (text_.compare(at_, std::strlen(word), word) == 0) {
        at_ += std::strlen(word);
        return value;
      }
    }
    Problem("'fortran_order' must be True or False");
  }
  std::vector<size_t> Shape() {
    Expect('(');
    std::vector<size_t> shape;
    bool trailing_comma = false;
    while (Skip(), Peek() != ')') {
      if (!std::isdigit(static_cast<unsigned char>(Peek()))) Problem("a 'shape' dimension is not an integer >= 0");
      size_t value = 0;
      while (std::isdigit(static_cast<unsigned char>(Peek()))) {
        const auto digit = static_cast<size_t>(Peek() - '0');
        if (value > (std::numeric_limits<size_t>::max() - digit) / 10) Problem("a 'shape' dimension overflows");
        value = value * 10 + digit;
        ++at_;
      }
      shape.push_back(value);
      Skip();
      trailing_comma = Peek() == ',';
      if (!trailing_comma) break;
      ++at_;
    }
    Expect(')');
    // (3) is the integer 3 in Python, not a tuple.
    if (shape.size() == 1 && !trailing_comma) Problem("a 1-dimensional 'shape' needs its comma, as in (3,)");
    return shape;
  }

  const std::string& text_;
  const std::string& path_;
  size_t at_ = 0;
};

std::string ShapeText(const std::vector<size_t>& shape) {
  std::string text = "[";
  for (size_t i = 0; i < shape.size(); ++i) {
    if (i > 0) text += ',';
    text += std::to_string(shape[i]);
  }
  return text + "]";
}

}  // namespace

NpyArray ReadNpy(const std::string& path) {
  RequireReadableFile(path, "an .npy file");
  std::ifstream in(path, std::ios::binary);
  if (!in) Fail(path, "cannot open for reading");
  in.seekg(0, std::ios::end);
  const auto file_size = static_cast<size_t>(in.tellg());
  in.seekg(0);

  char preamble[kMagicSize + 2] = {};
  in.read(preamble, sizeof(preamble));
  if (!in || std::memcmp(preamble, kMagic, kMagicSize) != 0) {
    Fail(path, "not an .npy file (it does not start with the \\x93NUMPY magic)");
  }
  const int major = static_cast<unsigned char>(preamble[kMagicSize]);
  size_t header_size = 0;
  if (major == 1) {
    unsigned char bytes[2] = {};
    in.read(reinterpret_cast<char*>(bytes), 2);
    header_size = bytes[0] | (bytes[1] << 8);
  } else if (major == 2 || major == 3) {
    unsigned char bytes[4] = {};
    in.read(reinterpret_cast<char*>(bytes), 4);
    header_size = bytes[0] | (bytes[1] << 8) | (bytes[2] << 16) | (size_t{bytes[3]} << 24);
  } else {
    Fail(path, "unsupported .npy format version " + std::to_string(major) + " (grain reads versions 1, 2 and 3)");
  }
  if (header_size > file_size) Fail(path, "truncated .npy header");
  std::string header(header_size, '\0');
  in.read(header.data(), static_cast<std::streamsize>(header_size));
  if (!in) Fail(path, "truncated .npy header");

  const NpyHeader parsed = HeaderParser(header, path).Parse();
  NpyArray array;
  array.dtype = parsed.descr;
  const std::string& descr = array.dtype;
  size_t item_size = 0;
  if (descr == "<f8" || descr == "<f4") {
    item_size = descr == "<f8" ? 8 : 4;
  } else if (descr == ">f8" || descr == ">f4") {
    Fail(path, "unsupported byte order: dtype '" + descr +
                   "' is big-endian; grain reads little-endian '<f4' or '<f8' "
                   "(convert with a.astype('<f8'))");
  } else {
    Fail(path, "unsupported dtype '" + descr + "'; grain reads float32 ('<f4') or float64 ('<f8')");
  }
  if (parsed.fortran_order) {
    Fail(path, "Fortran-order array; grain reads C order (save np.ascontiguousarray(a))");
  }
  array.shape = parsed.shape;

  size_t count = 1;
  bool overflow = false;
  for (size_t extent : array.shape) {
    if (extent != 0 && count > std::numeric_limits<size_t>::max() / item_size / extent) overflow = true;
    count *= extent;
  }
  const size_t data_offset = static_cast<size_t>(in.tellg());
  const size_t needed = count * item_size;
  if (overflow || needed > file_size - data_offset) {
    Fail(path, "truncated data: shape " + ShapeText(array.shape) + " of '" + descr + "' needs " +
                   std::to_string(needed) + " bytes, the file has " + std::to_string(file_size - data_offset));
  }
  // Bytes after the array are not an array numpy wrote: another file appended, or a shape
  // that says less than the data holds.
  if (needed < file_size - data_offset) {
    Fail(path, "trailing data: shape " + ShapeText(array.shape) + " of '" + descr + "' is " + std::to_string(needed) +
                   " bytes, the file holds " + std::to_string(file_size - data_offset) + " after its header");
  }
  array.data.resize(count);
  if (item_size == 8) {
    in.read(reinterpret_cast<char*>(array.data.data()), static_cast<std::streamsize>(needed));
  } else {
    std::vector<float> values(count);
    in.read(reinterpret_cast<char*>(values.data()), static_cast<std::streamsize>(needed));
    for (size_t i = 0; i < count; ++i) array.data[i] = values[i];
  }
  if (!in) Fail(path, "read error in the data block");
  static_assert(std::endian::native == std::endian::little, "grain assumes a little-endian host");
  return array;
}

Positionsd ReadPositions(const std::string& path) {
  NpyArray array = ReadNpy(path);
  if (array.shape.size() != 2 || array.shape[1] != 3) {
    Fail(path, "expected a point cloud of shape [N,3], got an array of shape " + ShapeText(array.shape));
  }
  const size_t n = array.shape[0];
  if (n == 0) Fail(path, "empty point cloud (shape [0,3]); it needs at least one point");
  Positionsd positions = Eigen::Map<const Positionsd>(array.data.data(), static_cast<Eigen::Index>(n), 3);
  for (Eigen::Index i = 0; i < positions.rows(); ++i) {
    if (!positions.row(i).allFinite()) {
      std::ostringstream row;
      row << positions.row(i);
      Fail(path, "point " + std::to_string(i) + " has a NaN or infinite coordinate (" + row.str() + ")");
    }
  }
  return positions;
}

Eigen::VectorXd ReadWeights(const std::string& path, size_t count) {
  NpyArray array = ReadNpy(path);
  if (array.shape.size() != 1 || array.shape[0] != count) {
    Fail(path, "expected weights of shape [" + std::to_string(count) + "] (one per point), got an array of shape " +
                   ShapeText(array.shape));
  }
  Eigen::VectorXd weights = Eigen::Map<const Eigen::VectorXd>(array.data.data(), static_cast<Eigen::Index>(count));
  for (Eigen::Index i = 0; i < weights.size(); ++i) {
    if (!std::isfinite(weights(i)) || weights(i) < 0) {
      Fail(path, "weight " + std::to_string(i) + " is " + std::to_string(weights(i)) +
                     "; weights must be finite and non-negative");
    }
  }
  if (!(weights.sum() > 0)) Fail(path, "all weights are zero");
  return weights;
}

void WriteNpy(const std::string& path, const double* data, const std::vector<size_t>& shape) {
  std::string dict = "{'descr': '<f8', 'fortran_order': False, 'shape': (";
  size_t count = 1;
  for (size_t extent : shape) {
    dict += std::to_string(extent) + ",";
    count *= extent;
  }
  if (shape.size() > 1) dict.pop_back();
  dict += "), }";
  // Pad so that the data starts on a 64-byte boundary, header ending in '\n'.
  const size_t unpadded = kMagicSize + 2 + 2 + dict.size() + 1;
  dict.append((64 - unpadded % 64) % 64, ' ');
  dict += '\n';
  if (dict.size() > 65535) throw UserError(path + ": array has too many dimensions for .npy 1.0");

  WriteFileAtomically(path, [&](std::ostream& out) {
    out.write(kMagic, kMagicSize);
    const char version[2] = {1, 0};
    out.write(version, 2);
    const unsigned char length[2] = {static_cast<unsigned char>(dict.size() & 0xff),
                                     static_cast<unsigned char>(dict.size() >> 8)};
    out.write(reinterpret_cast<const char*>(length), 2);
    out.write(dict.data(), static_cast<std::streamsize>(dict.size()));
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(count * 8));
  });
}

void WritePositions(const std::string& path, const Positionsd& positions) {
  WriteNpy(path, positions.data(), {static_cast<size_t>(positions.rows()), 3});
}

}  // namespace grain
