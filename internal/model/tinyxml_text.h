// The text to give TinyXML (Debian's libtinyxml 2.6.2, which urdfdom and the SRDF parser use).
//
// TinyXML steps over a UTF-8 lead byte's whole sequence (up to 4 bytes) without looking for the
// end of the text, so text that ends inside a sequence makes it read past its terminating NUL
// and go on parsing whatever memory follows (found by tests/fuzz: fuzz_srdf, AddressSanitizer,
// corpus/srdf/overflow-utf8-lead-at-end.srdf). TinyXML stops at the first NUL anyway; the text
// up to there, followed by enough NULs to absorb any such step, parses the same and reads
// nothing past it.
//
// Thread-safety: a pure function.
#pragma once

#include <string>
#include <string_view>

namespace vrc::model {

// `xml` up to its first NUL, then kTinyXmlPadding NULs (inside the string: c_str() is safe to
// read that far).
inline constexpr size_t kTinyXmlPadding = 8;
inline std::string TinyXmlText(std::string_view xml) {
  std::string text(xml.substr(0, xml.find('\0')));
  text.append(kTinyXmlPadding, '\0');
  return text;
}

}  // namespace vrc::model
