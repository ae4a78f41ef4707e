#include "protocol.h"

#include <string.h>

namespace vp {

uint16_t crc16_ccitt_false(const uint8_t* data, size_t n, uint16_t crc) {
  for (size_t i = 0; i < n; ++i) {
    crc ^= static_cast<uint16_t>(data[i]) << 8;
    for (int bit = 0; bit < 8; ++bit) {
      crc = (crc & 0x8000u) ? static_cast<uint16_t>((crc << 1) ^ 0x1021u)
                            : static_cast<uint16_t>(crc << 1);
    }
  }
  return crc;
}

void Parser::push(uint8_t b) {
  if (n_ == kMaxFrame) drop(1);  // cannot happen with valid scanning, but stay bounded
  buf_[n_++] = b;
}

void Parser::drop(size_t k) {
  if (k >= n_) {
    n_ = 0;
    return;
  }
  memmove(buf_, buf_ + k, n_ - k);
  n_ -= k;
}

bool Parser::next(Packet& out) {
  while (n_ > 0) {
    if (buf_[0] != kStart) {
      ++garbage_;
      drop(1);
      continue;
    }
    if (n_ < kHeader) return false;
    const uint8_t len = buf_[3];
    if (buf_[1] != kVersion || len > kMaxPayload) {
      ++bad_headers_;
      drop(1);
      continue;
    }
    const size_t total = kOverhead + len;
    if (n_ < total) return false;
    const uint16_t want = crc16_ccitt_false(buf_ + 1, kHeader - 1 + len);
    if (get_u16(buf_ + kHeader + len) != want) {
      ++crc_errors_;
      drop(1);
      continue;
    }
    out.type = buf_[2];
    out.len = len;
    memcpy(out.payload, buf_ + kHeader, len);
    drop(total);
    return true;
  }
  return false;
}

size_t encode_frame(uint8_t type, const uint8_t* payload, uint8_t len, uint8_t* out, size_t cap) {
  const size_t total = kOverhead + len;
  if (len > kMaxPayload || total > cap) return 0;
  out[0] = kStart;
  out[1] = kVersion;
  out[2] = type;
  out[3] = len;
  if (len > 0) memcpy(out + kHeader, payload, len);
  put_u16(out + kHeader + len, crc16_ccitt_false(out + 1, kHeader - 1 + len));
  return total;
}

void put_u16(uint8_t* p, uint16_t v) {
  p[0] = static_cast<uint8_t>(v & 0xFF);
  p[1] = static_cast<uint8_t>(v >> 8);
}

void put_u32(uint8_t* p, uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<uint8_t>((v >> (8 * i)) & 0xFF);
}

// IEEE-754 binary32 in little-endian byte order (AVR, x86 and ARM are all little-endian).
void put_f32(uint8_t* p, float v) {
  uint32_t bits = 0;
  memcpy(&bits, &v, sizeof bits);
  put_u32(p, bits);
}

uint16_t get_u16(const uint8_t* p) {
  return static_cast<uint16_t>(p[0] | (static_cast<uint16_t>(p[1]) << 8));
}

float get_f32(const uint8_t* p) {
  uint32_t bits = 0;
  for (int i = 0; i < 4; ++i) bits |= static_cast<uint32_t>(p[i]) << (8 * i);
  float v = 0.0f;
  memcpy(&v, &bits, sizeof v);
  return v;
}

}  // namespace vp
